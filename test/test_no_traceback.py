"""
No traceback, ever (issue 26 item 6): tune, zn and robustness on random valid URDFs and sensing.

Hypothesis draws the two-joint URDF of test_urdf with random masses, inertias and
damping (and its mutations), a random command delay, velocity estimate, filter
cutoff and gravity compensation; ``mjopd tune`` with a tiny GA, ``mjopd zn`` and
``mjopd robustness`` either succeed (exit 0), refuse with one line naming an argument
(exit 2), or, for tune, report a failed final check in one line (exit 1). ``mjopd
margins`` has its own (test_cli_margins).
"""

import contextlib
import io
import os
import tempfile

from hypothesis import given, HealthCheck, settings, strategies as st
from test_cli_margins import scaled_arms
from test_urdf import mutations as urdf_mutations

from mjopd_ros import cli  # noqa: I100

COMMANDS = {
    'tune': ['--population', '2', '--generations', '1', '--quiet'],
    'zn': [],
    'robustness': ['--samples', '2', '--quiet'],
}


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = cli.main(argv)
        except SystemExit as exit_request:
            status = exit_request.code
    return status, out.getvalue(), err.getvalue()


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(st.one_of(scaled_arms(), urdf_mutations()), st.sampled_from(sorted(COMMANDS)),
       st.integers(0, 3), st.sampled_from(['exact', 'difference']),
       st.sampled_from(['0', '50']), st.sampled_from(['on', 'off']))
def test_no_traceback_on_random_urdfs_and_sensing(text, command, delay, velocity, cutoff,
                                                  compensation):
    with tempfile.TemporaryDirectory() as folder:
        urdf = os.path.join(folder, 'arm.urdf')
        with open(urdf, 'w', encoding='utf-8') as f:
            f.write(text)
        argv = [command, '--urdf', urdf, '--duration', '0.2', '--command-delay', str(delay),
                '--velocity-estimate', velocity, '--velocity-filter-hz', cutoff,
                '--gravity-compensation', compensation, *COMMANDS[command]]
        status, out, err = _run(argv)
    assert 'Traceback' not in out + err
    if status == 2:
        assert out == '' and err.count('\n') == 1, err
        assert err.startswith(f'mjopd {command}: error: argument '), err
    elif status == 1:
        assert command == 'tune', err
        errors = [line for line in err.splitlines() if line.startswith('mjopd tune: error: ')]
        assert len(errors) == 1 and 'final check' in errors[0], err
    else:
        assert status == 0, err
