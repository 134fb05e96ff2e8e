"""``mjopd compare``: Tables I-V, ZN-PD against MJ-OPD on the default task."""

import json

from mjopd_ros.cli.args import UsageError
from mjopd_ros.cli.options import add_ga_arguments, add_gains_arguments, add_task_arguments
from mjopd_ros.cli.options import gains_from_args, settings_from_args, task_from_args
from mjopd_ros.cli.zn import add_step_arguments, result_line, run_zn
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core import ziegler_nichols
from mjopd_ros.core.metrics import metrics
from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.core.rollout import simulate
from mjopd_ros.core.tuning import tune_inprocess
from mjopd_ros.params.gains import GainsFileError, read_gains
from mjopd_ros.report.tables import column, markdown

HELP = 'Tables I-V: ZN-PD against MJ-OPD'


def add_arguments(parser):
    """Add the ``mjopd compare`` arguments."""
    p = parser
    p.add_argument('--gains-file', metavar='FILE',
                   help='MJ-OPD gains from a parameter file or tune JSON instead of a GA run')
    p.add_argument('--json', action='store_true',
                   help='print the columns, the rows of Tables I-V (with units) and the ZN '
                        'results as JSON')
    add_step_arguments(p)
    add_gains_arguments(p, 'the initial gains of the GA (reference rollout, the joint not '
                           'being tuned) and the gains holding the other joint during ZN',
                        aliases=('--initial-gains', '--hold-gains'))
    add_ga_arguments(p)
    add_task_arguments(p)


def comparison_columns(task, zn_results, mj_gains):
    """Return report columns: ZN-PD (paper), ZN-PD (ours), MJ-OPD (ours), MJ-OPD (paper)."""
    zn_kp = tuple(zn_results[j].kp for j in JOINT_NAMES)
    zn_kd = tuple(zn_results[j].kd for j in JOINT_NAMES)
    controllers = [
        ('ZN-PD (paper gains)', *gains_mod.preset('zn-pd-paper')),
        ('ZN-PD (our ZN)', zn_kp, zn_kd),
        ('MJ-OPD (our GA)', *mj_gains),
        ('MJ-OPD (paper gains)', *gains_mod.preset('mj-opd-paper')),
    ]
    columns = []
    for label, kp, kd in controllers:
        record = simulate(task, kp, kd)
        columns.append(column(label, kp, kd, metrics(record)))
    return columns


def bounds_text(settings, args):
    """Return e.g. ``'zn bounds (paper ZN gains x Kp 0.1-10, Kd 0.1-30)'``."""
    bounds = settings.search_bounds()
    if bounds.kind == 'fixed':
        return 'fixed bounds (' + ', '.join(
            f'{g} [{lo:g}, {hi:g}]' for g, (lo, hi) in zip(('Kp', 'Kd'), bounds.for_joint(0))) \
            + ')'
    return (f'zn bounds ({args.zn_source} ZN gains x Kp {args.kp_factors[0]:g}-'
            f'{args.kp_factors[1]:g}, Kd {args.kd_factors[0]:g}-{args.kd_factors[1]:g})')


def main(args):
    """Print Tables I-V for ZN-PD and MJ-OPD on the default task."""
    from mjopd_ros.report.evaluate import tables_json

    task = task_from_args(args)
    hold = gains_from_args(args, 'hold_gains')
    initial = gains_from_args(args, 'initial_gains')
    zn_results = None
    if args.gains_file:
        try:
            mj_gains = read_gains(args.gains_file)
        except GainsFileError as exc:
            raise UsageError(f'argument --gains-file: {exc}; expected a gains parameter file '
                             'or tune JSON') from None
        source = f'gains from {args.gains_file}'
    else:
        zn_gains = None
        if args.bounds == 'zn' and args.zn_source == 'ours':  # Intervals from our ZN.
            zn_results = run_zn(task, args, hold)
            zn_gains = (tuple(zn_results[j].kp for j in JOINT_NAMES),
                        tuple(zn_results[j].kd for j in JOINT_NAMES))
        settings = settings_from_args(args, initial, zn_gains)
        tuning = tune_inprocess(task, settings)
        summary = tuning.summary()
        mj_gains = (tuple(summary['gains'][j]['p'] for j in JOINT_NAMES),
                    tuple(summary['gains'][j]['d'] for j in JOINT_NAMES))
        source = (f'in-process GA: seed {args.seed}, population {args.population}, '
                  f'{args.generations} generations, normalization {args.normalization}, '
                  f'{bounds_text(settings, args)}, {summary["evaluations"]} evaluations')
        if summary['at_bound']:
            source += ('; at the edge of its interval: '
                       + ', '.join(f'{h["joint"]} K{h["gain"]} {h["bound"]}'
                                   for h in summary['at_bound']))
    if zn_results is None:
        zn_results = run_zn(task, args, hold)
    columns = comparison_columns(task, zn_results, mj_gains)
    if args.json:
        print(json.dumps({'mj_opd_source': source,
                          'zn': ziegler_nichols.zn_json(zn_results),
                          **tables_json(columns)}))
        return 0
    print('# MJ-OPD against ZN-PD on the default task\n')
    print(f'MJ-OPD (our GA): {source}.')
    print('ZN-PD (our ZN): ' + '; '.join(result_line(j, r) for j, r in zn_results.items())
          + '.\n')
    print(markdown(columns))
    return 0
