"""
Offline evaluation: ``mjopd evaluate`` and the evaluator node's offline mode.

report.md (a summary, Tables I-V with units, the paper's numbers and the
ratios, tuned gains, settings, figures linked), tables.csv, tables.json,
Figures 4-9 and the cost landscape as PNG; ``--json`` metrics equal to the
in-process metrics exactly.
"""

import csv
import io
import json
import subprocess
import sys

from mjopd_ros import cli
from mjopd_ros.bag import BagRecorder
from mjopd_ros.core.metrics import metrics, UNITS
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.core.rollout import simulate
from mjopd_ros.report import evaluate
from mjopd_ros.report.figures import figure_names
from mjopd_ros.report.tables import PAPER
from mjopd_ros.robots.models import paper_task
import pytest
from test_bag import MJ, small_tuning, write_run_bag, ZN

PNG = b'\x89PNG\r\n\x1a\n'
FIGURES = ['fig4_cost.png', 'fig5_position.png', 'fig6_velocity.png',
           'fig7_acceleration.png', 'fig8_jerk.png', 'fig9_torque.png', 'cost_landscape.png']


@pytest.fixture(scope='module')
def evaluated(tmp_path_factory):
    """Return (bag path, report dir, --json document, stdout) of one evaluated run."""
    run_dir = tmp_path_factory.mktemp('run')
    path = run_dir / 'bag'
    write_run_bag(path)
    capture = io.StringIO()
    stdout = sys.stdout
    sys.stdout = capture
    try:
        status = cli.main(['evaluate', str(path), '--json'])
    finally:
        sys.stdout = stdout
    assert status == 0
    return path, run_dir / 'report', json.loads(capture.getvalue()), capture.getvalue()


def test_default_outdir_is_report_beside_the_bag(evaluated):
    path, outdir, _, _ = evaluated
    assert evaluate.default_outdir(path) == outdir
    assert sorted(p.name for p in outdir.iterdir()) == sorted(
        ['report.md', 'tables.csv', 'tables.json'] + FIGURES + ['motion.png'])
    assert figure_names() == FIGURES


def test_figures_are_png_images(evaluated):
    from matplotlib.image import imread

    _, outdir, _, _ = evaluated
    for name in FIGURES:
        data = (outdir / name).read_bytes()
        assert data[:8] == PNG, name
        image = imread(outdir / name)
        assert image.shape[0] >= 400 and image.shape[1] >= 600, name


def test_json_metrics_equal_in_process_metrics(evaluated):
    _, _, document, text = evaluated
    assert text.count('\n') == 1  # One JSON line, nothing else.
    assert document['candidates'] == 15
    assert [r['label'] for r in document['rollouts']] == ['zn-pd', 'mj-opd']
    for entry, (kp, kd) in zip(document['rollouts'], (ZN, MJ)):
        assert entry['gains'] == {'joint1': {'p': kp[0], 'd': kd[0]},
                                  'joint2': {'p': kp[1], 'd': kd[1]}}
        assert entry['metrics'] == metrics(simulate(paper_task(), kp, kd))
        assert set(entry['metrics']['joint1']) == set(UNITS) | {'cost_terms'}
        assert entry['status'] == 'completed' and entry['executed'] == 'match'


def test_report_has_tables_units_gains_settings_and_figures(evaluated):
    _, outdir, _, _ = evaluated
    text = (outdir / 'report.md').read_text()
    for title in ('Table I: gains', 'Table II: acceleration squared error',
                  'Table III: produced jerk', 'Table IV: jerk squared error',
                  'Table V: produced torque'):
        assert f'### {title}' in text
    for unit in ('(rad/s^2)^2', 'rad/s^3', '(rad/s^3)^2', 'N m s', 'N m/rad'):
        assert f'| {unit} |' in text
    assert ('| quantity | unit | joint | ours: our ZN gains | ours: MJ-OPD (tuned) | '
            'paper: ZN-PD | paper: MJ-OPD | paper: MJ-OPD / ZN-PD | '
            'ours: tuned / our ZN gains | as paper |') in text
    assert '| Maximum | rad/s^3 | joint1 |' in text and '| 22.19 | 17.51 | 0.789 |' in text
    # Tuned gains (the mj-opd rollout), no bound hit.
    assert '| joint1 | 5611.43 | 969.85 | no |' in text
    assert text.index('## Summary') < text.index('## Tables I-V')
    assert '- run status: completed, 15 evaluations' in text
    assert 'layout="mjopd-bag/2"' in text  # The settings.
    for name in FIGURES:
        assert f']({name})' in text
    assert '| zn-pd | /w0 | 1.000 | 2001 | completed |' in text


def test_tables_csv_and_json_hold_full_precision(evaluated):
    _, outdir, document, _ = evaluated
    rows = list(csv.reader(io.StringIO((outdir / 'tables.csv').read_text())))
    assert rows[0] == ['table', 'quantity', 'unit', 'joint', 'ours: our ZN gains',
                       'ours: MJ-OPD (tuned)', 'paper: ZN-PD', 'paper: MJ-OPD',
                       'paper: MJ-OPD / ZN-PD', 'ours: tuned / our ZN gains', 'as paper']
    zn = document['rollouts'][0]['metrics']
    jerk = [r for r in rows if r[1] == 'Maximum' and r[2] == 'rad/s^3' and r[3] == 'joint2']
    assert float(jerk[0][4]) == zn['joint2']['jerk_max']
    assert float(jerk[0][6]) == PAPER['jerk_max']['joint2'][0]
    tables = json.loads((outdir / 'tables.json').read_text())
    assert [c['label'] for c in tables['columns']] == ['ours: our ZN gains',
                                                       'ours: MJ-OPD (tuned)']
    assert tables['columns'][1]['metrics'] == document['rollouts'][1]['metrics']
    assert tables['paper']['torque_total']['joint1'] == [1022.86, 1023.11]
    row = next(r for r in tables['rows'] if r['quantity'] == 'Total' and r['unit'] == 'N m s'
               and r['joint'] == 'joint1')
    assert row['values']['ours: MJ-OPD (tuned)'] == document['rollouts'][1]['metrics'][
        'joint1']['torque_total']


def test_out_option_and_text_output(evaluated, tmp_path, capsys):
    path, _, _, _ = evaluated
    out = tmp_path / 'elsewhere'
    assert cli.main(['evaluate', str(path), '--out', str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f'wrote 11 files to {out}: report.md, tables.csv')
    assert lines[0].endswith('cost_landscape.png, motion.png')
    assert lines[1].startswith('zn-pd: completed, 2001 samples, jerk max ')
    assert (out / 'fig9_torque.png').read_bytes()[:8] == PNG


def test_unwritable_outdir_is_one_line(evaluated, tmp_path, capsys):
    path, _, _, _ = evaluated
    blocker = tmp_path / 'file'
    blocker.write_text('')
    with pytest.raises(SystemExit) as info:  # Checked while parsing, before the bag is read.
        cli.main(['evaluate', str(path), '--out', str(blocker / 'report')])
    assert info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err == (f'mjopd evaluate: error: argument --out: {blocker} is not a '
                            'directory; expected a directory that exists or can be created\n')


def test_recover_option(tmp_path, capsys):
    path = tmp_path / 'bag'
    write_run_bag(path, tune=False)
    (path / 'metadata.yaml').unlink()
    assert cli.main(['evaluate', str(path), '--recover']) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f'{path}: recovered ') and out[0].endswith('(metadata)')
    assert (tmp_path / 'report' / 'report.md').exists()


def test_a_run_without_comparison_rollouts_still_reports(tmp_path, capsys):
    path = tmp_path / 'bag'
    with BagRecorder(path, {'task': paper_task()}) as recorder:
        small_tuning(paper_task(), recorder, 1, population=3, generations=2)
    assert cli.main(['evaluate', str(path), '--json']) == 0
    assert json.loads(capsys.readouterr().out) == {'rollouts': [], 'candidates': 1 + 2 * 5}
    text = (tmp_path / 'report' / 'report.md').read_text()
    assert 'No comparison rollout (zn-pd, mj-opd, ...) was recorded' in text
    assert 'MJ-OPD gains from the last checkpoint.' in text
    assert all((tmp_path / 'report' / name).exists() for name in FIGURES)


@pytest.mark.parametrize('argv, message', [
    ([], 'the following arguments are required: DIR'),
    (['a', '--bogus'], 'unrecognized arguments: --bogus'),
])
def test_evaluate_usage_errors(capsys, argv, message):
    with pytest.raises(SystemExit) as info:
        cli.main(['evaluate', *argv])
    assert info.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1] == f'mjopd evaluate: error: {message}'


@pytest.mark.ros
def test_evaluator_node_offline_mode(evaluated, tmp_path):
    path, _, document, _ = evaluated
    out = tmp_path / 'node-report'
    result = subprocess.run([sys.executable, '-m', 'mjopd_ros.nodes.evaluator', '--ros-args',
                             '-p', f'bag:={path}', '-p', f'out:={out}'],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert f'wrote 11 files to {out}' in result.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ['report.md', 'tables.csv', 'tables.json'] + FIGURES + ['motion.png'])
    tables = json.loads((out / 'tables.json').read_text())
    assert [c['metrics'] for c in tables['columns']] == [
        r['metrics'] for r in document['rollouts']]
    assert all(name in tables['columns'][0]['metrics'] for name in JOINT_NAMES)
