"""``mjopd zn``: the Ziegler-Nichols ultimate-gain experiment per joint, in-process."""

import json

from mjopd_ros.cli.args import number, UsageError
from mjopd_ros.cli.options import add_gains_arguments, add_task_arguments, gains_from_args
from mjopd_ros.cli.options import task_from_args
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.rollout import simulate

HELP = 'Ziegler-Nichols ultimate-gain experiment per joint'

MAX_STEP = 0.1
"""Upper bound of ``--step`` (rad). On this plant steps above about 0.005 rad already find
no ultimate gain, which ends the command with one line naming ``--step``."""
step_type = number(0.0, MAX_STEP, low_open=True, unit='radians')
DEFAULT_STEP = 0.001
"""Default set-point step of the tested joint (rad)."""


def add_step_arguments(parser):
    """Add ``--step`` and the gains holding the other joint (``zn`` and ``compare``)."""
    parser.add_argument('--step', type=step_type, default=DEFAULT_STEP, metavar='RAD',
                        help=f'set-point step of the tested joint (rad, > 0 and <= '
                             f'{MAX_STEP:g}), default 0.001')


def add_arguments(parser):
    """Add the ``mjopd zn`` arguments."""
    add_step_arguments(parser)
    add_gains_arguments(parser, "the gains holding the other joints (a URDF robot's default: "
                                'each joint a critically damped 10 Hz loop on its mass-matrix '
                                'diagonal)', aliases=('--hold-gains',))
    parser.add_argument('--json', action='store_true', help='print JSON')
    add_task_arguments(parser)


def run_zn(task, args, hold=None):
    """
    Run the ZN experiment for every joint; return ``{joint: ZNResult}`` in chain order.

    ``hold`` is the (kp, kd) holding the other joints (default: the gains flags).
    A joint without an ultimate gain is a UsageError naming ``--step``.
    """
    hold = gains_from_args(args, 'hold_gains', task=task) if hold is None else hold
    step = getattr(args, 'step', DEFAULT_STEP)
    results = {}
    for j, name in enumerate(task.joints):
        try:
            results[name] = ziegler_nichols.run(task, j, simulate, step=step,
                                                hold_gains=hold)
        except RuntimeError as exc:
            raise UsageError(f'argument --step: {exc} with a step of {step:g} rad; '
                             'expected a smaller step (default 0.001 rad)') from None
    return results


def result_line(name, r):
    """Return one joint's ZN result with units."""
    held = (f'; its P loop has no ultimate gain, tested with its holding Kd='
            f'{r.experiment_kd:.6g} N m s/rad' if r.experiment_kd else '')
    return (f'{name}: Ku={r.ku:.6g} N m/rad, Tu={r.tu:.6g} s -> Kp={r.kp:.6g} N m/rad, '
            f'Kd={r.kd:.6g} N m s/rad ({r.rollouts} rollouts{held})')


def main(args):
    """Run the Ziegler-Nichols experiment."""
    results = run_zn(task_from_args(args), args)
    if args.json:
        print(json.dumps(ziegler_nichols.zn_json(results)))
    else:
        for name, r in results.items():
            print(result_line(name, r))
    return 0
