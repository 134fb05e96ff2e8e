"""
The reproduction study: which readings of the paper's open choices reproduce which claims.

rclpy-free and in-process (the compiled core). :mod:`.paper` holds the
paper's Tables II-V and the verdict rule, :mod:`.grid` the readings and the
validation of the command's lists, :mod:`.run` the GA runs over a process
pool and the ratios, :mod:`.mechanism` the measured reasons a claim fails,
:mod:`.report` the Markdown and the heatmap, :mod:`.command` ``mjopd study``.

A script that calls :func:`~mjopd_ros.study.run.run_study` with more than one
worker must guard its top level with ``if __name__ == '__main__':`` (the pool
starts its processes with ``spawn``, which imports the
script again).
"""
