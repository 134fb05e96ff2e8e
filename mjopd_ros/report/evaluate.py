"""
Offline evaluation of a recorded run: ``mjopd evaluate DIR [--json] [--out OUTDIR]``.

Reads the bag (:func:`mjopd_ros.bag.read_run`), measures every recorded
rollout with :func:`mjopd_ros.core.metrics.metrics` and writes into OUTDIR
(default: ``report/`` beside the bag directory, i.e. ``DIR/../report``):

- ``report.md``: a summary first (the tuned gains and whether they hit the
  search box, the final cost against the reference cost, the change of every
  metric against ZN-PD beside the paper's and whether it goes the paper's way),
  then Tables I-V with units, the paper's numbers and the ratios MJ-OPD /
  ZN-PD, the Eq. 14 cost of each rollout, the figures, the rollouts (each
  once) and the settings;
- ``tables.csv`` and ``tables.json``: the same tables in full precision;
- ``fig4_cost.png`` ... ``fig9_torque.png``: Figures 4-9, and
  ``cost_landscape.png``: the cost over (Kp, Kd) per joint from the GA's
  candidates, with the search box.

The comparison columns are the rollouts labelled ``zn-pd-paper``, ``zn-pd``,
``mj-opd`` and ``mj-opd-paper`` that the bag holds. ``--json`` prints
``{"rollouts": [{"label", "gains", "metrics", ...}], "candidates": n}``. A bad
bag prints one line, ``mjopd evaluate: error: <path>: ...``, and exits 2.

Any serial arm: a row (Tables) and a subplot row (Figures) per joint of the
settings' ``task.joints`` in chain order; the paper's numbers only for its arm.
"""

import json
import math
from pathlib import Path
import sys

from mjopd_ros.report.run import (costs_markdown, landscape_data, reference_costs,
                                  rollouts_lines, run_joints, run_paper, summary_markdown)
from mjopd_ros.report.settings import settings_lines
from mjopd_ros.report.tables import (column, column_joints, csv_text, LABELS, markdown, PAPER,
                                     paper_arm, rows)

PROG = 'mjopd evaluate'

COMPARISON = tuple(LABELS.items())
"""Labels of the comparison rollouts and their column names, in column order."""

FIGURE_LABELS = tuple(LABELS)
"""Rollouts drawn in Figures 5-9 (those that completed: a diverged one is left out)."""

REPORT_FILES = ('report.md', 'tables.csv', 'tables.json')


def default_outdir(bag_path):
    """Return the default report directory: ``report/`` beside the bag directory."""
    bag_path = Path(bag_path).absolute()
    return bag_path.parent / 'report'


def finite_or_none(value):
    """Return ``value`` with non-finite floats replaced by None (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    return value


def rollout_metrics(entry):
    """Return core metrics of a rollout entry, or None without a record of 2+ samples."""
    from mjopd_ros.core.metrics import metrics

    record = entry.get('record')
    if record is None or record.q.shape[0] < 2:
        return None
    return metrics(record)


def measured(run):
    """Return ``[(entry, metrics or None)]`` for every rollout of ``run``."""
    return [(entry, rollout_metrics(entry)) for entry in run.rollouts]


def comparison_columns(run, measured_rollouts=None):
    """Return report columns for the comparison rollouts that have metrics."""
    measured_rollouts = measured(run) if measured_rollouts is None else measured_rollouts
    latest = {}
    for entry, values in measured_rollouts:
        if values is not None:
            latest[entry['label']] = (entry, values)
    columns = []
    for label, _ in COMPARISON:
        if label in latest:
            entry, values = latest[label]
            columns.append(column(label, entry['kp'], entry['kd'], values,
                                  joints=run_joints(run)))
    return columns


def summary(run, measured_rollouts=None):
    """Return the ``--json`` document of a run."""
    measured_rollouts = measured(run) if measured_rollouts is None else measured_rollouts
    out = []
    for entry, values in measured_rollouts:
        out.append({'label': entry['label'], 'gains': entry['gains'], 'metrics': values,
                    'namespace': entry['namespace'], 'start_ns': entry['start_ns'],
                    'samples': entry['samples'], 'status': entry['status'],
                    'executed': entry['executed']})
    return finite_or_none({'rollouts': out, 'candidates': len(run.candidates)})


def _status_text(run):
    if run.status is None:
        return 'interrupted (no /mjopd/status: the recorder did not close the bag)'
    status = run.status
    text = str(status.get('state'))
    if status.get('reason'):
        text += f' ({status["reason"]})'
    if 'evaluations' in status:
        text += f', {status["evaluations"]} evaluations'
    return text


def report_markdown(run, columns, measured_rollouts, figures, notes=()):
    """Return the text of ``report.md`` (``notes``: lines under the figures)."""
    from mjopd_ros.report.deployable import final_lines, margins_lines, MARGINS_FIGURE

    del measured_rollouts
    lines = ['# MJ-OPD run report', '',
             f'- bag: `{run.path}`',
             f'- run status: {_status_text(run)}',
             f'- candidates recorded: {len(run.candidates)}; generations recorded: '
             f'{len(run.progress)}; checkpoints: {len(run.checkpoints)}',
             f'- layout {run.settings.get("layout")}, written by mjopd '
             f'{run.settings.get("version", "?")}', '']
    lines += summary_markdown(run, columns)
    lines += final_lines(run.status) + margins_lines(
        run.status, MARGINS_FIGURE if MARGINS_FIGURE in figures else None)
    lines += ['## Tables I-V', '']
    joints, paper = run_joints(run), run_paper(run)
    if columns:
        source = ('Ours from the recorded rollouts (rebuilt from `joint_states`, '
                  '`desired_joint_states` and the saturated `joint_commands`)')
        if paper:
            source += (", the paper's beside; \"as paper\": whether ours changes the same way "
                       "(lower, the same within 1 %, higher) as the paper's MJ-OPD against "
                       'its ZN-PD.')
        else:
            source += (f', a row per joint ({", ".join(joints)}); the paper gives numbers '
                       'only for its own 2-DOF arm.')
        lines += [source, '', markdown(columns, joints, paper)]
        lines += costs_markdown(run, columns)
    else:
        lines += ['No comparison rollout (zn-pd, mj-opd, ...) was recorded with its '
                  'streams.', '']
    from mjopd_ros.report.figures import CAPTIONS
    from mjopd_ros.report.motion import CAPTION, MOTION_FIGURE
    captions = dict(CAPTIONS, **{MOTION_FIGURE: CAPTION})
    lines += ['## Figures', '']
    lines += [f'![{captions.get(name, name)}]({name})' for name in figures
              if name != MARGINS_FIGURE]
    lines += [''] + [f'{note}' for note in notes] + ([''] if notes else [])
    lines += rollouts_lines(run) + settings_lines(run.settings)
    return '\n'.join(lines)


def tables_json(columns, joints=None, paper=None):
    """
    Return the JSON document of ``tables.json``.

    ``joints`` and ``paper`` as :func:`mjopd_ros.report.tables.rows` takes
    them; without the paper's numbers, ``paper`` is empty.
    """
    joints = column_joints(columns) if joints is None else tuple(joints)
    paper = paper_arm(joints) if paper is None else paper
    table_rows = [{'table': r['table'], 'quantity': r['quantity'], 'unit': r['unit'],
                   'joint': r['joint'],
                   'values': dict(zip([c['label'] for c in columns], r['values'])),
                   'paper': {'ZN-PD': r['paper'][0], 'MJ-OPD': r['paper'][1]},
                   'paper_ratio': r['paper_ratio'],
                   'ratios': {role: {'ratio': v[0], 'as_paper': v[1]}
                              for role, v in r['ratios'].items()}}
                  for r in rows(columns, joints, paper)]
    return finite_or_none({'columns': [{'label': c['label'], 'role': c['role'],
                                        'kp': list(c['kp']), 'kd': list(c['kd']),
                                        'metrics': c['metrics']} for c in columns],
                           'rows': table_rows,
                           'paper': {k: {j: list(v) for j, v in per.items()}
                                     for k, per in PAPER.items()} if paper else {}})


def write_report(run, outdir):
    """
    Write report.md, tables.csv, tables.json and the figures into ``outdir``.

    Returns
    -------
    tuple
        (list of written file names, the --json summary).

    """
    from mjopd_ros.report import figures

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    measured_rollouts = measured(run)
    columns = comparison_columns(run, measured_rollouts)
    records, left_out = {}, []
    for label, name in COMPARISON:
        entry = run.rollout(label)
        if label not in FIGURE_LABELS or entry is None:
            continue
        if entry['record'] is not None and entry['record'].q.shape[0] >= 2 \
                and entry['status'] == 'completed':
            records[name] = entry['record']
        else:
            left_out.append(f'{name.replace("ours: ", "")} ({entry["status"]})')
    series = figures.cost_series(run.progress, run.candidates)
    joints, paper = run_joints(run), run_paper(run)
    names = figures.write_figures(outdir, records, series,
                                  reference=reference_costs(run, columns),
                                  landscape=landscape_data(run, columns), joints=joints,
                                  left_out=left_out)
    motion, note = motion_figure(run, outdir)
    if left_out:
        note = ' '.join(filter(None, [note, 'Figs. 5-9 draw the comparison rollouts that '
                                      f'completed; not drawn: {", ".join(left_out)}.']))
    names += motion
    from mjopd_ros.report.deployable import margins_figure
    bode = margins_figure(run, outdir)
    names += [bode] if bode else []
    (outdir / 'report.md').write_text(
        report_markdown(run, columns, measured_rollouts, names, [note] if note else []),
        'utf-8')
    (outdir / 'tables.csv').write_text(csv_text(columns, joints, paper) if columns else '',
                                       'utf-8')
    (outdir / 'tables.json').write_text(
        json.dumps(tables_json(columns, joints, paper), indent=1) + '\n', 'utf-8')
    return list(REPORT_FILES) + names, summary(run, measured_rollouts)


def motion_figure(run, outdir):
    """
    Write the motion figure of the tuned rollout; return (file names, a note or None).

    The note says why there is no figure (no URDF in an old bag's settings, no tuned
    rollout recorded with its streams).
    """
    from mjopd_ros.report import motion

    entry = run.rollout('mj-opd')
    if entry is None or entry['record'] is None or entry['record'].q.shape[0] < 2:
        return [], ('No motion figure: the tuned rollout (mj-opd) was not recorded with its '
                    'streams.')
    robot = getattr(getattr(run, 'task', None), 'robot', None)
    kinematics, tool, why = motion.motion_source(robot, run_joints(run))
    if kinematics is None:
        return [], why[0].upper() + why[1:] + '.'
    gains = ', '.join(f'{j} Kp {g["p"]:.4g} Kd {g["d"]:.4g}' for j, g in entry['gains'].items())
    motion.motion_figure(outdir / motion.MOTION_FIGURE, kinematics, entry['record'], tool,
                         title=f'{LABELS["mj-opd"]}: {gains}')
    return [motion.MOTION_FIGURE], None


def evaluate_bag(path, outdir=None, *, recover_first=False):
    """
    Read the bag at ``path`` and write its report; return (outdir, files, summary, notes).

    Raises
    ------
    mjopd_ros.bag.BagError
        For a bad bag.
    OSError
        If the report cannot be written.

    """
    from mjopd_ros.bag import read_run, recover

    notes = []
    if recover_first:
        done = recover(path)
        if done['action'] == 'none':
            notes.append(f'{path}: nothing to recover, the bag reads fine')
        else:
            notes.append(f'{path}: recovered {done["messages"]} messages '
                         f'({done["action"]})')
    run = read_run(path)
    outdir = default_outdir(path) if outdir is None else Path(outdir)
    files, result = write_report(run, outdir)
    return outdir, files, result, notes


def add_arguments(parser):
    """Add the ``mjopd evaluate`` arguments to an argparse parser."""
    from mjopd_ros.cli.args import writable_directory

    parser.add_argument('bag', metavar='DIR', help='the bag directory of a run')
    parser.add_argument('--json', action='store_true',
                        help='print the per-rollout metrics as JSON')
    parser.add_argument('--out', metavar='OUTDIR', type=writable_directory,
                        help='where to write report.md, tables and figures '
                             '(default: DIR/../report)')
    parser.add_argument('--recover', action='store_true',
                        help='first rebuild metadata.yaml (and the MCAP index) of an '
                             'interrupted recording')


def run(args):
    """Run ``mjopd evaluate`` for parsed arguments; return the exit status."""
    from mjopd_ros.bag import BagError

    try:
        outdir, files, result, notes = evaluate_bag(args.bag, args.out,
                                                    recover_first=args.recover)
    except BagError as error:
        print(f'{PROG}: error: {error}', file=sys.stderr)
        return 2
    except OSError as error:
        target = error.filename or args.out
        print(f'{PROG}: error: cannot write the report to {target}: {error.strerror}',
              file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
        return 0
    for note in notes:
        print(note)
    print(f'wrote {len(files)} files to {outdir}: {", ".join(files)}')
    for entry in result['rollouts']:
        values = entry['metrics']
        if values is None:
            continue
        jerk = ', '.join(f'{j} {v["jerk_max"]:.4g}' for j, v in values.items())
        err = ', '.join(f'{j} {v["pos_err_rms"]:.3g}' for j, v in values.items())
        print(f'{entry["label"]}: {entry["status"]}, {entry["samples"]} samples, '
              f'jerk max {jerk} rad/s^3, position RMS error {err} rad')
    return 0


def evaluate_main(argv=None):
    """Run ``mjopd evaluate`` on ``argv`` (without the subcommand); return the exit status."""
    from mjopd_ros.cli.args import ArgumentParser

    parser = ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0].strip())
    add_arguments(parser)
    return run(parser.parse_args(sys.argv[1:] if argv is None else list(argv)))
