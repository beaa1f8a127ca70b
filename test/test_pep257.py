# Copyright 2026 hydro_rig_sim contributors
"""The ament pep257 check an ament_python package carries (ament_pep257's default ignores)."""

from pathlib import Path

from ament_pep257.main import main
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ('hydro_rig_sim', 'test', 'benchmarks', 'examples', 'setup.py')


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    paths = [str(ROOT / p) for p in CHECKED if (ROOT / p).exists()]
    rc = main(argv=paths)
    assert rc == 0, 'Found code style errors / warnings'
