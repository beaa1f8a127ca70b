# Copyright 2026 hydro_rig_sim contributors
"""
The ament flake8 check an ament_python package carries.

With ament_flake8's default configuration.  It runs in a fresh interpreter: flake8 forks
worker processes, and a fork of this pytest process (which holds DDS, numba and executor
threads of earlier tests) can hang in the child on a lock another thread held.
"""

from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ('hydro_rig_sim', 'test', 'benchmarks', 'examples', 'setup.py')


def checked_paths():
    """Return the paths the linters check (this file's and test_pep257's), those that exist."""
    return [str(ROOT / p) for p in CHECKED if (ROOT / p).exists()]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    proc = subprocess.run([sys.executable, '-m', 'ament_flake8.main', *checked_paths()],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f'code style errors / warnings:\n{proc.stdout}{proc.stderr}'
