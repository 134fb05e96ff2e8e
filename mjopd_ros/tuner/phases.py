"""
The tuner's last phase: the comparison rollouts, the tuned gains out, the workers restored.

Functions of the run's results (its ``config``, our ZN results ``zn``, the core
``tuning``) and of the :class:`~mjopd_ros.tuner.runner.JobRunner` that runs the
rollouts; :class:`mjopd_ros.tuner.node.Tuner` calls them after the GA.
"""

from mjopd_ros.client.worker import RolloutError
from mjopd_ros.config.tuner import SERVICE_TIMEOUT
from mjopd_ros.config.tuner_controller import zn_table
from mjopd_ros.core import gains as core_gains
from mjopd_ros.params.gains import read_gains_by_joint, write_gains
from mjopd_ros.params.ros2_control import ExportError, task_context, write_jtc
from mjopd_ros.robots.catalog import maker_gains_path
from mjopd_ros.tuner import workers as graphs
from mjopd_ros.tuner.errors import TunerError
from mjopd_ros.tuner.pool import Job
from mjopd_ros.tuner.zn import zn_gains_of


def summary(config, zn, tuning):
    """Return the run's summary: the tuning's, with our ZN results (the gains of mode zn)."""
    result = tuning.summary() if tuning is not None else {}
    if zn is not None and config.mode in ('zn', 'zn+ga'):
        result['zn'] = zn
        if config.mode == 'zn':  # The result of the run is the ZN gains.
            kp, kd = zn_gains_of(zn, config.joints)
            result['gains'] = {joint: {'p': kp[j], 'd': kd[j]}
                               for j, joint in enumerate(config.joints)}
    return result


def final_gains(config, zn, tuning):
    """Return the run's ``(kp, kd)`` (None: mode zn before its ZN results)."""
    if config.mode == 'zn':
        return zn_gains_of(zn, config.joints) if zn is not None else None
    return tuning.gains()


def comparisons(config, zn, tuning):
    """Return ``(label, (kp, kd), ki)`` of the comparison rollouts (ki None: PD)."""
    joints = config.joints
    pid = config.settings.pid
    zn_gains = config.zn_gains
    zn_ki = None
    if pid and zn is not None:  # The baseline of PID tuning: our ZN-PID gains.
        kp, zn_ki, kd = zn_table(zn, joints, True)
        zn_gains = (kp, kd)
    if zn_gains is None and zn is not None:
        zn_gains = zn_gains_of(zn, joints)
    if zn_gains is None and config.paper_presets:
        zn_gains = core_gains.preset('zn-pd-paper')
    out = [] if zn_gains is None else [('zn-pd', zn_gains, zn_ki)]
    if config.mode != 'zn':
        kp, ki, kd = tuning.pid_gains()
        out.append(('mj-opd', (kp, kd), ki if pid else None))
    if config.paper_presets:  # The paper's gains are its arm's.
        out += [('zn-pd-paper', core_gains.preset('zn-pd-paper'), None),
                ('mj-opd-paper', core_gains.preset('mj-opd-paper'), None)]
    maker = maker_gains(config.robot, joints)
    return out + ([] if maker is None else [('maker', maker, None)])


def maker_gains(robot, joints):
    """Return ``(kp, kd)`` of a shipped robot's maker example gains, or None."""
    path = None if robot is None else maker_gains_path(getattr(robot, 'name', ''))
    if path is None:
        return None
    gains = read_gains_by_joint(path)
    if sorted(gains) != sorted(joints):
        return None
    kp = tuple(float(gains[j]['p']) for j in joints)
    return kp, tuple(float(gains[j]['d']) for j in joints)


async def compare_phase(runner, rollouts):
    """Run the comparison ``rollouts`` (recorded with a bag); log each one's metrics."""
    from mjopd_ros.core.metrics import metrics

    record_it = runner.recording.on
    joints = runner.config.joints
    jobs = [(label, runner.submit(Job(kp, kd, runner.task, label=label if record_it else None,
                                      ki=ki, what=f'comparison {label}')))
            for label, (kp, kd), ki in rollouts]
    for label, job in jobs:
        record = await runner.wait(job.future)
        if record.q.shape[0] >= 2:
            m = metrics(record)
            text = '; '.join(f'{j} pos RMS {m[j]["pos_err_rms"]:.3g} rad, jerk max '
                             f'{m[j]["jerk_max"]:.4g} rad/s^3, torque max '
                             f'{m[j]["torque_max"]:.4g} N m' for j in joints)
        else:
            text = 'no samples'
        runner.log.info(f'{label}: {record.status}, Kp={list(job.kp)}, Kd={list(job.kd)}: '
                        f'{text}')


async def restore_tasks(runner):
    """Set the main task back on every worker a ZN rollout left with its own."""
    for worker in runner.workers:
        if worker.state == 'free' and worker.task is not None and worker.task != runner.task:
            try:
                await graphs.configure(runner, worker, runner.task)
            except (RolloutError, TunerError) as error:
                runner.log.warning(f'{worker.name}: cannot restore the task: {error}')


def write_output(config, gains, run_summary, task, log):
    """Write the tuned ``gains`` to the files of ``output`` and ``ros2_control_out``."""
    if gains is None:
        return
    joints = config.joints
    if config.output:
        write_gains(config.output, *gains, joints=joints)
        log.info(f'wrote the gains to {config.output} (a --params-file for pd_controller)')
    out = config.values['ros2_control_out']
    if out:
        name = config.values['ros2_control_name']
        robot = task.robot
        try:
            write_jtc(out, run_summary['gains'], joints, robot.torque_limits, name,
                      robot=robot.name, **task_context(task))
        except ExportError as error:
            raise TunerError(f'ros2_control_out: {error}') from None
        log.info(f'wrote the gains to {out} (a joint_trajectory_controller parameter file, '
                 f'entry {name})')


async def apply(runner, gains):
    """Set the tuned ``gains`` on every worker's pd_controller still up."""
    if gains is None or runner.inprocess:
        return
    for worker in runner.workers:
        if worker.state not in ('free', 'busy'):
            continue
        try:
            await runner.wait(worker.client.set_gains_async(*gains), SERVICE_TIMEOUT,
                              f'{worker.name}/pd_controller')
            runner.log.info(f'{worker.name}/pd_controller: gains set to Kp={list(gains[0])}, '
                            f'Kd={list(gains[1])}')
        except RolloutError as error:
            runner.log.warning(f'{worker.name}: cannot apply the gains: {error}')
