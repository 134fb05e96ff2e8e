"""
``mjopd margins``: the stability margins of a set of gains (docs/design.md section 10).

Each joint's linear loop on the robot's hardware profile (its control period, velocity
estimate and command delay; the flags override them), at the task's 21 configurations
and the payloads {0, rated} (``--payload KG`` instead), analysed by
:func:`mjopd_ros.core.joint_margins.task_margins`: the lowest phase and gain margins,
the crossover frequency and stability, and the worst configuration's sample and
payload. ``--plot FILE`` draws each joint's Bode plot at that configuration
(:mod:`mjopd_ros.report.bode`).
"""

import json
import math

from mjopd_ros.cli.args import bad, MAX_LIST, UsageError, writable_file
from mjopd_ros.cli.controller_options import add_integral_arguments
from mjopd_ros.cli.options import add_task_arguments, task_from_args
from mjopd_ros.cli.robots import profile_text
from mjopd_ros.cli.rollout import add_gains_source_arguments, controller_or_file, gains_text
from mjopd_ros.core.hardware_profile import profile_dict
from mjopd_ros.core.joint_margins import joint_margins, task_loops, task_payloads
from mjopd_ros.robots.catalog import SHIPPED

HELP = 'stability margins (PM, GM, crossover) of a set of gains over the task'

MAX_PAYLOAD_KG = 1000.0
"""Largest ``--payload`` (kg)."""
MAX_GAIN = 1e12
"""Largest gain the analysis takes (N m/rad, N m s/rad, N m/(rad s))."""
PAYLOAD_ALLOWED = (f'1 to {MAX_LIST} comma-separated payloads in kg, each a finite number '
                   f'from 0 to {MAX_PAYLOAD_KG:g}')


def payload_list(text):
    """Parse ``--payload KG[,KG...]``: payloads (kg) from 0 to :data:`MAX_PAYLOAD_KG`."""
    parts = [p.strip() for p in text.split(',')]
    if len(parts) > MAX_LIST:
        raise bad(f'{len(parts)} values', PAYLOAD_ALLOWED)
    values = []
    for part in parts:
        try:
            value = float(part)
        except ValueError:
            raise bad(f'{part[:40]!r} is not a number', PAYLOAD_ALLOWED) from None
        if not math.isfinite(value):
            raise bad(f'{part!r} is not finite', PAYLOAD_ALLOWED)
        if value < 0:
            raise bad(f'{part} is too small', PAYLOAD_ALLOWED)
        if value > MAX_PAYLOAD_KG:
            raise bad(f'{part} is too large', PAYLOAD_ALLOWED)
        values.append(value)
    return tuple(dict.fromkeys(values))


payload_list.__name__ = 'payload'


def add_arguments(parser):
    """Add the ``mjopd margins`` arguments."""
    add_gains_source_arguments(parser)
    add_integral_arguments(parser)
    parser.add_argument('--payload', type=payload_list, default=None, metavar='KG[,KG...]',
                        help='the payloads at the tool point to analyse (kg, 0 to '
                             f'{MAX_PAYLOAD_KG:g}), default 0 and the rated payload (0 alone '
                             "for the paper's arm, which has no tool point)")
    parser.add_argument('--json', action='store_true',
                        help='print {"joints": {JOINT: {"pm_deg", "gm_db", "crossover_hz", '
                             '"stable", "worst": {"sample", "payload_kg"}}}, "profile": {...}} '
                             '(null: no crossover, no limit)')
    parser.add_argument('--plot', type=writable_file, default=None, metavar='FILE',
                        help="write each joint's Bode plot at its worst configuration to the "
                             'PNG FILE')
    add_task_arguments(parser)


def payloads_from_args(args, robot):
    """Return the payloads of ``--payload`` for ``robot`` (None: section 10's default)."""
    if args.payload is None:
        return None
    try:
        return tuple(p for value in args.payload for p in task_payloads(robot, value))
    except ValueError as exc:
        raise UsageError(f'argument --payload: {exc}') from None


def gains_from(args, task):
    """Return ``(kp, kd, ki)`` lists of the gains flags or file (ki zeros for PD)."""
    kp, kd, integral = controller_or_file(args, task)
    n = len(task.joints)
    ki = [0.0] * n if integral is None else [float(v) for v in integral[0]]
    for flag, values in (('--kp', kp), ('--kd', kd), ('--ki', ki)):
        for joint, value in zip(task.joints, values):
            if not 0.0 <= float(value) <= MAX_GAIN:
                where = '--gains-file' if getattr(args, 'gains_file', None) else flag
                raise UsageError(f'argument {where}: {flag[2:]} of {joint} is {value:g}; '
                                 f'expected a gain from 0 to {MAX_GAIN:g}')
    return [float(v) for v in kp], [float(v) for v in kd], ki


def analyse(task, kp, kd, ki, payloads=None):
    """
    Return ``(loops, margins)``: ``{joint: JointLoops}`` and ``{joint: JointMargins}``.

    The same numbers as :func:`mjopd_ros.core.joint_margins.task_margins`, with the
    loops kept for the plot. UsageError if the robot's loops or the gains cannot be
    analysed (a ValueError of the core).
    """
    flag = '--robot' if task.robot.name in SHIPPED else '--urdf'
    try:
        loops = task_loops(task, payloads)
    except ValueError as exc:
        raise UsageError(f'argument {flag}: {exc}; expected joints with a positive inertia '
                         'and damping >= 0') from None
    for joint, loop in loops.items():
        if not all(math.isfinite(j) and j > 0 for j in loop.inertias) \
                or not (math.isfinite(loop.damping) and loop.damping >= 0):
            raise UsageError(f'argument {flag}: {joint} has M_jj {min(loop.inertias):g} kg m^2 '
                             f'and damping {loop.damping:g} N m s/rad over the task; expected '
                             'an inertia > 0 and a damping >= 0')
    try:
        margins = {joint: joint_margins(loops[joint], kp[j], kd[j], ki[j])
                   for j, joint in enumerate(task.joints)}
    except (ValueError, ArithmeticError) as exc:
        raise UsageError(f'argument --kp: the margins cannot be computed ({exc}); expected '
                         'gains whose loops are finite') from None
    return loops, margins


def result_json(margins, task):
    """Return the ``--json`` document: ``{"joints": {...}, "profile": {...}}``."""
    return {'joints': {joint: m.as_dict() for joint, m in margins.items()},
            'profile': profile_dict(task)}


def _number(value, digits=2):
    return 'none' if value is None else f'{value:.{digits}f}'


def _hz(value):
    return 'none' if value is None else f'{value:.4g}'


def margins_table(margins):
    """Return the text table: a row per joint (PM, GM, crossover, stable, worst loop)."""
    width = max([5] + [len(j) for j in margins])
    header = (f'{"joint":<{width}}  {"PM deg":>8}  {"GM dB":>8}  {"crossover Hz":>12}  '
              f'{"stable":>6}  {"worst sample":>12}  {"payload kg":>10}')
    lines = [header]
    for joint, m in margins.items():
        lines.append(f'{joint:<{width}}  {_number(m.pm_deg):>8}  {_number(m.gm_db):>8}  '
                     f'{_hz(m.crossover_hz):>12}  {"yes" if m.stable else "NO":>6}  '
                     f'{m.worst_sample:>12}  {m.worst_payload_kg:>10g}')
    return '\n'.join(lines)


def summary_lines(task, payloads, kp, kd, ki):
    """Return the lines above the table: robot, profile, configurations, gains."""
    shown = payloads if payloads is not None else task_payloads(task.robot)
    lines = [f'margins of {task.robot.name} (docs/design.md section 10): 21 configurations of '
             f'the task x payloads {", ".join(f"{p:g}" for p in shown)} kg; profile '
             f'{profile_text(profile_dict(task))}',
             gains_text(kp, kd, task.joints)]
    if any(ki):
        lines.append('Ki [N m/(rad s)]: ' + ', '.join(
            f'{j} {v:.6g}' for j, v in zip(task.joints, ki)))
    lines.append('PM: lowest phase margin; GM: lowest gain margin (how far the gains may '
                 'grow); none: no crossover, no limit; worst: the configuration (sample) and '
                 'payload of the lowest margins')
    return lines


def write_plot(path, task, loops, margins, gains):
    """Write the Bode plot of every joint at its worst configuration to ``path``."""
    from mjopd_ros.report.bode import bode_curve, write_bode_png
    kp, kd, ki = gains
    curves = [bode_curve(loops[joint], margins[joint], kp[j], kd[j], ki[j])
              for j, joint in enumerate(task.joints)]
    title = (f"{task.robot.name}: loop gain L at each joint's worst configuration "
             f'(dt {task.control_period:g} s, {task.sensing.velocity_estimate} velocity, '
             f'delay {task.sensing.command_delay})')
    try:
        write_bode_png(path, curves, title)
    except OSError as exc:
        raise UsageError(f'argument --plot: cannot write {path} '
                         f'({exc.strerror or exc}); expected a writable file') from None


def main(args):
    """Print the margins of the gains over the task."""
    task = task_from_args(args)
    payloads = payloads_from_args(args, task.robot)
    kp, kd, ki = gains_from(args, task)
    loops, margins = analyse(task, kp, kd, ki, payloads)
    if args.plot is not None:
        write_plot(args.plot, task, loops, margins, (kp, kd, ki))
    if args.json:
        print(json.dumps(result_json(margins, task)))
    else:
        print('\n'.join(summary_lines(task, payloads, kp, kd, ki)))
        print(margins_table(margins))
        if args.plot is not None:
            print(f'Bode plots: {args.plot}')
    return 0
