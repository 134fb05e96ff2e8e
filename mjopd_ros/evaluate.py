"""
Offline evaluation of a recorded run: ``mjopd evaluate DIR [--json] [--out OUTDIR]``.

Reads the bag (:func:`mjopd_ros.bag.read_run`), measures every recorded
rollout with :func:`mjopd_ros.core.metrics.metrics` and writes into OUTDIR
(default: ``report/`` beside the bag directory, i.e. ``DIR/../report``):

- ``report.md``: run status, the tuned gains, Tables I-V with units and the
  paper's numbers beside ours, the rollouts, the figures and the settings;
- ``tables.csv`` and ``tables.json``: the same tables in full precision;
- ``fig4_cost.png`` ... ``fig9_torque.png``: Figures 4-9.

The comparison columns are the rollouts labelled ``zn-pd-paper``, ``zn-pd``,
``mj-opd`` and ``mj-opd-paper`` that the bag holds. ``--json`` prints
``{"rollouts": [{"label", "gains", "metrics", ...}], "candidates": n}``. A bad
bag prints one line, ``mjopd evaluate: error: <path>: ...``, and exits 2.
"""

import json
import math
from pathlib import Path
import sys

from mjopd_ros.core.robot import JOINT_NAMES
from mjopd_ros.report import column, csv_text, markdown, PAPER, rows

PROG = 'mjopd evaluate'

COMPARISON = (
    ('zn-pd-paper', 'ZN-PD (paper gains)'),
    ('zn-pd', 'ZN-PD'),
    ('mj-opd', 'MJ-OPD'),
    ('mj-opd-paper', 'MJ-OPD (paper gains)'),
)
"""Labels of the comparison rollouts and their column names, in column order."""

FIGURE_LABELS = ('zn-pd', 'mj-opd')
"""Rollouts drawn in Figures 5-9 (the paper's ZN-PD and MJ-OPD)."""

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
    for label, name in COMPARISON:
        if label in latest:
            entry, values = latest[label]
            columns.append(column(name, entry['kp'], entry['kd'], values))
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


def tuned_gains(run):
    """Return ``({joint: (kp, kd)}, source)`` of the run's tuned gains (empty if unknown)."""
    entry = run.rollout('mj-opd')
    if entry is not None:
        return ({name: (entry['kp'][j], entry['kd'][j]) for j, name in enumerate(JOINT_NAMES)},
                'the mj-opd rollout')
    for state in reversed(run.checkpoints):
        tuned = state.get('tuned') if isinstance(state, dict) else None
        if tuned:
            return ({name: tuple(tuned[name]) for name in JOINT_NAMES if name in tuned},
                    'the last checkpoint')
    return {}, None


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


def _fmt(value):
    if value is None or not isinstance(value, (int, float)):
        return '-'
    return f'{value:.6g}'


def report_markdown(run, columns, measured_rollouts, figures):
    """Return the text of ``report.md``."""
    lines = ['# MJ-OPD run report', '',
             f'- bag: `{run.path}`',
             f'- run status: {_status_text(run)}',
             f'- candidates recorded: {len(run.candidates)}; generations recorded: '
             f'{len(run.progress)}; checkpoints: {len(run.checkpoints)}',
             f'- layout {run.settings.get("layout")}, written by mjopd '
             f'{run.settings.get("version", "?")}', '']
    gains, source = tuned_gains(run)
    lines += ['## Tuned gains', '']
    if gains:
        lines += [f'MJ-OPD gains from {source}.', '',
                  '| joint | Kp (N m/rad) | Kd (N m s/rad) |', '|---|---|---|']
        lines += [f'| {joint} | {kp!r} | {kd!r} |' for joint, (kp, kd) in gains.items()]
    else:
        lines.append('No tuned gains recorded (no mj-opd rollout, no checkpoint).')
    lines += ['', '## Tables I-V', '']
    if columns:
        lines += ['Ours from the recorded rollouts (rebuilt from `joint_states`, '
                  '`desired_joint_states` and the saturated `joint_commands`), '
                  "the paper's beside.", '', markdown(columns)]
    else:
        lines += ['No comparison rollout (zn-pd, mj-opd, ...) was recorded with its '
                  'streams.', '']
    lines += ['## Figures', '']
    captions = ['Fig. 4: best cost per generation', 'Fig. 5: position', 'Fig. 6: velocity',
                'Fig. 7: acceleration', 'Fig. 8: jerk', 'Fig. 9: torque']
    lines += [f'![{caption}]({name})' for caption, name in zip(captions, figures)]
    lines += ['', '## Rollouts', '',
              '| label | namespace | start (s) | samples | status | Kp | Kd | '
              'executed_trajectory |', '|---|---|---|---|---|---|---|---|']
    for entry, values in measured_rollouts:
        del values
        lines.append(f'| {entry["label"]} | {entry["namespace"] or "/"} | '
                     f'{entry["start_ns"] / 1e9:.9f} | {entry["samples"]} | '
                     f'{entry["status"]} | {", ".join(_fmt(v) for v in entry["kp"])} | '
                     f'{", ".join(_fmt(v) for v in entry["kd"])} | {entry["executed"]} |')
    lines += ['', '## Settings', '', '```json',
              json.dumps(run.settings, indent=2, sort_keys=True), '```', '']
    return '\n'.join(lines)


def tables_json(columns):
    """Return the JSON document of ``tables.json``."""
    table_rows = [{'table': t, 'quantity': q, 'unit': u, 'joint': j,
                   'values': dict(zip([c['label'] for c in columns], values)),
                   'paper': {'ZN-PD': pz, 'MJ-OPD': pm}}
                  for t, q, u, j, values, pz, pm in rows(columns)]
    return finite_or_none({'columns': [{'label': c['label'], 'kp': list(c['kp']),
                                        'kd': list(c['kd']), 'metrics': c['metrics']}
                                       for c in columns],
                           'rows': table_rows,
                           'paper': {k: {j: list(v) for j, v in per.items()}
                                     for k, per in PAPER.items()}})


def write_report(run, outdir):
    """
    Write report.md, tables.csv, tables.json and Figures 4-9 into ``outdir``.

    Returns
    -------
    tuple
        (list of written file names, the --json summary).

    """
    from mjopd_ros import figures

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    measured_rollouts = measured(run)
    columns = comparison_columns(run, measured_rollouts)
    records = {}
    for label, name in COMPARISON:
        entry = run.rollout(label)
        if label in FIGURE_LABELS and entry is not None and entry['record'] is not None \
                and entry['record'].q.shape[0] >= 2:
            records[name] = entry['record']
    series = figures.cost_series(run.progress, run.candidates)
    names = figures.write_figures(outdir, records, series)
    (outdir / 'report.md').write_text(report_markdown(run, columns, measured_rollouts, names),
                                      'utf-8')
    (outdir / 'tables.csv').write_text(csv_text(columns) if columns else '', 'utf-8')
    (outdir / 'tables.json').write_text(json.dumps(tables_json(columns), indent=1) + '\n',
                                        'utf-8')
    return list(REPORT_FILES) + names, summary(run, measured_rollouts)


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
        jerk = ', '.join(f'{j} {values[j]["jerk_max"]:.4g}' for j in JOINT_NAMES)
        err = ', '.join(f'{j} {values[j]["pos_err_rms"]:.3g}' for j in JOINT_NAMES)
        print(f'{entry["label"]}: {entry["status"]}, {entry["samples"]} samples, '
              f'jerk max {jerk} rad/s^3, position RMS error {err} rad')
    return 0


def evaluate_main(argv=None):
    """Run ``mjopd evaluate`` on ``argv`` (without the subcommand); return the exit status."""
    from mjopd_ros.cli.args import ArgumentParser

    parser = ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0].strip())
    add_arguments(parser)
    return run(parser.parse_args(sys.argv[1:] if argv is None else list(argv)))
