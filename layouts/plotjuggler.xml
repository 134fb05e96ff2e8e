<?xml version='1.0' encoding='UTF-8'?>
<!-- PlotJuggler layout of an MJ-OPD run's bag (tuner backend inprocess: topics under
     /inprocess; for a graph run replace /inprocess by the worker namespace, e.g. /w0).
     File > Load layout, then load the bag's .mcap. JointState series are named
     <topic>/<joint>/<field> by PlotJuggler's JointState parser. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab containers="1" tab_name="joints">
   <Container>
    <DockSplitter orientation="-" count="4" sizes="0.25;0.25;0.25;0.25">
     <DockArea name="joint1 position vs desired (rad)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/inprocess/joint_states/joint1/position" color="#1f77b4"/>
       <curve name="/inprocess/desired_joint_states/joint1/position" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="joint2 position vs desired (rad)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/inprocess/joint_states/joint2/position" color="#1f77b4"/>
       <curve name="/inprocess/desired_joint_states/joint2/position" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="velocity vs desired (rad/s)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/inprocess/joint_states/joint1/velocity" color="#1f77b4"/>
       <curve name="/inprocess/desired_joint_states/joint1/velocity" color="#d62728"/>
       <curve name="/inprocess/joint_states/joint2/velocity" color="#2ca02c"/>
       <curve name="/inprocess/desired_joint_states/joint2/velocity" color="#ff7f0e"/>
      </plot>
     </DockArea>
     <DockArea name="joint_commands effort (N m, before saturation)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/inprocess/joint_commands/joint1/effort" color="#1f77b4"/>
       <curve name="/inprocess/joint_commands/joint2/effort" color="#d62728"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <Tab containers="1" tab_name="GA progress">
   <Container>
    <DockSplitter orientation="-" count="1" sizes="1">
     <DockArea name="best and mean cost per generation (data[2], data[3])">
      <plot mode="TimeSeries" style="LinesAndDots" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
       <curve name="/mjopd/progress_values/data[2]" color="#1f77b4"/>
       <curve name="/mjopd/progress_values/data[3]" color="#d62728"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad MCAP"/>
 </Plugins>
 <customMathEquations/>
 <snippets/>
</root>
