"""
The study's mechanism figure (``study_mechanism.png``): curves that coincide both show.

Constructed results (no study run): two Kp2 with the same stability limit, three control
periods with the same peak-jerk scan; each curve keeps a style of its own and the legend
says which coincide.
"""

from mjopd_ros.study import mechanism


def _result(limits):
    periods = [{'control_period': dt, 'kd_limit': {kp: limit / dt for kp, limit in
                                                   limits.items()},
                'kd_estimate': 0.2 / dt, 'scan': [(10.0, 2.0, 0), (100.0, 0.9, 0)]}
               for dt in (0.001, 0.0005, 0.0002)]
    return {'periods': periods, 'kp2': list(limits), 'kp_ga': 1600.0,
            'reading': {'control_period': 0.001,
                        'gains': [{'joint2': {'d': 120.0}}, {'joint2': {'d': 125.0}}]},
            'seed_ratios': [0.88, 0.87]}


def test_coinciding_curves_keep_their_own_styles(tmp_path):
    figure = mechanism.write_figure(_result({1495.5: 0.17, 1600.0: 0.1705}),
                                    tmp_path / 'm.png')
    left, right = figure.axes[:2]
    measured = [line for line in left.get_lines() if line.get_label().startswith('measured')]
    assert [line.get_label() for line in measured] == [
        'measured, Kp2 = 1495.5', 'measured, Kp2 = 1600, the same as Kp2 = 1495.5 within 1%']
    styles = {(line.get_linestyle(), line.get_linewidth(), line.get_marker())
              for line in measured}
    assert len(styles) == 2  # Wide and pale under narrow and dashed.
    scans = [line for line in right.get_lines() if line.get_label().endswith(' ms')]
    assert len({(line.get_linestyle(), line.get_color()) for line in scans}) == 3
    assert (tmp_path / 'm.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_curves_apart_are_not_said_to_coincide(tmp_path):
    figure = mechanism.write_figure(_result({1495.5: 0.17, 1600.0: 0.19}), tmp_path / 'm.png')
    labels = [line.get_label() for line in figure.axes[0].get_lines()]
    assert 'measured, Kp2 = 1600' in labels
