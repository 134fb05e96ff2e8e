"""
The tuner: the paper's GA (and our Ziegler-Nichols baseline) on live worker graphs.

``ros2 run mjopd_ros tuner`` (or ``python -m mjopd_ros.nodes.tuner``) drives the core
:class:`~mjopd_ros.core.tuning.SequentialTuning` with ask / tell. Every batch's
candidates go to every worker graph in parallel (a free worker takes the next
candidate); each rollout is a real lock-step rollout through that worker
(:class:`~mjopd_ros.client.worker.WorkerClient`: gains over the parameter
service, ``plant/reset``, ``trajectory_publisher/start``, the record rebuilt from
``executed_trajectory``). Records are deterministic, results are kept in
candidate order, so the gains and history do not depend on the number of
workers or on timing, and equal those of the in-process backend.

Phases (parameter ``mode``): ``zn`` runs the Ziegler-Nichols ultimate-gain
experiment for joint1 and joint2 (in parallel on two workers when there are
two); ``ga`` runs the GA (reference rollout, joint2, then joint1); ``zn+ga``
runs both, ZN first (the main job). Then, with ``compare: true``, the
comparison rollouts ``zn-pd`` (our ZN gains; ``zn_kp``/``zn_kd`` when given;
else the paper's), ``mj-opd`` (the tuned gains), ``zn-pd-paper`` and
``mj-opd-paper``. At the start the tuner sets the task (start/goal positions,
duration, control period, substeps, optionally friction) on every worker and
builds its core Task from the plant's own parameters, so graph and core agree.

Failures: a rollout that times out or fails (a diverged rollout is a normal,
worst-cost result) is retried once on another worker, then counted as failed
with the worst cost and a warning; a worker whose rollout timed out is put on
probation until its three nodes answer again (a node that ``mjopd sim``
restarted, say). When no worker is left for ``ready_timeout`` seconds, the run
stops with one error saying how far it got, the bag is closed as ``failed``
with that line, and ``resume`` later goes on from its last checkpoint.

Recording (parameter ``bag``, layout of :mod:`mjopd_ros.bag`): the settings,
every candidate, a progress entry and a checkpoint (``SequentialTuning.state()``
plus our ZN results under ``zn``) per generation. ``record: best`` re-runs each
generation's best candidate on one worker while subscribed raw to that
worker's ``joint_states``, ``desired_joint_states``, ``joint_commands``,
``planned_trajectory``, ``executed_trajectory`` and ``clock``, stores the
messages stamped with their header stamps and indexes the rollout as
``best/<joint>/<generation>`` (an elite that stays best is indexed again on the
same time window, not re-run); the re-run must reproduce the original record
exactly. ``record: all`` keeps raw subscriptions on every worker for the whole
run and indexes every rollout (``reference``, ``candidate/<joint>/<generation>/<index>``;
``best/...`` then points at the best candidate's window). The comparison
rollouts are recorded like ``best``. ``/mjopd/zn`` (std_msgs/String) holds the
ZN results. SIGINT/SIGTERM end the run at once: the bag is closed with state
``interrupted`` and how far the tuning got, exit status 0.

Resume (``resume: true``): the tuner reads the last checkpoint of the bag at
``bag`` (rebuilding an interrupted recording's metadata first), checks that the
run settings are the same, restores the tuning and continues into a NEW bag
``<bag>-resumed-<n>`` (first free n). The new bag starts with a copy of the
old one's records up to that checkpoint (candidates, progress, checkpoints, ZN,
the recorded rollouts), the old streams moved under ``/part<k>`` namespaces so
that they never collide with the new rollouts' stamps; so it holds the whole
run, and ends with exactly the gains and history of an uninterrupted one.

Backend ``inprocess`` runs the very same node logic with core
:func:`~mjopd_ros.core.rollout.simulate` instead of workers (the oracle); its
recorded streams are synthesized from the records under ``/inprocess``.

Modules: :mod:`mjopd_ros.config.tuner` (parameters, no rclpy); :mod:`.pool` (jobs,
workers, dispatch, retry and probation decisions), :mod:`.resume`, :mod:`.progress`,
:mod:`.errors`, :mod:`.stop` (no rclpy); :mod:`.streams` (stream capture and
synthesis); :mod:`.node` with its mixins :mod:`.workers` and :mod:`.phases` (the
Tuner node); :mod:`.run` (running it in this process).
"""
