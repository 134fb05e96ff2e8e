"""
The report for any serial arm: a row per joint in chain order, figures for 6 and 7 joints.

Inputs are constructed (metrics, records, runs as ``SimpleNamespace``), so the
tests need neither a URDF nor a rollout of an n-joint arm: a UR5e's 6 joints,
a Panda's 7, and the paper's arm, whose output stays as before.
"""

import json
import math
from types import SimpleNamespace

from matplotlib.image import imread
from mjopd_ros.core.metrics import UNITS
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.report import claims
from mjopd_ros.report import evaluate
from mjopd_ros.report import figures
from mjopd_ros.report import run as run_report
from mjopd_ros.report import tables
import numpy as np
import pytest

UR5E = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
        'wrist_2_joint', 'wrist_3_joint')
PANDA = tuple(f'panda_joint{i}' for i in range(1, 8))
PNG = b'\x89PNG\r\n\x1a\n'
TERMS = ('E', 'J', 'T', 'dT')


def constructed_metrics(scale, joints):
    """Return metrics whose every value is ``scale`` times a base value times the joint's rank."""
    base = {key: 1.0 + i for i, key in enumerate(UNITS)}
    return {joint: dict({key: scale * v * (j + 1) for key, v in base.items()},
                        cost_terms=dict.fromkeys(TERMS, scale))
            for j, joint in enumerate(joints)}


def columns(joints, tuned_scale=0.5):
    """Return ZN-PD (paper gains), our ZN and tuned columns; the tuned gains as a dict."""
    n = len(joints)
    return [tables.column('zn-pd-paper', [100.0 * (j + 1) for j in range(n)], [10.0] * n,
                          constructed_metrics(1.0, joints)),
            tables.column('zn-pd', [200.0] * n, [20.0] * n, constructed_metrics(2.0, joints)),
            tables.column('mj-opd', {j: 300.0 + i for i, j in enumerate(joints)},
                          dict.fromkeys(joints, 30.0), constructed_metrics(tuned_scale, joints))]


def parse_tables(text):
    """Return ``{table title: (header, [cells of each row])}`` of Markdown tables."""
    out, title = {}, None
    for line in text.splitlines():
        if line.startswith('### '):
            title = line[4:]
            out[title] = (None, [])
        elif line.startswith('|') and title is not None and not set(line) <= set('|-'):
            cells = [c.strip() for c in line.strip('|').split('|')]
            if out[title][0] is None:
                out[title] = (cells, [])
            else:
                out[title][1].append(cells)
    return out


def test_tables_have_a_row_per_joint_in_chain_order_and_no_paper_columns():
    cols = columns(UR5E)
    assert tables.column_joints(cols) == UR5E
    assert cols[2]['kp'] == tuple(300.0 + i for i in range(6))  # The dict in chain order.
    parsed = parse_tables(tables.markdown(cols))
    assert len(parsed) == len(tables.TABLES)
    for title, quantities in tables.TABLES:
        header, cells = parsed[title]
        assert not any(h.startswith('paper') or h == 'as paper' for h in header), header
        assert header[:6] == ['quantity', 'unit', 'joint'] + [c['label'] for c in cols]
        assert [row[2] for row in cells] == list(UR5E) * len(quantities)
    gains = parsed['Table I: gains of the joint controllers'][1]
    assert [row[5] for row in gains[:6]] == [f'{300.0 + i:.1f}' for i in range(6)]
    assert all(row['paper'] == (None, None) and row['paper_ratio'] is None
               for row in tables.rows(cols))
    jerk = parsed['Table III: produced jerk'][1]
    assert [row[-2:] for row in jerk] == [['0.500', '0.250']] * 12  # Ratios, no marks.


def test_csv_json_and_summary_without_the_paper():
    cols = columns(UR5E)
    lines = tables.csv_text(cols).splitlines()
    assert lines[0] == ('table,quantity,unit,joint,ours: paper ZN-PD gains,ours: our ZN gains,'
                        'ours: MJ-OPD (tuned),ours: tuned / paper ZN-PD gains,'
                        'ours: tuned / our ZN gains')
    assert [line.split(',')[3] for line in lines[1:7]] == list(UR5E)
    document = evaluate.tables_json(cols)
    assert document['paper'] == {}
    assert [r['joint'] for r in document['rows'][:6]] == list(UR5E)
    summary = claims.changes_markdown(cols)
    assert 'Lower in 36 of 36 rows' in summary[0] and "the paper's" not in summary[0]
    rows = [line for line in summary if line.startswith('| Table')]
    assert len(rows) == 6 * 6 and all(r.endswith('| -50 % |') for r in rows)


def test_the_paper_columns_only_for_the_paper_arm():
    assert tables.paper_arm(JOINT_NAMES) and tables.paper_arm(JOINT_NAMES, 'paper_2dof')
    assert not tables.paper_arm(JOINT_NAMES, 'my_scara')  # Same names, another robot.
    assert not tables.paper_arm(UR5E) and not tables.paper_arm(UR5E, 'paper_2dof')
    for settings, name in (({}, None), ({'task': {'robot': {'m1': 1.0}}}, None),
                           ({'task': {'robot': {'name': 'ur5e'}}}, 'ur5e'),
                           ({'task': {'robot_name': 'panda'}}, 'panda'),
                           ({'robot': 'paper_2dof'}, 'paper_2dof')):
        assert run_report.robot_name(settings) == name
    paper = columns(JOINT_NAMES)
    text = tables.markdown(paper)
    assert text == tables.markdown(paper, JOINT_NAMES, True)
    assert '| paper: ZN-PD | paper: MJ-OPD |' in text and 'as paper' in text
    other = tables.markdown(paper, paper=False)  # e.g. a URDF arm naming joint1, joint2.
    assert 'paper:' not in other and 'as paper' not in other
    assert evaluate.tables_json(paper)['paper'] == {
        k: {j: list(v) for j, v in per.items()} for k, per in tables.PAPER.items()}


def run_with(joints, robot='ur5e', rollouts=(), progress=(), candidates=(), settings=None):
    """Return a stand-in for a bag's run of an arm with ``joints``."""
    task = {'joints': list(joints), 'robot': {'name': robot, 'torque_limits': [50.0] * 6}}
    settings = dict({'task': task, 'tuning': {'kp_bounds': [0.0, 1e3], 'kd_bounds': [0.0, 1e2],
                                              'population': 4, 'generations': 3}},
                    **(settings or {}))
    by_label = {e['label']: e for e in rollouts}
    return SimpleNamespace(settings=settings, rollouts=list(rollouts), progress=list(progress),
                           candidates=list(candidates), checkpoints=[], status=None, path='bag',
                           rollout=by_label.get)


def entry(label, kp, kd, joints, record=None):
    """Return a rollout entry as read_run gives it."""
    kp_list, kd_list = tables.per_joint(kp, joints), tables.per_joint(kd, joints)
    return {'label': label, 'namespace': '/w0', 'start_ns': 10**9, 'end_ns': 3 * 10**9,
            'samples': 201, 'status': 'completed', 'kp': kp, 'kd': kd, 'executed': 'match',
            'gains': {j: {'p': kp_list[i], 'd': kd_list[i]} for i, j in enumerate(joints)},
            'record': record}


def test_run_sections_for_six_joints():
    kp = [999.5, 500.0, 400.0, 300.0, 200.0, 100.0]  # shoulder_pan at its upper bound.
    kd = dict.fromkeys(UR5E, 50.0)
    run = run_with(UR5E, rollouts=[entry('mj-opd', kp, kd, UR5E)],
                   progress=[{'joint': j, 'generation': 1, 'best_cost': 1.0 + i}
                             for i, j in enumerate(UR5E[::-1])])
    assert run_report.run_joints(run) == UR5E and not run_report.run_paper(run)
    gains, source = run_report.tuned_gains(run)
    assert list(gains) == list(UR5E) and gains['wrist_3_joint'] == (100.0, 50.0)
    intervals, kind = run_report.search_intervals(run)
    assert list(intervals) == list(UR5E) and kind == 'fixed'
    cols = columns(UR5E)
    lines = run_report.summary_markdown(run, cols)
    text = '\n'.join(lines)
    assert 'shoulder_pan_joint Kp at the upper bound 1000' in text
    assert [line.split(' | ')[0][2:] for line in lines
            if line.startswith('| ') and line.endswith(' | no |')] == list(UR5E[1:])
    assert "Absolute values are not comparable with the paper's" not in text
    assert run_report.final_costs(run) == {j: 6.0 - i for i, j in enumerate(UR5E)}
    costs = run_report.costs_markdown(run, cols)
    assert [line.split(' | ')[2] for line in costs if line.startswith('| L |')] == list(UR5E)
    rollouts = run_report.rollouts_lines(run)
    assert '| 999.5, 500, 400, 300, 200, 100 | 50, 50, 50, 50, 50, 50 |' in rollouts[-2]
    landscape = run_report.landscape_data(run, cols)
    assert landscape['joints'] == UR5E
    assert landscape['marks'][tables.LABELS['mj-opd']]['elbow_joint'] == (302.0, 30.0)


def test_rollout_cost_and_reference_follow_the_joint_order():
    values = constructed_metrics(2.0, UR5E)
    reference = {t: [1.0, 2.0, 4.0, 1.0, 1.0, 1.0] for t in TERMS}
    objective = (dict.fromkeys(TERMS, 1.0), reference)
    assert run_report.rollout_cost(values, 'elbow_joint', objective) == pytest.approx(2.0)
    assert run_report.rollout_cost(values, 'shoulder_lift_joint', objective) == 4.0
    by_name = (dict.fromkeys(TERMS, 1.0), {t: dict(zip(UR5E, reference[t])) for t in TERMS})
    assert run_report.rollout_cost(values, 'elbow_joint', by_name) == pytest.approx(2.0)


def record(joints, seed=0, samples=101, dt=0.01):
    """
    Return a constructed rollout record of ``len(joints)`` joints (arrays (K, n)).

    Every record moves to the same goal (as the comparison rollouts of one task do);
    ``seed`` draws its torques.
    """
    goal = np.random.default_rng(0).uniform(-1.0, 1.0, len(joints))
    rng = np.random.default_rng(seed)
    rng.uniform(-1.0, 1.0, len(joints))
    t = np.arange(samples) * dt
    s = t / t[-1]
    q_des = np.outer(10 * s**3 - 15 * s**4 + 6 * s**5, goal)
    qd_des = np.gradient(q_des, dt, axis=0)
    qdd_des = np.gradient(qd_des, dt, axis=0)
    q = q_des + 1e-3 * np.sin(7 * t)[:, None]
    return SimpleNamespace(t=t, dt=dt, q=q, qd=np.gradient(q, dt, axis=0), q_des=q_des,
                           qd_des=qd_des, qdd_des=qdd_des,
                           jerk_des=np.gradient(qdd_des, dt, axis=0),
                           tau=rng.normal(0.0, 1.0, (samples, len(joints))))


@pytest.mark.parametrize('joints', [UR5E, PANDA], ids=['ur5e', 'panda'])
def test_signal_figures_have_a_row_per_joint(tmp_path, joints):
    records = {tables.LABELS['zn-pd']: record(joints, 1),
               tables.LABELS['mj-opd']: record(joints, 2)}
    for number, quantity, title, unit in (figures.SIGNALS[0], figures.SIGNALS[-1]):
        path = tmp_path / figures.figure_name(number, quantity)
        figure = figures.signal_figure(path, number, quantity, title, unit, records, joints)
        assert len(figure.axes) == 2 * len(joints)
        assert [ax.get_ylabel() for ax in figure.axes[::2]] == list(joints)
        assert f'the {len(joints)} joints, {joints[0]} to {joints[-1]}' in \
            figure.get_suptitle()
        assert path.read_bytes()[:8] == PNG
    image = imread(path)
    assert image.shape[0] > image.shape[1] >= 800  # Taller for more joints.
    default = figures.signal_figure(tmp_path / 'd.png', 5, 'position', 'Position', 'rad',
                                    records)
    assert len(default.axes) == 2 * len(joints)  # Joint count from the records' columns.


@pytest.mark.parametrize('joints', [UR5E, PANDA], ids=['ur5e', 'panda'])
def test_cost_figure_rows_in_chain_order_title_in_tuning_order(tmp_path, joints):
    progress = [{'joint': j, 'generation': g, 'best_cost': 10.0 - g, 'mean_cost': 12.0 - g}
                for j in joints[::-1] for g in (1, 2, 3)]
    series = figures.cost_series(progress, [])
    assert list(series) == list(joints[::-1])
    figure = figures.cost_figure(tmp_path / 'c.png', series, dict.fromkeys(joints, 11.0))
    assert [ax.get_title().split(':')[0] for ax in figure.axes] == list(joints)
    title = ' '.join(figure.get_suptitle().split())
    order = ', '.join(joints[::-1][:-1]) + ', then ' + joints[0]
    assert title == f'Fig. 4: best cost per generation (GA order: {order})'
    assert (tmp_path / 'c.png').read_bytes()[:8] == PNG


def candidates(joints):
    """Return 12 constructed candidates per joint: a bowl of cost over (Kp, Kd)."""
    rng = np.random.default_rng(3)
    return [{'joint': j, 'generation': 1, 'kp': kp, 'kd': kd,
             'cost': 1.0 + ((kp - 500) / 1e3) ** 2 + ((kd - 50) / 1e2) ** 2}
            for j in joints[::-1] for kp, kd in rng.uniform((0, 0), (1e3, 1e2), (12, 2))]


@pytest.mark.parametrize('joints', [UR5E, PANDA], ids=['ur5e', 'panda'])
def test_landscape_has_a_panel_per_joint(tmp_path, joints):
    box = {j: {'kp': (0.0, 1e3), 'kd': (0.0, 1e2)} for j in joints}
    marks = {tables.LABELS['mj-opd']: {j: (400.0, 40.0) for j in joints}}
    figure = figures.landscape_figure(tmp_path / 'l.png', candidates(joints), box, marks)
    plots = [ax for ax in figure.axes if ax.get_xlabel().endswith('Kp (N m/rad)')]
    assert [ax.get_xlabel().split()[0] for ax in plots] == list(joints)
    for ax in plots:
        assert [p.get_label() for p in ax.patches] == ['search box']
        assert tables.LABELS['mj-opd'].replace('ours: ', '') in [
            line.get_label() for line in ax.get_lines()]
    assert (tmp_path / 'l.png').read_bytes()[:8] == PNG


def test_paper_figures_read_as_before(tmp_path):
    series = figures.cost_series([{'joint': j, 'generation': 1, 'best_cost': 2.0}
                                  for j in ('joint2', 'joint1')], [])
    figure = figures.cost_figure(tmp_path / 'c.png', series)
    assert figure.get_suptitle() == ('Fig. 4: best cost per generation '
                                     '(GA order: joint2, then joint1)')
    assert [ax.get_title().split(':')[0] for ax in figure.axes] == list(JOINT_NAMES)
    records = {tables.LABELS['mj-opd']: record(JOINT_NAMES)}
    figure = figures.signal_figure(tmp_path / 's.png', 5, 'position', 'Position', 'rad',
                                   records)
    assert figure.get_suptitle() == ('Fig. 5: Position of joints 1 and 2 '
                                     '(right: actual - desired)')
    assert [ax.get_ylabel() for ax in figure.axes] == [
        'joint1 position (rad)', 'joint1 error actual - desired (rad)',
        'joint2 position (rad)', 'joint2 error actual - desired (rad)']


def test_evaluate_writes_the_report_of_a_seven_joint_run(tmp_path, monkeypatch):
    joints = PANDA
    rollouts = [entry(label, [100.0 * (i + 1)] * 7, [10.0 * (i + 1)] * 7, joints,
                      record(joints, i))
                for i, label in enumerate(('zn-pd', 'mj-opd'))]
    metrics = {'zn-pd': constructed_metrics(1.0, joints),
               'mj-opd': constructed_metrics(0.5, joints)}
    monkeypatch.setattr(evaluate, 'rollout_metrics', lambda e: metrics[e['label']])
    run = run_with(joints, 'panda', rollouts, candidates=candidates(joints))
    files, summary = evaluate.write_report(run, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(files)
    report = (tmp_path / 'report.md').read_text('utf-8')
    assert 'a row per joint (panda_joint1, panda_joint2' in report
    assert 'paper: ZN-PD' not in report and 'as paper' not in report
    document = json.loads((tmp_path / 'tables.json').read_text('utf-8'))
    assert document['paper'] == {}
    table_one = [r for r in document['rows'] if r['quantity'] == 'Kp']
    assert [r['joint'] for r in table_one] == list(joints)
    assert [r['values']['ours: MJ-OPD (tuned)'] for r in table_one] == [200.0] * 7
    assert all(not math.isnan(r['ratios']['zn-pd']['ratio']) for r in document['rows'])
    assert [r['label'] for r in summary['rollouts']] == ['zn-pd', 'mj-opd']
    for name in figures.figure_names():
        assert (tmp_path / name).read_bytes()[:8] == PNG, name
