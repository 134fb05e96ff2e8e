"""
``mjopd evaluate`` end to end on a UR5e bag: report, tables and figures, a row per joint.

The bag comes from ``mjopd tune --robot ur5e`` (in-process, a small GA).
"""

import json
import subprocess
import sys

from mjopd_ros.robots.catalog import load_robot  # noqa: I100
import pytest

SMALL = ['--duration', '0.3', '--population', '4', '--generations', '2']
PNG = b'\x89PNG\r\n\x1a\n'


@pytest.mark.slow
def test_evaluate_a_ur5e_bag(tmp_path):
    bag, out = tmp_path / 'bag', tmp_path / 'out'
    joints = list(load_robot('ur5e').joints)
    done = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', 'tune', '--robot', 'ur5e',
                           '--bag', str(bag), *SMALL], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    done = subprocess.run([sys.executable, '-m', 'mjopd_ros.cli', 'evaluate', str(bag),
                           '--out', str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith(f'wrote 12 files to {out}')
    for name in ('fig4_cost.png', 'fig5_position.png', 'fig9_torque.png', 'cost_landscape.png',
                 'motion.png', 'margins.png'):
        assert (out / name).read_bytes()[:8] == PNG, name
    tables = json.loads((out / 'tables.json').read_text())
    kp_rows = [r['joint'] for r in tables['rows'] if r['quantity'] == 'Kp']
    assert kp_rows == joints and tables['paper'] == {}
    assert [c['role'] for c in tables['columns']] == ['zn-pd', 'mj-opd']
    report = (out / 'report.md').read_text()
    assert all(f'| {joint} |' in report for joint in joints)
    assert '![The tuned rollout as the arm' in report and 'No motion figure' not in report
    csv_lines = (out / 'tables.csv').read_text().splitlines()
    assert sum(1 for line in csv_lines if ',Kp,' in line) == len(joints)
