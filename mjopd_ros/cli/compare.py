"""
``mjopd compare``: Tables I-V, ZN-PD against MJ-OPD, on any arm, PD or PID.

The paper arm's columns are the paper's ZN-PD gains, our ZN, our GA and the paper's MJ-OPD
gains; another robot has our ZN and our GA only (the paper's gains are its arm's). With
``--controller pid`` the baseline is ZN-PID (Kp = 0.6 Ku, Ki = 2 Kp / Tu, Kd = Kp Tu / 8,
the integral clamped at the joint's torque limit) and the GA tunes [Kp, Ki, Kd].
"""

import json

from mjopd_ros.cli.args import UsageError
from mjopd_ros.cli.controller_options import add_integral_arguments, add_tuning_arguments
from mjopd_ros.cli.margin_options import add_margin_arguments, constraint_from_args
from mjopd_ros.cli.options import add_ga_arguments, add_gains_arguments, add_task_arguments
from mjopd_ros.cli.options import bounds_choice, gains_from_args, settings_from_args
from mjopd_ros.cli.options import task_from_args
from mjopd_ros.cli.rollout import controller_of_file
from mjopd_ros.cli.zn import add_step_arguments, result_line, run_zn
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.bounds import zn_gains_of, ZN_KI_FACTORS
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.tuning import tune_inprocess
from mjopd_ros.report.tables import column, markdown, paper_arm
import numpy as np

HELP = 'Tables I-V: ZN-PD (or ZN-PID) against MJ-OPD, any arm'


def add_arguments(parser):
    """Add the ``mjopd compare`` arguments."""
    p = parser
    p.add_argument('--gains-file', metavar='FILE',
                   help='MJ-OPD gains from a gains file instead of a GA run: a pd_controller '
                        'or joint_trajectory_controller parameter file (mjopd tune --out, '
                        '--ros2-control) or tune JSON; its i, i_clamp_max, i_clamp_min '
                        'when given (PID)')
    p.add_argument('--json', action='store_true',
                   help='print the columns, the rows of Tables I-V (with units) and the ZN '
                        'results as JSON')
    add_step_arguments(p)
    add_gains_arguments(p, 'the initial gains of the GA (reference rollout, the joint not '
                           'being tuned) and the gains holding the other joint during ZN',
                        aliases=('--initial-gains', '--hold-gains'))
    add_ga_arguments(p)
    add_tuning_arguments(p)
    add_margin_arguments(p, sweeps=False)
    add_integral_arguments(p)
    add_task_arguments(p)


def paper_presets(task):
    """Return whether the paper's gains (Table I) and numbers apply to the task's robot."""
    return paper_arm(task.joints, task.robot.name)


def torque_clamps(task):
    """Return ``(i_clamp_min, i_clamp_max)``: minus and plus the joints' torque limits."""
    limits = np.asarray(task.robot.torque_limits, dtype=float)
    return -limits, limits


def zn_controller(task, zn_results, pid):
    """Return ``(kp, kd, integral)`` of our ZN: ZN-PD, or ZN-PID clamped at the limits."""
    if not pid:
        return (*zn_gains_of(zn_results, task.joints), None)
    table = [ziegler_nichols.zn_pid_gains(zn_results[j]) for j in task.joints]
    low, high = torque_clamps(task)
    return (tuple(g[0] for g in table), tuple(g[2] for g in table),
            (np.array([g[1] for g in table]), low, high))


def comparison_columns(task, zn_results, mj_gains, pid=False):
    """
    Return the report columns and the integral gains of the PID ones.

    Columns: ZN-PD (paper gains), our ZN (ZN-PD, or ZN-PID with ``pid``), MJ-OPD (ours:
    ``mj_gains`` = ``(kp, kd)`` or ``(kp, kd, integral)``) and MJ-OPD (paper gains); the
    paper's two only on the paper's arm. The second value is ``{label: {joint: {i,
    i_clamp_max, i_clamp_min}}}`` of the columns with an integral term.
    """
    joints = task.joints
    paper = paper_presets(task)
    mj_integral = mj_gains[2] if len(mj_gains) > 2 else None
    controllers = [('zn-pd', *zn_controller(task, zn_results, pid)),
                   ('mj-opd', mj_gains[0], mj_gains[1], mj_integral)]
    if paper:
        controllers = [('zn-pd-paper', *gains_mod.preset('zn-pd-paper'), None),
                       *controllers, ('mj-opd-paper', *gains_mod.preset('mj-opd-paper'), None)]
    columns = []
    integrals = {}
    for label, kp, kd, integral in controllers:
        record = simulate(task, kp, kd) if integral is None \
            else simulate(task, kp, kd, *integral)
        col = column(label, kp, kd, metrics(record), joints=joints)
        if integral is not None:
            if label == 'zn-pd':
                col['label'] = 'ours: our ZN-PID gains'
            ki, low, high = integral
            integrals[col['label']] = {
                j: {'i': float(ki[n]), 'i_clamp_max': float(high[n]),
                    'i_clamp_min': float(low[n])} for n, j in enumerate(joints)}
        columns.append(col)
    return columns, integrals


def bounds_text(settings, args, paper=True):
    """Return e.g. ``'zn bounds (paper ZN gains x Kp 0.1-10, Kd 0.1-30)'``."""
    bounds = settings.search_bounds()
    pid = bounds.ki is not None
    if bounds.kind == 'margins':
        return 'margins bounds (the margin-feasible region, docs/design.md section 10)'
    if bounds.kind == 'fixed':
        names = ('Kp', 'Ki', 'Kd') if pid else ('Kp', 'Kd')
        return 'fixed bounds (' + ', '.join(
            f'{g} [{lo:g}, {hi:g}]' for g, (lo, hi) in zip(names, bounds.gene_bounds(
                0, 'pid' if pid else 'pd'))) + ')'
    source = bounds_choice(args, paper, pid)[1]
    ki = f', Ki {ZN_KI_FACTORS[0]:g}-{ZN_KI_FACTORS[1]:g}' if pid else ''
    return (f'zn bounds ({source} ZN{"-PID" if pid else ""} gains x Kp '
            f'{args.kp_factors[0]:g}-{args.kp_factors[1]:g}{ki}, Kd {args.kd_factors[0]:g}-'
            f'{args.kd_factors[1]:g})')


def check_integral_flags(args):
    """Refuse ``--ki`` and its clamps unless the GA tunes PID (they are its initial Ki)."""
    if args.controller != 'pid':
        for flag in ('ki', 'i_clamp_max', 'i_clamp_min'):
            if getattr(args, flag, None) is not None:
                raise UsageError(f'argument --{flag.replace("_", "-")}: the initial integral '
                                 'term of a PID GA; expected --controller pid (a gains '
                                 "file's i comes from the file)")


def tuned_controller(task, args, zn_results):
    """Run the GA as ``mjopd tune`` does; return ``((kp, kd[, integral]), source text)``."""
    from mjopd_ros.cli.tune import initial_settings

    paper = paper_presets(task)
    pid = args.controller == 'pid'
    constraint = constraint_from_args(args, task)
    if constraint is not None and not paper:
        # A URDF robot's GA as mjopd tune runs it: the reference and the margin region.
        settings, _ = initial_settings(args, task, constraint)
    else:
        zn_gains = zn_ki = None
        if pid or not paper or (args.bounds == 'zn' and args.zn_source == 'ours'):
            # Our ZN gives the intervals (and, for a URDF robot or PID, the initial gains).
            kp, kd, integral = zn_controller(task, zn_results, pid)
            zn_gains = (kp, kd)
            zn_ki = None if integral is None else tuple(integral[0])
        settings = settings_from_args(args, None, zn_gains, task=task, zn_ki=zn_ki,
                                      constraint=constraint)
    try:
        summary = tune_inprocess(task, settings, constraint=constraint).summary()
    except ValueError as exc:  # The reference rollout of the initial gains diverged.
        raise UsageError(f'argument --kp: {exc}; expected initial gains (--kp/--kd, --gains) '
                         'that complete the task') from None
    gains = summary['gains']
    joints = task.joints
    mj_gains = (tuple(gains[j]['p'] for j in joints), tuple(gains[j]['d'] for j in joints))
    if pid:
        mj_gains += ((np.array([gains[j]['i'] for j in joints]),
                      np.array([gains[j]['i_clamp_min'] for j in joints]),
                      np.array([gains[j]['i_clamp_max'] for j in joints])),)
    source = (f'in-process GA{" (PID)" if pid else ""}: seed {args.seed}, population '
              f'{args.population}, {args.generations} generations, normalization '
              f'{args.normalization}, {bounds_text(settings, args, paper)}, '
              f'{summary["evaluations"]} evaluations')
    if summary['at_bound']:
        source += ('; at the edge of its interval: '
                   + ', '.join(f'{h["joint"]} K{h.get("gain", "")} {h["bound"]}'
                               for h in summary['at_bound']))
    return mj_gains, source


def main(args):
    """Print Tables I-V for our ZN and MJ-OPD (and the paper's gains on its arm)."""
    from mjopd_ros.report.evaluate import tables_json

    task = task_from_args(args)
    paper = paper_presets(task)
    pid = args.controller == 'pid'
    check_integral_flags(args)
    hold = gains_from_args(args, 'hold_gains', task=None if paper else task)
    if not paper:
        gains_from_args(args, 'initial_gains', task=task)  # Usage errors before the work.
    mj_gains = None
    if args.gains_file:
        mj_gains = controller_of_file(args.gains_file, task.joints, task.robot.torque_limits)
        source = f'gains from {args.gains_file}'
    zn_results = run_zn(task, args, hold)
    if mj_gains is None:
        mj_gains, source = tuned_controller(task, args, zn_results)
    columns, integrals = comparison_columns(task, zn_results, mj_gains, pid)
    if args.json:
        extra = {'controller': 'pid', 'integral': integrals} if pid or integrals else {}
        print(json.dumps({'mj_opd_source': source,
                          'zn': ziegler_nichols.zn_json(zn_results),
                          **extra,
                          **tables_json(columns, joints=task.joints, paper=paper)}))
        return 0
    baseline = 'ZN-PID' if pid else 'ZN-PD'
    where = 'the default task' if paper else f'{task.robot.name} (the default task)'
    print(f'# MJ-OPD against {baseline} on {where}\n')
    print(f'MJ-OPD (our GA): {source}.')
    if pid:
        print('ZN-PID (our ZN: Kp = 0.6 Ku, Ki = 2 Kp / Tu, Kd = Kp Tu / 8): '
              + '; '.join(f'{j}: Ku={r.ku:.6g} N m/rad, Tu={r.tu:.6g} s'
                          for j, r in zn_results.items()) + '.\n')
    else:
        print('ZN-PD (our ZN): '
              + '; '.join(result_line(j, r) for j, r in zn_results.items()) + '.\n')
    for label, per_joint in integrals.items():
        print(f'{label}: integral Ki [N m/(rad s)] '
              + ', '.join(f'{j} {g["i"]:.6g} (clamp {g["i_clamp_min"]:g} to '
                          f'{g["i_clamp_max"]:g} N m)' for j, g in per_joint.items()) + '.')
    if integrals:
        print()
    print(markdown(columns, joints=task.joints, paper=paper))
    return 0
