"""Docstring style (PEP 257, ament convention) of the package's Python files."""

import pathlib

from ament_pep257.main import main
import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
# Everything Python in the package; launch/ may not exist yet in a fresh clone.
PATHS = [name for name in ('mjopd_ros', 'test', 'launch', 'setup.py') if (ROOT / name).exists()]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    rc = main(argv=PATHS)
    errors = capsys.readouterr().err  # ament_pep257 prints one line per violation there.
    assert rc == 0, 'Found code style errors / warnings:\n' + errors
