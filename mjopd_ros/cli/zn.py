"""``mjopd zn``: the Ziegler-Nichols ultimate-gain experiment per joint, in-process."""

import json

from mjopd_ros.cli.args import positive_float
from mjopd_ros.cli.options import add_task_arguments, preset_name, task_from_args
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.core.rollout import simulate

HELP = 'Ziegler-Nichols ultimate-gain experiment per joint'


def add_arguments(parser):
    """Add the ``mjopd zn`` arguments."""
    p = parser
    p.add_argument('--step', type=positive_float, default=0.001, metavar='RAD',
                   help='set-point step of the tested joint, default 0.001 rad')
    p.add_argument('--hold-gains', type=preset_name, default='zn-pd-paper', metavar='PRESET',
                   help='gains holding the other joint, default zn-pd-paper')
    p.add_argument('--json', action='store_true', help='print JSON')
    add_task_arguments(p)


def run_zn(task, args):
    """Run the ZN experiment for both joints; return ``{joint: ZNResult}``."""
    hold = gains_mod.preset(args.hold_gains)
    return {name: ziegler_nichols.run(task, j, simulate, step=args.step, hold_gains=hold)
            for j, name in enumerate(JOINT_NAMES)}


def main(args):
    """Run the Ziegler-Nichols experiment."""
    results = run_zn(task_from_args(args), args)
    if args.json:
        print(json.dumps(ziegler_nichols.zn_json(results)))
    else:
        for name, r in results.items():
            print(f'{name}: Ku={r.ku:.6g} N m/rad, Tu={r.tu:.6g} s -> Kp={r.kp:.6g}, '
                  f'Kd={r.kd:.6g} ({r.rollouts} rollouts)')
    return 0
