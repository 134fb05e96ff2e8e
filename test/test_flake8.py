"""flake8 with the ament configuration (line length 99, google import order)."""

import pathlib

from ament_flake8.main import main_with_errors
import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
# Everything Python in the package; launch/ may not exist yet in a fresh clone.
PATHS = [name for name in ('mjopd_ros', 'test', 'launch', 'setup.py') if (ROOT / name).exists()]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    monkeypatch.chdir(ROOT)
    rc, errors = main_with_errors(argv=PATHS)
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
