"""
The tuner's Ziegler-Nichols phase: every joint's ultimate-gain experiment, on the runner.

:func:`zn_phase` runs the core :class:`~mjopd_ros.core.ziegler_nichols.UltimateGainExperiment`
of each joint with ask / tell, its rollouts submitted to the
:class:`~mjopd_ros.tuner.runner.JobRunner` (the joints in parallel on the worker
graphs, one after the other in process), and returns the results in the form of
:func:`~mjopd_ros.core.ziegler_nichols.zn_json`.
"""

from mjopd_ros.client.futures import spawn
from mjopd_ros.core import gains as core_gains
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.rollout import FAILED
from mjopd_ros.tuner.errors import Interrupted, TunerError
from mjopd_ros.tuner.pool import Job


def zn_gains_of(zn, joints=JOINT_NAMES):
    """Return ``(kp, kd)`` vectors of ZN results in the form of ``zn_json``."""
    return (tuple(float(zn[j]['kp']) for j in joints),
            tuple(float(zn[j]['kd']) for j in joints))


def holding_gains(config, task):
    """Return the ``(kp, kd)`` that hold the other joints during a joint's experiment."""
    if config.paper_presets and (config.initial_from_zn or not config.settings.pid):
        return core_gains.preset(config.zn_hold_gains)
    if not config.initial_from_zn:  # As mjopd tune: the given initial gains hold.
        return config.settings.initial_kp, config.settings.initial_kd
    return ziegler_nichols.holding_gains(task)


async def drive(runner, experiment, name):
    """Run one joint's experiment to its end; return its result (None if stopped)."""
    try:
        while not experiment.done:
            task, kp, kd = experiment.ask()
            what = f'ZN {name} Kp={kp[experiment.joint]:.6g}'
            record = await runner.wait(runner.submit(Job(kp, kd, task, what=what)).future)
            if record.status == FAILED:
                raise TunerError(f'ZN {name}: a rollout failed twice ({record.reason})')
            experiment.tell(record)
    except Interrupted:
        return None  # The phase notices the stop request itself.
    except TunerError:
        raise
    except RuntimeError as error:  # No ultimate gain within the rollout budget.
        raise TunerError(f'ZN {name}: {error}') from None
    return experiment.result()


async def zn_phase(runner, task, log):
    """Run the ultimate-gain experiment of every joint of ``task``; return the ZN results."""
    config = runner.config
    joints = config.joints
    hold = holding_gains(config, task)
    experiments = [ziegler_nichols.UltimateGainExperiment(
        task, j, step=config.zn_step, duration=config.zn_duration, hold_gains=hold)
        for j in range(len(joints))]
    held = (f'the other joint held by {config.zn_hold_gains}' if config.paper_presets
            and (config.initial_from_zn or not config.settings.pid)
            else 'the other joints held by their holding gains' if config.initial_from_zn
            else 'the other joints held by the initial gains')
    log.info(f'Ziegler-Nichols: Kd = 0, set-point step {config.zn_step:g} rad, '
             f'{config.zn_duration:g} s rollouts, {held}')
    if runner.inprocess:
        results = [await drive(runner, e, joints[e.joint]) for e in experiments]
    else:  # One executor task per joint: the joints' rollouts run on the workers at once.
        futures = [spawn(runner.node.executor, drive(runner, e, joints[e.joint]))
                   for e in experiments]
        results = [await runner.wait(future) for future in futures]
    by_joint = {joints[r.joint]: r for r in results}
    for name, r in by_joint.items():
        log.info(f'ZN {name}: Ku={r.ku:.6g} N m/rad, Tu={r.tu:.6g} s -> Kp={r.kp:.6g}, '
                 f'Kd={r.kd:.6g} ({r.rollouts} rollouts)')
    return ziegler_nichols.zn_json(by_joint)
