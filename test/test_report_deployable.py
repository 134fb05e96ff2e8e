"""
The report's "Margins" and "Final check" sections from a run's final status.

The status is what the tuner node records (its tuning summary, the final check, the
reference and the profile), here from the in-process ``mjopd tune --json`` of the same
run (test_tuner shows the two are equal); every joint's row shows its numbers.
"""

import contextlib
import io
import json

from mjopd_ros import cli
from mjopd_ros.report.deployable import final_lines, margins_lines
import pytest


@pytest.fixture(scope='module')
def status():
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        assert cli.main(['tune', '--robot', 'ur5e', '--duration', '0.3', '--population', '4',
                         '--generations', '2', '--json']) == 0
    summary = json.loads(out.getvalue())
    keys = ('gains', 'constraint', 'margins', 'kept_reference')
    return {'summary': {k: summary[k] for k in keys}, 'final': summary['final'],
            'reference': summary['reference']}


def test_the_margins_section_has_every_joint_and_the_constraint(status):
    text = '\n'.join(margins_lines(status, 'margins.png'))
    assert 'asked: PM >= 45 deg, GM >= 6 dB, stable' in text
    for joint, m in status['final']['margins'].items():
        assert f'| {joint} | {m["pm_deg"]:.3g} deg | {m["gm_db"]:.3g} dB |' in text
    assert '![Bode plot of every joint at its worst configuration](margins.png)' in text


def test_the_final_check_section_has_costs_against_the_reference(status):
    text = '\n'.join(final_lines(status))
    final = status['final']
    assert f'All joints together with the tuned gains: **{final["status"]}**' in text
    assert f'{final["plants"]["count"]} sampled plants' in text
    for joint, cost in final['cost'].items():
        assert f'| {joint} | {cost:.4g} | {final["reference_cost"][joint]:.4g} |' in text


def test_a_run_without_a_check_says_so():
    assert 'No margin constraint in this run' in '\n'.join(margins_lines({'summary': {}}))
    assert 'No final check recorded' in '\n'.join(final_lines(None))


def test_the_reference_is_named_for_what_it_is():
    from mjopd_ros.report.deployable import reference_name

    bandwidth = {'source': 'bandwidth', 'bandwidth_scale': 0.522}
    assert reference_name({'a': bandwidth, 'b': bandwidth}) == \
        "the bandwidth rule's gains (w x 0.522)"
    assert reference_name({'a': {'source': 'zn'}, 'b': {'source': 'zn'}}) == 'our ZN gains'
    assert reference_name({'a': {'source': 'zn'}, 'b': {'source': 'bandwidth'}}) == \
        "our ZN gains on a; the bandwidth rule's gains on b"


def test_the_summary_flags_what_the_final_check_found(status):
    from mjopd_ros.report.deployable import summary_flag

    final = status['final']
    assert summary_flag(final)[0].startswith('Final check of all joints together passed')
    bad = dict(final, status='failed', reasons=['margins below the constraint: j'],
               chatter=['j'], saturated={'j': 0.25},
               plants=dict(final['plants'], diverged=2))
    line = summary_flag(bad)[0]
    assert line.startswith('**Warning:** the final check failed (margins below the '
                           'constraint: j); j chatters at its torque limits; j at its '
                           'torque limit on 25 % of the samples; 2 of 16 sampled plants '
                           'diverged')
    assert summary_flag(None) == []
