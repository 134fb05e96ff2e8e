"""
Hostile bags: ``mjopd replay`` on the broken bags of test_bag, and a fuzz test.

The fuzz test mutates copies of a real small run bag (flipped, truncated and
inserted bytes in the .mcap; edited metadata.yaml) and runs ``mjopd evaluate``
in-process: it either succeeds or exits 2 with one line on stderr, never a
traceback.
"""

from pathlib import Path
import shutil
import tempfile

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from mjopd_ros import cli
from mjopd_ros.robots.models import paper_task
import pytest
from test_bag import ERROR_CASES, write_run_bag
import yaml

pytestmark = [pytest.mark.slow]

SMALL_TASK = paper_task(duration=0.02)


@pytest.mark.parametrize('make, expected', [c[1:] for c in ERROR_CASES],
                         ids=[c[0] for c in ERROR_CASES])
def test_replay_of_a_bad_bag_is_one_line_exit_2(tmp_path, capsys, make, expected):
    path = tmp_path / 'bag'
    path = make(path) or path
    assert cli.main(['replay', str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err == f'mjopd replay: error: {expected.format(p=path)}\n'


@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    """Return the path of a complete small run bag (two 21-sample rollouts, no GA)."""
    path = tmp_path_factory.mktemp('fuzz') / 'bag'
    write_run_bag(path, task=SMALL_TASK, tune=False)
    return path


def _flip(data, draw):
    index = draw(st.integers(0, len(data) - 1))
    data[index] ^= draw(st.integers(1, 255))


def _truncate(data, draw):
    del data[draw(st.integers(0, len(data) - 1)):]


def _insert(data, draw):
    index = draw(st.integers(0, len(data)))
    data[index:index] = draw(st.binary(min_size=1, max_size=16))


def _delete(data, draw):
    index = draw(st.integers(0, len(data) - 1))
    del data[index:index + draw(st.integers(1, 64))]


MCAP_MUTATIONS = {'flip': _flip, 'truncate': _truncate, 'insert': _insert, 'delete': _delete}

_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10, 10 ** 6), st.text(max_size=8),
                     st.floats(allow_nan=True), st.lists(st.integers(), max_size=2))


def _edit_metadata(text, draw):
    """Return metadata.yaml text with one value replaced or removed (or the text garbled)."""
    info = yaml.safe_load(text)
    paths = []

    def walk(node, path):
        if isinstance(node, dict):
            for key, value in node.items():
                paths.append(path + (key,))
                walk(value, path + (key,))
        elif isinstance(node, list):
            for index, value in enumerate(node):
                paths.append(path + (index,))
                walk(value, path + (index,))
    walk(info, ())
    if draw(st.booleans()) or not paths:
        raw = bytearray(text.encode())
        _flip(raw, draw) if draw(st.booleans()) else _truncate(raw, draw)
        return raw.decode(errors='replace')
    path = draw(st.sampled_from(paths))
    parent = info
    for key in path[:-1]:
        parent = parent[key]
    if draw(st.booleans()):
        del parent[path[-1]]
    else:
        parent[path[-1]] = draw(_SCALARS)
    return yaml.safe_dump(info)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_fuzzed_bag_evaluates_or_fails_with_one_line(small_bag, capsys, data):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(shutil.copytree(small_bag, f'{tmp}/bag'))
        what = data.draw(st.sampled_from(['mcap', 'metadata', 'both']), label='target')
        if what in ('mcap', 'both'):
            mcap = path / 'bag.mcap'
            raw = bytearray(mcap.read_bytes())
            for name in data.draw(st.lists(st.sampled_from(sorted(MCAP_MUTATIONS)),
                                           min_size=1, max_size=3), label='mutations'):
                if raw:
                    MCAP_MUTATIONS[name](raw, data.draw)
            mcap.write_bytes(bytes(raw))
        if what in ('metadata', 'both'):
            meta = path / 'metadata.yaml'
            meta.write_text(_edit_metadata(meta.read_text(), data.draw))
        capsys.readouterr()
        status = cli.main(['evaluate', str(path), '--out', f'{tmp}/report', '--json'])
        captured = capsys.readouterr()
    assert 'Traceback' not in captured.err + captured.out
    assert status in (0, 2), (status, captured.err)
    if status == 2:
        lines = captured.err.splitlines()
        assert len(lines) == 1 and lines[0].startswith('mjopd evaluate: error: '), lines
