"""
The report's verdict: ratio columns, 'as paper' marks, bound hits, each rollout once.

Columns are built from constructed metrics, so every expected number is known
without a rollout; the tables are parsed back from the Markdown.
"""

from types import SimpleNamespace

from mjopd_ros.core.metrics import UNITS
from mjopd_ros.core.paper import JOINT_NAMES
from mjopd_ros.report import claims
from mjopd_ros.report import run as run_report
from mjopd_ros.report import tables as report
from mjopd_ros.report.settings import settings_lines
import pytest


def constructed_metrics(scale):
    """Return metrics whose every value is ``scale`` times a fixed base value."""
    base = {key: 1.0 + i for i, key in enumerate(UNITS)}
    return {joint: dict({key: scale * v * (j + 1) for key, v in base.items()},
                        cost_terms={'E': scale, 'J': scale, 'T': scale, 'dT': scale})
            for j, joint in enumerate(JOINT_NAMES)}


def columns(tuned_scale=0.5, zn_scale=1.0, ours_scale=2.0):
    """Return paper-gains ZN-PD, our ZN and tuned columns with constructed metrics."""
    return [report.column('zn-pd-paper', (8550.0, 160.0), (415.0, 15.0),
                          constructed_metrics(zn_scale)),
            report.column('zn-pd', (58000.0, 2800.0), (259.0, 11.5),
                          constructed_metrics(ours_scale)),
            report.column('mj-opd', (10000.0, 10000.0), (986.0, 40.0),
                          constructed_metrics(tuned_scale))]


def parse_tables(text):
    """Return ``{table title: [row dict by header]}`` of a Markdown report text."""
    tables, title, header = {}, None, None
    for line in text.splitlines():
        if line.startswith('### '):
            title, header = line[4:], None
            tables[title] = []
        elif line.startswith('|') and title is not None:
            cells = [c.strip() for c in line.strip('|').split('|')]
            if header is None:
                header = cells
            elif not set(line) <= set('|-'):
                tables[title].append(dict(zip(header, cells)) | {'_cells': cells})
    return tables


def test_ratio_columns_equal_the_metric_ratios():
    cols = columns(tuned_scale=0.5, zn_scale=1.0, ours_scale=2.0)
    for row in report.rows(cols):
        tuned = report.value(cols[2], row['key'], row['joint'])
        for i, role in ((0, 'zn-pd-paper'), (1, 'zn-pd')):
            direct = tuned / report.value(cols[i], row['key'], row['joint'])
            assert row['ratios'][role][0] == direct
        if row['paper'][0] is not None:
            assert row['paper_ratio'] == row['paper'][1] / row['paper'][0]
    tables = parse_tables(report.markdown(cols))
    jerk = tables['Table III: produced jerk']
    assert [r['ours: tuned / paper ZN-PD gains'] for r in jerk] == ['0.500'] * 4
    assert [r['ours: tuned / our ZN gains'] for r in jerk] == ['0.250'] * 4
    paper = [report.PAPER[k][j][1] / report.PAPER[k][j][0]
             for k in ('jerk_max', 'jerk_total') for j in JOINT_NAMES]
    assert [r['paper: MJ-OPD / ZN-PD'] for r in jerk] == [f'{p:.3f}' for p in paper]
    gains = tables['Table I: gains of the joint controllers'][0]
    assert gains['ours: tuned / paper ZN-PD gains'] == '1.17'  # 10000 / 8550, 3 digits.


def test_direction_mark_flips_with_the_metrics():
    lower = parse_tables(report.markdown(columns(tuned_scale=0.5)))
    higher = parse_tables(report.markdown(columns(tuned_scale=2.0)))
    same = parse_tables(report.markdown(columns(tuned_scale=1.005)))
    row = {name: t['Table IV: jerk squared error'][0]['_cells'] for name, t in
           (('lower', lower), ('higher', higher), ('same', same))}
    header = lower['Table IV: jerk squared error'][0]
    at = list(header).index('ours: tuned / paper ZN-PD gains') + 1  # Its 'as paper'.
    assert row['lower'][at] == 'yes (both lower)'  # The paper's jerk error falls too.
    assert row['higher'][at] == 'no (ours higher, paper lower)'
    assert row['same'][at] == 'no (ours same, paper lower)'
    _, changed = claims.changes(columns(tuned_scale=0.5))
    assert claims.claims_held(changed) == (6, 8)  # The 2 peak torques: the paper's 'same'.
    assert claims.claims_held(claims.changes(columns(tuned_scale=2.0))[1]) == (0, 8)


@pytest.mark.parametrize('ours, paper, mark', [
    (0.5, 0.7, 'yes (both lower)'), (1.5, 0.7, 'no (ours higher, paper lower)'),
    (1.004, 0.998, 'yes (both same)'), (0.5, None, '-'), (None, 0.5, '-'),
    (1.2, 1.3, 'yes (both higher)'),
])
def test_as_paper(ours, paper, mark):
    assert report.as_paper(ours, paper) == mark


def test_summary_changes_table_in_percent():
    lines = claims.changes_markdown(columns(tuned_scale=0.5))
    assert "6 of the paper's 8 claims hold" in lines[0]  # 2 paper peak torques 'same'.
    rows = [line for line in lines if line.startswith('| Table')]
    assert len(rows) == 12
    assert all('| -50 % |' in r for r in rows)
    assert claims.changes_markdown(columns()[:1]) == []  # No tuned column: no summary.


def test_old_column_names_map_to_the_one_scheme():
    for old, role in (('ZN-PD (paper gains)', 'zn-pd-paper'), ('ZN-PD (our ZN)', 'zn-pd'),
                      ('MJ-OPD (our GA)', 'mj-opd'), ('MJ-OPD (paper gains)', 'mj-opd-paper')):
        col = report.column(old, (1.0, 1.0), (1.0, 1.0), constructed_metrics(1.0))
        assert (col['role'], col['label']) == (role, report.LABELS[role])
    assert report.column('custom', (1, 1), (1, 1), {})['label'] == 'custom'


def test_number_formats_are_consistent_per_column():
    assert report.fmt_column([8550.0, 160.0, 415.0, 15.0]) == ['8550', '160.0', '415.0', '15.00']
    assert report.fmt_column([1637948.12, 2.187]) == ['1.638e+06', '2.187e+00']
    assert report.fmt_column([1.851e-05, 0.0136]) == ['1.851e-05', '1.360e-02']
    assert report.fmt_column([None, 0.5]) == ['-', '0.5000']
    cols = columns()
    cols[2]['metrics']['joint2']['accel_sq_error'] = 2e-7
    table = parse_tables(report.markdown(cols))['Table II: acceleration squared error']
    assert all('e' in r['ours: MJ-OPD (tuned)'] for r in table)


@pytest.mark.parametrize('r, text', [(0.5, '-50 %'), (1.003, '+0.3 %'), (0.005, '-99.5 %'),
                                     (3.0, '+200 %'), (None, '-')])
def test_percent(r, text):
    assert report.percent(r) == text


def run_with(settings, rollouts=(), candidates=(), progress=(), checkpoints=()):
    """Return a stand-in for a bag's run with just what run_report reads."""
    return SimpleNamespace(settings=settings, rollouts=list(rollouts),
                           candidates=list(candidates), progress=list(progress),
                           checkpoints=list(checkpoints), path='bag', status=None,
                           rollout=lambda label: None)


def test_bound_hits_within_one_percent_of_the_width():
    box = {'kp': (0.0, 10000.0), 'kd': (0.0, 1000.0)}
    assert run_report.bound_hits(10000.0, 500.0, box) == ['Kp at the upper bound 10000']
    assert run_report.bound_hits(9901.0, 9.0, box) == ['Kp at the upper bound 10000',
                                                       'Kd at the lower bound 0']
    assert run_report.bound_hits(9899.0, 11.0, box) == []
    run = run_with({'tuning': {'kp_bounds': [100.0, 200.0], 'kd_bounds': [0.0, 10.0]}})
    assert run_report.search_box(run) == {'kp': (100.0, 200.0), 'kd': (0.0, 10.0)}
    assert run_report.bound_hits(101.0, 5.0, run_report.search_box(run)) == [
        'Kp at the lower bound 100']
    assert run_report.search_box(run_with({})) == {}


def entry(label, start_ns):
    """Return a rollout entry as read_run gives it (without a record)."""
    return {'label': label, 'namespace': '/w0', 'start_ns': start_ns,
            'end_ns': start_ns + 2 * 10**9, 'samples': 2001, 'status': 'completed',
            'kp': (1.0, 2.0), 'kd': (3.0, 4.0), 'executed': 'match'}


def test_each_rollout_once():
    # An elite that stays best is indexed again on the same window.
    rollouts = [entry('best/joint2/1', 10**9), entry('best/joint2/2', 4 * 10**9),
                entry('best/joint2/3', 4 * 10**9), entry('zn-pd', 7 * 10**9)]
    run = run_with({'tuning': {'population': 4, 'generations': 3}}, rollouts,
                   candidates=[{'joint': ''}] + [{'joint': 'joint2'}] * 10)
    lines = run_report.rollouts_lines(run)
    rows = [line for line in lines if line.startswith('| ') and not line.startswith('| labels')]
    assert len(rows) == 3
    assert rows[1].startswith('| best/joint2/2, best/joint2/3 | /w0 | 4.000 |')
    assert sum(line.count('best/joint2/3') for line in lines) == 1
    text = '\n'.join(lines)
    assert '11 recorded = 10 GA evaluations + 1 reference rollout' in text
    assert 'M + (N - 1)(M - 1) = 4 + 2 x 3 = 10 evaluations' in text


def test_pid_and_sampled_plant_rollouts_get_their_columns():
    plain = run_with({'tuning': {'population': 4, 'generations': 3}},
                     [entry('best/joint2/1', 10**9)], candidates=[{'joint': ''}])
    header = '| labels | namespace | start (s) | samples | status | Kp | Kd | ' \
             'executed_trajectory |'
    assert header in run_report.rollouts_lines(plain)  # PD on the nominal plant: as before.
    best = dict(entry('best/joint2/1', 10**9), ki=(5.0, 6.0), plant=0)
    comparison = dict(entry('zn-pd', 4 * 10**9), ki=None, plant=None)
    run = run_with({'tuning': {'population': 4, 'generations': 3}}, [best, comparison],
                   candidates=[{'joint': ''}])
    lines = run_report.rollouts_lines(run)
    assert '| labels | namespace | start (s) | samples | status | Kp | Kd | Ki | plant | ' \
           'executed_trajectory |' in lines
    assert '| best/joint2/1 | /w0 | 1.000 | 2001 | completed | 1, 2 | 3, 4 | 5, 6 | ' \
           'sampled 0 | match |' in lines
    assert '| zn-pd | /w0 | 4.000 | 2001 | completed | 1, 2 | 3, 4 | - | nominal | match |' \
        in lines
    assert "Robust tuning: a candidate's cost aggregates" in '\n'.join(lines)


def test_settings_are_compact_without_repeated_keys():
    settings = {'task': {'start': [0.0, 0.0], 'duration': 2.0, 'robot': {'m1': 23.9}},
                'tuner': {'seed': 0, 'kp_bounds': [0.0, 1e4], 'task.duration': 2.0,
                          'task.start_positions': [0.0, 0.0], 'mode': 'zn+ga'},
                'tuning': {'seed': 0, 'kp_bounds': [0.0, 1e4], 'weights': {'alpha': 10.0}},
                'version': '0.1.0', 'layout': 'mjopd-bag/1'}
    lines = settings_lines(settings)
    body = lines[lines.index('```') + 1:-2]
    text = '\n'.join(body)
    assert text.count('seed=') == 1 and text.count('kp_bounds=') == 1
    assert 'task.duration' not in text and 'mode="zn+ga"' in text
    assert 'robot.m1=23.9' in text and 'weights.alpha=10.0' in text
    assert 'run: version="0.1.0" layout="mjopd-bag/1"' in text
    assert len(body) == 4 and all(len(line) <= 99 for line in body)


def test_costs_final_against_reference():
    checkpoint = {'reference_terms': {t: [2.0, 4.0] for t in ('E', 'J', 'T', 'dT')},
                  'results': {'joint2': {'fun': 1.5}}}
    run = run_with({'tuning': {'normalization': 'reference'}}, checkpoints=[checkpoint],
                   progress=[{'joint': 'joint1', 'generation': 1, 'best_cost': 5.0}])
    assert run_report.final_costs(run) == {'joint1': 5.0, 'joint2': 1.5}
    assert run_report.reference_costs(run, []) == {j: pytest.approx(11.11) for j in JOINT_NAMES}
    values = {'joint1': {'cost_terms': dict.fromkeys(('E', 'J', 'T', 'dT'), 2.0)},
              'joint2': {'cost_terms': dict.fromkeys(('E', 'J', 'T', 'dT'), 2.0)}}
    objective = run_report.objective_of(run)
    assert run_report.rollout_cost(values, 'joint1', objective) == pytest.approx(11.11)
    assert run_report.rollout_cost(values, 'joint2', objective) == pytest.approx(11.11 / 2)
    lines = run_report.summary_markdown(run, [])
    assert '| joint1 | 11.11 | 5.000 | -55 % |' in lines
    assert '| joint2 | 11.11 | 1.500 | -86 % |' in lines


PANDA = [f'panda_joint{i}' for i in range(1, 8)]


@pytest.mark.parametrize('settings, name', [
    ({'tuner': {'initial_gains': 'zn-pd-paper'}, 'tuning': {'initial_kp': [8550.0, 160.0]}},
     "the paper's ZN-PD gains, zn-pd-paper"),
    ({'task': {'joints': PANDA, 'robot': 'panda'}, 'tuner': {'initial_gains': 'zn-pd-paper'},
      'tuning': {'initial_kp': [1.0] * 7}}, 'our ZN gains'),  # Ones until the ZN phase.
    ({'task': {'joints': PANDA, 'robot': 'panda'},
      'tuning': {'initial_kp': [9.0] * 7}}, 'the given gains'),
    ({'tuner': {'initial_gains': 'zn-pd-paper'},
      'tuning': {'initial_kp': [1.0, 1.0], 'controller': 'pid'}}, 'our ZN gains'),
])
def test_reference_named_for_what_it_is(settings, name):
    """Check the initial gains are named as the tuner chose them, on any robot."""
    run = SimpleNamespace(settings=settings)
    assert run_report.initial_gains_name(run) == name


TIMINGS = {'tuner setup': 0.5, 'tuner zn': 1.0, 'tuner ga': 34.7, 'tuner compare': 2.0,
           'reproduction study (in-process)': 47.8, 'bring-up, tuner and shutdown': 43.8,
           'evaluation (report, figures)': 16.1, 'total': 107.8}


def test_the_demo_phases_add_up():
    """Check the graph phase's parts sum to it, and the top-level rows to the total."""
    from mjopd_ros.report import demo_run

    rows = demo_run.phase_rows(TIMINGS)
    parts = [seconds for _, seconds, part in rows if part]
    top = [seconds for _, seconds, part in rows if not part]
    assert sum(parts) == pytest.approx(TIMINGS['bring-up, tuner and shutdown'])
    assert sum(top) == pytest.approx(TIMINGS['total'])
    assert ('the rest: bring-up and shutdown of the graphs', pytest.approx(5.6), True) in rows
    lines = demo_run.phase_lines(TIMINGS)
    assert '| ... of it: the GA | 34.7 |' in lines and lines[-2:][0] == ''
    assert '| **total** | **107.8** |' in lines


def test_no_development_goal_in_the_demo_section():
    from mjopd_ros.report import demo_run

    info = {'workers': 2, 'seed': 0, 'population': 20, 'generations': 15, 'record': 'best',
            'rollouts': 631, 'retries': 0, 'failed': 0, 'timings': TIMINGS,
            'timing': {'rollout_s': 45.5, 'loop_s': 23.9, 'samples': 1229631}}
    text = demo_run.demo_section(info)
    assert '34 ms per rollout' in text and 'goal' not in text


def test_an_empty_nodes_log_is_not_left(tmp_path):
    from mjopd_ros import demo

    (tmp_path / 'nodes.log').write_text('')
    assert demo.quiet_log(tmp_path / 'nodes.log') == []
    assert not (tmp_path / 'nodes.log').exists()
    (tmp_path / 'nodes.log').write_text('[INFO] [w0.plant]: rollout diverged\n')
    assert demo.quiet_log(tmp_path / 'nodes.log') == ['nodes.log']


def test_the_intervals_searched_are_the_final_status_ones():
    """Check the report draws the intervals the tuner searched, not the ones it started with."""
    start = {j: {'p': [0.0, 1e4], 'd': [0.0, 1e3]} for j in JOINT_NAMES}
    searched = {'joint1': {'p': [0.0, 3935.5], 'd': [0.0, 217.8]},
                'joint2': {'p': [0.0, 70.3], 'd': [0.0, 1.66]}}
    run = SimpleNamespace(settings={'bounds': dict(start, kind='fixed')},
                          status={'bounds': dict(searched, kind='margins')})
    intervals, kind = run_report.search_intervals(run)
    assert kind == 'margins' and intervals['joint2'] == {'kp': (0.0, 70.3), 'kd': (0.0, 1.66)}
    run.status = {}  # Interrupted before the final status: what the run started with.
    assert run_report.search_intervals(run)[1] == 'fixed'
