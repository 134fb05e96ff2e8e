"""``mjopd rollout``: one in-process rollout of the task and its metrics."""

import csv
import json

from mjopd_ros.cli.args import UsageError, writable_file
from mjopd_ros.cli.options import add_gains_arguments, add_task_arguments, gains_from_args
from mjopd_ros.cli.options import task_from_args
from mjopd_ros.core.metrics import metrics, UNITS
from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.core.rollout import simulate
from mjopd_ros.params.gains import GainsFileError, read_gains

HELP = 'one in-process rollout of the task'

CSV_COLUMNS = ['t', 'q_joint1', 'q_joint2', 'qd_joint1', 'qd_joint2', 'tau_joint1',
               'tau_joint2', 'q_des_joint1', 'q_des_joint2', 'qd_des_joint1', 'qd_des_joint2']

GAIN_UNITS = {'kp': 'N m/rad', 'kd': 'N m s/rad'}
"""Units of the gains in every printout."""
COST_UNIT = 'unitless'
"""The cost terms E, J, T, dT of Eq. 14 (normalized) have no unit."""


def add_arguments(parser):
    """Add the ``mjopd rollout`` arguments."""
    add_gains_arguments(parser, 'the gains of both joints')
    parser.add_argument('--gains-file', metavar='FILE',
                        help='instead of --gains: the gains of a parameter file (mjopd tune '
                             '--out FILE) or of mjopd tune --json')
    parser.add_argument('--csv', metavar='FILE', type=writable_file,
                        help='write every sample to FILE')
    parser.add_argument('--json', action='store_true',
                        help='print the gains, the samples and the metrics (with units) as '
                             'JSON')
    add_task_arguments(parser)


def gains_or_file(args):
    """Return ``(kp, kd)`` of ``--gains-file`` or of the gains flags."""
    if getattr(args, 'gains_file', None) is None:
        return gains_from_args(args)
    if args.gains is not None or args.kp is not None or args.kd is not None:
        raise UsageError('argument --gains-file: not allowed with --gains/--kp/--kd; '
                         'expected one source of gains')
    try:
        return read_gains(args.gains_file)
    except GainsFileError as exc:
        raise UsageError(f'argument --gains-file: {exc}; expected a gains parameter file or '
                         'tune JSON') from None


def write_record_csv(path, record):
    """Write a rollout record with :data:`CSV_COLUMNS`."""
    with open(path, 'w', newline='', encoding='utf-8') as f:
        writer = csv.writer(f)
        writer.writerow(CSV_COLUMNS)
        for k in range(record.t.size):
            writer.writerow([repr(float(v)) for v in (
                record.t[k], *record.q[k], *record.qd[k], *record.tau[k], *record.q_des[k],
                *record.qd_des[k])])


def gains_text(kp, kd):
    """Return ``Kp [N m/rad]: joint1 A, joint2 B; Kd [N m s/rad]: ...``."""
    return '; '.join(
        f'{name} [{GAIN_UNITS[key]}]: '
        + ', '.join(f'{j} {float(v):.6g}' for j, v in zip(JOINT_NAMES, values))
        for key, name, values in (('kp', 'Kp', kp), ('kd', 'Kd', kd)))


def metrics_text(per_joint):
    """Return a plain-text table of per-joint metrics (one column per joint, with units)."""
    lines = [f'{"metric":<16} {"unit":<12} ' + ' '.join(f'{j:>14}' for j in JOINT_NAMES)]
    for key, unit in UNITS.items():
        lines.append(f'{key:<16} {unit:<12} '
                     + ' '.join(f'{per_joint[j][key]:>14.6g}' for j in JOINT_NAMES))
    for term in ('E', 'J', 'T', 'dT'):
        lines.append(f'{"cost " + term:<16} {COST_UNIT:<12} '
                     + ' '.join(f'{per_joint[j]["cost_terms"][term]:>14.6g}'
                                for j in JOINT_NAMES))
    return '\n'.join(lines)


def main(args):
    """Run one rollout and print its metrics."""
    task = task_from_args(args)
    kp, kd = gains_or_file(args)
    record = simulate(task, kp, kd)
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
            'joints': list(JOINT_NAMES),
            'gains': {j: {'p': float(kp[i]), 'd': float(kd[i])}
                      for i, j in enumerate(JOINT_NAMES)},
            'units': {'gains': {'p': GAIN_UNITS['kp'], 'd': GAIN_UNITS['kd']}, **UNITS,
                      'cost_terms': COST_UNIT},
            'metrics': per_joint}))
    else:
        print(f'rollout {record.status}: {record.q.shape[0]} of {record.n_planned} samples; '
              f'{gains_text(kp, kd)}')
        if per_joint is not None:
            print(metrics_text(per_joint))
    return 0
