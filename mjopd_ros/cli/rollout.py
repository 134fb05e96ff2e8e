"""``mjopd rollout``: one in-process rollout of the task and its metrics."""

import csv
import json

from mjopd_ros.cli.args import UsageError, writable_file
from mjopd_ros.cli.controller_options import add_integral_arguments, integral_from_args
from mjopd_ros.cli.options import add_gains_arguments, add_task_arguments, gains_from_args
from mjopd_ros.cli.options import task_from_args
from mjopd_ros.cli.task_goal import add_task_goal_argument, write_task_goal_file
from mjopd_ros.core.final_check import torque_flags
from mjopd_ros.core.metrics import metrics, UNITS
from mjopd_ros.core.objective import TERM_UNITS, TERMS
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.rollout import simulate
from mjopd_ros.params.gains import GainsFileError, read_gains_by_joint
from mjopd_ros.robots.models import paper_robot
import numpy as np

HELP = 'one in-process rollout of the task'

CSV_SIGNALS = ('q', 'qd', 'tau', 'q_des', 'qd_des')
"""The per-joint signals of ``--csv``, in column order (each for every joint)."""
SENSED_SIGNALS = ('qm', 'qdm')
"""The signals ``--csv`` adds with sensing on."""


def csv_columns(joints=JOINT_NAMES, sensed=False):
    """
    Return the ``--csv`` header: ``t``, then each signal for every joint in chain order.

    With sensing on (``sensed``), ``qm_<joint>`` and ``qdm_<joint>`` (what the controller
    saw: measured position, estimated velocity) follow.
    """
    signals = CSV_SIGNALS + (SENSED_SIGNALS if sensed else ())
    return ['t'] + [f'{signal}_{joint}' for signal in signals for joint in joints]


CSV_COLUMNS = csv_columns()
"""The paper arm's ``--csv`` header."""

GAIN_UNITS = {'kp': 'N m/rad', 'kd': 'N m s/rad'}
"""Units of the gains in every printout."""


def add_gains_source_arguments(parser):
    """Add the gains of one set: ``--gains``, ``--kp/--kd`` or ``--gains-file FILE``."""
    add_gains_arguments(parser, "the gains of every joint (a URDF robot's default: its "
                                'holding gains, mjopd zn --help)')
    parser.add_argument('--gains-file', metavar='FILE',
                        help='instead of --gains: the gains of a parameter file (mjopd tune '
                             '--out FILE) or of mjopd tune --json')


def add_arguments(parser):
    """Add the ``mjopd rollout`` arguments."""
    add_gains_source_arguments(parser)
    parser.add_argument('--csv', metavar='FILE', type=writable_file,
                        help='write every sample to FILE')
    add_task_goal_argument(parser)
    parser.add_argument('--json', action='store_true',
                        help='print the gains, the samples and the metrics (with units) as '
                             'JSON')
    add_integral_arguments(parser)
    add_task_arguments(parser)


def gains_or_file(args, task=None):
    """Return ``(kp, kd)`` of ``--gains-file`` or of the gains flags, for ``task``'s joints."""
    return controller_or_file(args, task)[:2]


def controller_or_file(args, task=None):
    """
    Return ``(kp, kd, integral)`` of ``--gains-file`` or of the gains and integral flags.

    ``integral`` is ``(ki, i_clamp_min, i_clamp_max)`` arrays, or None for PD: from a
    file's ``i``, ``i_clamp_max`` and ``i_clamp_min`` when it has them (a
    joint_trajectory_controller file, PID tune output), else from ``--ki`` and its
    clamps. Raises UsageError on a second source of the same gains.
    """
    if getattr(args, 'gains_file', None) is None:
        kp, kd = gains_from_args(args, task=task)
        return kp, kd, integral_from_args(args, task) if task is not None else None
    if args.gains is not None or args.kp is not None or args.kd is not None:
        raise UsageError('argument --gains-file: not allowed with --gains/--kp/--kd; '
                         'expected one source of gains')
    joints = JOINT_NAMES if task is None else task.joints
    limits = (paper_robot() if task is None else task.robot).torque_limits
    kp, kd, integral = controller_of_file(args.gains_file, joints, limits)
    if integral is None:
        return kp, kd, integral_from_args(args, task) if task is not None else None
    if any(getattr(args, name, None) is not None for name in ('ki', 'i_clamp_max',
                                                              'i_clamp_min')):
        raise UsageError(f'argument --ki: not allowed with {args.gains_file}, whose gains '
                         'have i; expected the integral gains of one source')
    return kp, kd, integral


def gains_of_file(path, joints):
    """Return ``(kp, kd)`` of the gains file ``path`` for ``joints`` (UsageError if not)."""
    gains = _file_gains(path, joints)
    return (tuple(float(gains[j]['p']) for j in joints),
            tuple(float(gains[j]['d']) for j in joints))


def controller_of_file(path, joints, torque_limits):
    """
    Return ``(kp, kd, integral)`` of the gains file ``path`` for ``joints``.

    ``integral`` is ``(ki, i_clamp_min, i_clamp_max)`` numpy arrays when a joint has
    ``i`` (a missing ``i`` is 0, a missing clamp minus/plus the joint's
    ``torque_limits``, as :func:`mjopd_ros.core.rollout.simulate` defaults them), and
    None when no joint has one or every ``i`` is 0 with clamps around 0 (the same
    rollout as PD, on the PD path). UsageError if the file cannot be used.
    """
    gains = _file_gains(path, joints, torque_limits)
    kp, kd = gains_of_file(path, joints)
    if not any('i' in gains[j] for j in joints):
        return kp, kd, None
    limits = np.asarray(torque_limits, dtype=float)
    ki = np.array([gains[j].get('i', 0.0) for j in joints], dtype=float)
    high = np.array([gains[j].get('i_clamp_max', limits[n]) for n, j in enumerate(joints)],
                    dtype=float)
    low = np.array([gains[j].get('i_clamp_min', -limits[n]) for n, j in enumerate(joints)],
                   dtype=float)
    if not np.any(ki) and np.all(low <= 0.0) and np.all(high >= 0.0):
        return kp, kd, None  # I stays 0: PD, bit for bit.
    return kp, kd, (ki, low, high)


def _file_gains(path, joints, torque_limits=None):
    """
    Return ``{joint: {p, d, ...}}`` of the gains file ``path`` (UsageError if not).

    ``torque_limits`` (of ``joints``) bound a joint_trajectory_controller file's output
    clamps (:func:`mjopd_ros.params.gains.read_gains_by_joint`).
    """
    limits = None if torque_limits is None else dict(zip(joints, map(float, torque_limits)))
    try:
        gains = read_gains_by_joint(path, limits)
    except GainsFileError as exc:
        raise UsageError(f'argument --gains-file: {exc}; expected a gains parameter file or '
                         'tune JSON') from None
    missing = [j for j in joints if j not in gains]
    if missing:
        raise UsageError(f'argument --gains-file: {path} has no gains for '
                         f'{", ".join(missing)}; expected p and d of every joint '
                         f'({", ".join(joints)})')
    return gains


def gains_json(kp, kd, integral, joints):
    """Return ``{joint: {p, d}}``, with ``i, i_clamp_max, i_clamp_min`` for PID."""
    out = {}
    for i, j in enumerate(joints):
        out[j] = {'p': float(kp[i]), 'd': float(kd[i])}
        if integral is not None:
            ki, low, high = integral
            out[j].update(i=float(ki[i]), i_clamp_max=float(high[i]),
                          i_clamp_min=float(low[i]))
    return out


def write_record_csv(path, record):
    """Write a rollout record with the columns of :func:`csv_columns`."""
    with open(path, 'w', newline='', encoding='utf-8') as f:
        writer = csv.writer(f)
        sensed = record.qm is not None
        writer.writerow(csv_columns(record.joint_names, sensed))
        for k in range(record.t.size):
            extra = (*record.qm[k], *record.qdm[k]) if sensed else ()
            writer.writerow([repr(float(v)) for v in (
                record.t[k], *record.q[k], *record.qd[k], *record.tau[k], *record.q_des[k],
                *record.qd_des[k], *extra)])


def gains_text(kp, kd, joints=JOINT_NAMES):
    """Return ``Kp [N m/rad]: joint1 A, joint2 B; Kd [N m s/rad]: ...``."""
    return '; '.join(
        f'{name} [{GAIN_UNITS[key]}]: '
        + ', '.join(f'{j} {float(v):.6g}' for j, v in zip(joints, values))
        for key, name, values in (('kp', 'Kp', kp), ('kd', 'Kd', kd)))


def metrics_text(per_joint):
    """Return a plain-text table of per-joint metrics (one column per joint, with units)."""
    joints = list(per_joint)
    width = max([14] + [len(j) for j in joints])
    lines = [f'{"metric":<16} {"unit":<12} ' + ' '.join(f'{j:>{width}}' for j in joints)]
    for key, unit in UNITS.items():
        lines.append(f'{key:<16} {unit:<12} '
                     + ' '.join(f'{per_joint[j][key]:>{width}.6g}' for j in joints))
    for term in TERMS:
        lines.append(f'{"raw term " + term:<16} {TERM_UNITS[term]:<12} '
                     + ' '.join(f'{per_joint[j]["cost_terms"][term]:>{width}.6g}'
                                for j in joints))
    return '\n'.join(lines)


def torque_text(record, limits, joints):
    """Return the lines on the torque at its limits: saturation fractions and chatter."""
    fraction, chatter = torque_flags(record.tau, limits)
    lines = []
    if np.any(fraction > 0):
        lines.append('torque at its limit: ' + ', '.join(
            f'{j} {100 * f:.1f} % of the samples' for j, f in zip(joints, fraction) if f > 0))
    lines.extend(f'warning: {j}: the torque chatters at its limits (at the limit on '
                 f'{100 * f:.0f} % of the samples, changing sign on 10 % or more of the steps)'
                 for j, f, c in zip(joints, fraction, chatter) if c)
    return lines


def main(args):
    """Run one rollout and print its metrics."""
    task = task_from_args(args)
    joints = task.joints
    kp, kd, integral = controller_or_file(args, task)
    record = simulate(task, kp, kd) if integral is None else simulate(task, kp, kd, *integral)
    write_task_goal_file(args, task)
    if args.csv:
        try:
            write_record_csv(args.csv, record)
        except OSError as exc:
            raise UsageError(f'argument --csv: cannot write {args.csv} ({exc.strerror}); '
                             'expected a writable file') from None
    per_joint = metrics(record) if record.q.shape[0] >= 2 else None
    if args.json:
        print(json.dumps({
            'status': record.status, 'diverged': record.diverged,
            'samples': int(record.q.shape[0]), 'planned_samples': int(record.n_planned),
            'robot': task.robot.name, 'joints': list(joints),
            'gains': gains_json(kp, kd, integral, joints),
            'units': {'gains': {'p': GAIN_UNITS['kp'], 'd': GAIN_UNITS['kd']}, **UNITS,
                      'cost_terms': TERM_UNITS},
            'metrics': per_joint, 'torque': torque_json(record, task)}))
    else:
        print(f'rollout {record.status}: {record.q.shape[0]} of {record.n_planned} samples; '
              f'{gains_text(kp, kd, joints)}')
        for line in torque_text(record, task.robot.torque_limits, joints):
            print(line)
        if per_joint is not None:
            print(metrics_text(per_joint))
    return 0


def torque_json(record, task):
    """Return ``{'at_limit_fraction': {joint: f}, 'chatter': [joints]}`` of a rollout."""
    fraction, chatter = torque_flags(record.tau, task.robot.torque_limits)
    return {'at_limit_fraction': {j: float(f) for j, f in zip(task.joints, fraction)},
            'chatter': [j for j, c in zip(task.joints, chatter) if c]}
