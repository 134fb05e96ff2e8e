"""
``mjopd robustness``: gains sets on fresh sampled plants (docs/design.md section 8).

Evaluates the gains sets in the order given (``--gains PRESET`` and ``--gains-file
FILE``, each repeatable, and one ``--kp/--kd`` set) on the nominal plant and on
``--samples`` plants drawn from ``--seed`` (never the plants of a tuning run: see
:mod:`mjopd_ros.report.robustness`), with the task and sensing flags of every
command. Prints per set, joint and metric the nominal value, median, 90th
percentile and worst, and the diverged and saturated-chatter rollouts; ``--json``
prints the JSON, ``--out DIR`` writes ``robustness.md``, ``robustness.json`` and
the box plots.
"""

import argparse
import json
import os
import sys

from mjopd_ros.cli.args import gain_pair, integer, UsageError, writable_directory
from mjopd_ros.cli.controller_options import joint_values
from mjopd_ros.cli.options import add_task_arguments, preset_name, PRESETS_TEXT
from mjopd_ros.cli.options import task_from_args
from mjopd_ros.cli.rollout import gains_of_file
from mjopd_ros.core import gains as gains_mod
from mjopd_ros.core.paper import traits
from mjopd_ros.core.robust import MAX_SAMPLES
from mjopd_ros.core.ziegler_nichols import holding_gains
from mjopd_ros.params.gains import GainsFileError, read_gains_by_joint
from mjopd_ros.report import robustness as report

HELP = 'evaluate gains sets on fresh sampled plants (median, p90, worst; divergences)'
MAX_SEED = 2 ** 32 - 1
MAX_SETS = 16
DEFAULT_SAMPLES = 200
OUTPUTS = (report.TABLE, 'robustness.json', report.COST_FIGURE, report.METRICS_FIGURE)


class _Ordered(argparse.Action):
    """Append ``(kind, value)`` to ``gain_sets``, keeping the order of the flags."""

    def __call__(self, parser, namespace, values, option_string=None):
        sets = list(getattr(namespace, 'gain_sets', None) or [])
        sets.append((self.dest, values))
        namespace.gain_sets = sets


def add_arguments(parser):
    """Add the ``mjopd robustness`` arguments."""
    group = parser.add_argument_group('gains sets (in the order given; the first is the '
                                      "cost's reference)")
    group.add_argument('--gains', dest='preset', action=_Ordered, type=preset_name,
                       metavar='PRESET', help=f'a preset ({PRESETS_TEXT}), repeatable; '
                       "default (no set given): the paper arm's zn-pd-paper and "
                       "mj-opd-paper, a URDF robot's holding gains")
    group.add_argument('--gains-file', dest='file', action=_Ordered, metavar='FILE',
                       help='a gains parameter file (mjopd tune --out FILE) or mjopd tune '
                            '--json output, repeatable; its label is the path')
    group.add_argument('--kp', dest='kp', action=_Ordered, type=gain_pair, metavar='A,B,...',
                       help='with --kd: one set (label kp/kd), Kp per joint (N m/rad)')
    group.add_argument('--kd', dest='kd', action=_Ordered, type=gain_pair, metavar='C,D,...',
                       help='with --kp: Kd per joint (N m s/rad)')
    group = parser.add_argument_group('sampled plants')
    group.add_argument('--samples', type=integer(1, MAX_SAMPLES), default=DEFAULT_SAMPLES,
                       metavar='N', help=f'sampled plants (1 to {MAX_SAMPLES}), default '
                       f'{DEFAULT_SAMPLES}')
    group.add_argument('--seed', type=integer(0, MAX_SEED), default=0, metavar='N',
                       help=f'evaluation seed (0 to {MAX_SEED}); the plants are drawn from '
                            'seed + 2^32, never a tuning seed; default 0')
    out = parser.add_argument_group('output')
    out.add_argument('--json', action='store_true', help='print the JSON on stdout')
    out.add_argument('--out', type=writable_directory, metavar='DIR',
                     help=f'write {", ".join(OUTPUTS)} into DIR (created if missing)')
    out.add_argument('--quiet', action='store_true', help='no progress line on stderr')
    add_task_arguments(parser)
    parser.set_defaults(gain_sets=None)


def _file_set(path, task):
    """Return the GainsSet of a gains file (PID when it has ``i`` for every joint)."""
    joints = task.joints
    kp, kd = gains_of_file(path, joints)
    gains = read_gains_by_joint(path)
    if not all('i' in gains[j] for j in joints):
        return report.GainsSet(path, kp, kd)
    limits = task.robot.torque_limits
    ki = tuple(float(gains[j]['i']) for j in joints)
    high = tuple(float(gains[j].get('i_clamp_max', limits[k])) for k, j in enumerate(joints))
    low = tuple(float(gains[j].get('i_clamp_min', -limits[k])) for k, j in enumerate(joints))
    return report.GainsSet(path, kp, kd, ki, low, high)


def gain_sets(args, task):
    """Return the :class:`~mjopd_ros.report.robustness.GainsSet` list of the flags."""
    given = args.gain_sets or []
    paper = traits(task.robot).reference_preset is not None  # The paper's presets apply.
    kinds = [kind for kind, _ in given]
    for flag in ('kp', 'kd'):
        if kinds.count(flag) > 1:
            raise UsageError(f'argument --{flag}: given {kinds.count(flag)} times; expected '
                             'one --kp/--kd set (give more sets with --gains-file)')
    if ('kp' in kinds) != ('kd' in kinds):
        missing = 'kd' if 'kp' in kinds else 'kp'
        raise UsageError(f'argument --{missing}: missing; expected both --kp A,B and --kd '
                         'C,D')
    if len([k for k in kinds if k != 'kd']) > MAX_SETS:
        raise UsageError(f'argument --gains: {len(kinds)} gains sets is too many; expected '
                         f'at most {MAX_SETS}')
    values = {k: v for k, v in given if k in ('kp', 'kd')}
    sets = []
    for kind, value in given:
        if kind == 'preset':
            if not paper:
                raise UsageError(f"argument --gains: {value} is the paper arm's; expected "
                                 f'--kp/--kd or --gains-file for {task.robot.name}')
            sets.append(report.GainsSet(value, *gains_mod.preset(value)))
        elif kind == 'file':
            try:
                sets.append(_file_set(value, task))
            except GainsFileError as exc:  # pragma: no cover - gains_of_file reads it first
                raise UsageError(f'argument --gains-file: {exc}') from None
        elif kind == 'kp':
            sets.append(report.GainsSet('kp/kd', joint_values(values['kp'], task.robot, '--kp'),
                                        joint_values(values['kd'], task.robot, '--kd')))
    if sets:
        return sets
    if paper:
        return [report.GainsSet(name, *gains_mod.preset(name))
                for name in ('zn-pd-paper', 'mj-opd-paper')]
    return [report.GainsSet('holding', *holding_gains(task))]


def write_outputs(out, data, sample_metrics):
    """Write ``robustness.md``, ``robustness.json`` and the box plots into ``out``."""
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, report.TABLE), 'w', encoding='utf-8') as f:
        f.write(report.markdown(data))
    with open(os.path.join(out, 'robustness.json'), 'w', encoding='utf-8') as f:
        json.dump(report.json_ready(data), f, indent=1)
        f.write('\n')
    report.write_figures(data, out, sample_metrics)


def main(args):
    """Run ``mjopd robustness``; return the exit status."""
    task = task_from_args(args)
    sets = gain_sets(args, task)

    def progress(done, total):
        if not args.quiet and not args.json and done == total:
            print(f'mjopd robustness: {total} rollouts done', file=sys.stderr)

    data, sample_metrics = report.evaluate(task, sets, args.samples, args.seed, progress)
    if args.out:
        try:
            write_outputs(args.out, data, sample_metrics)
        except OSError as exc:
            raise UsageError(f'argument --out: cannot write into {args.out} '
                             f'({exc.strerror}); expected a writable directory') from None
    if args.json:
        print(json.dumps(report.json_ready(data)))
    else:
        print(report.table(data))
    return 0
