# Copyright 2026 hydro_rig_sim contributors
"""The ament pep257 check an ament_python package carries (ament_pep257's default ignores)."""

from ament_pep257.main import main
import pytest
from test_flake8 import checked_paths


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=checked_paths())
    assert rc == 0, 'Found code style errors / warnings'
