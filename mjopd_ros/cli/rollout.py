"""``mjopd rollout``: one in-process rollout of the task and its metrics."""

import csv
import json

from mjopd_ros.cli.args import gain_pair, UsageError
from mjopd_ros.cli.options import add_task_arguments, gains_from_args, preset_name
from mjopd_ros.cli.options import task_from_args
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core.metrics import metrics, UNITS
from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.core.rollout import simulate

HELP = 'one in-process rollout of the task'

CSV_COLUMNS = ['t', 'q_joint1', 'q_joint2', 'qd_joint1', 'qd_joint2', 'tau_joint1',
               'tau_joint2', 'q_des_joint1', 'q_des_joint2', 'qd_des_joint1', 'qd_des_joint2']


def add_arguments(parser):
    """Add the ``mjopd rollout`` arguments."""
    parser.add_argument('--kp', type=gain_pair, metavar='A,B', help='Kp of joint1,joint2')
    parser.add_argument('--kd', type=gain_pair, metavar='C,D', help='Kd of joint1,joint2')
    parser.add_argument('--gains', type=preset_name, metavar='PRESET',
                        help=f'a gains preset ({", ".join(sorted(gains_mod.PRESETS))})')
    parser.add_argument('--csv', metavar='FILE', help='write every sample to FILE')
    parser.add_argument('--json', action='store_true', help='print metrics as JSON')
    add_task_arguments(parser)


def write_record_csv(path, record):
    """Write a rollout record with :data:`CSV_COLUMNS`."""
    with open(path, 'w', newline='', encoding='utf-8') as f:
        writer = csv.writer(f)
        writer.writerow(CSV_COLUMNS)
        for k in range(record.t.size):
            writer.writerow([repr(float(v)) for v in (
                record.t[k], *record.q[k], *record.qd[k], *record.tau[k], *record.q_des[k],
                *record.qd_des[k])])


def metrics_text(per_joint):
    """Return a plain-text table of per-joint metrics."""
    lines = [f'{"metric":<16} {"unit":<12} ' + ' '.join(f'{j:>14}' for j in JOINT_NAMES)]
    for key, unit in UNITS.items():
        lines.append(f'{key:<16} {unit:<12} '
                     + ' '.join(f'{per_joint[j][key]:>14.6g}' for j in JOINT_NAMES))
    for term in ('E', 'J', 'T', 'dT'):
        lines.append(f'{"cost " + term:<16} {"":<12} '
                     + ' '.join(f'{per_joint[j]["cost_terms"][term]:>14.6g}'
                                for j in JOINT_NAMES))
    return '\n'.join(lines)


def main(args):
    """Run one rollout and print its metrics."""
    task = task_from_args(args)
    kp, kd = gains_from_args(args)
    record = simulate(task, kp, kd)
    if args.csv:
        try:
            write_record_csv(args.csv, record)
        except OSError as exc:
            raise UsageError(f'argument --csv: cannot write {args.csv} ({exc.strerror})') \
                from None
    per_joint = metrics(record) if record.q.shape[0] >= 2 else None
    if args.json:
        print(json.dumps({'diverged': record.diverged, 'metrics': per_joint}))
    else:
        print(f'rollout {record.status}: {record.q.shape[0]} of {record.n_planned} samples, '
              f'Kp={list(kp)}, Kd={list(kd)}')
        if per_joint is not None:
            print(metrics_text(per_joint))
    return 0
