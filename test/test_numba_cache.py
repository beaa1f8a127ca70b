"""numba's cache is keyed by the package source, so an edit never loads stale machine code."""

import os
from pathlib import Path
import subprocess
import sys

from hydro_rig_sim import numba_cache


def test_every_process_uses_a_cache_folder_keyed_by_the_source():
    key = numba_cache.source_key()
    assert Path(os.environ['NUMBA_CACHE_DIR']).name == key
    # A child inherits the keyed folder unchanged (no second key appended).
    out = subprocess.run([sys.executable, '-c', 'import hydro_rig_sim, os; '
                          'print(os.environ["NUMBA_CACHE_DIR"])'],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == os.environ['NUMBA_CACHE_DIR']


def test_the_key_changes_when_any_source_file_changes(tmp_path, monkeypatch):
    pkg = tmp_path / 'pkg'
    (pkg / 'model').mkdir(parents=True)
    (pkg / 'model' / 'plant.py').write_text('RHS = 1\n')
    (pkg / 'integrator.py').write_text('STEP = 1\n')
    monkeypatch.setattr(numba_cache, 'PACKAGE_DIR', pkg)
    before = numba_cache.source_key()
    (pkg / 'model' / 'plant.py').write_text('RHS = 2\n')     # only the callee changes
    assert numba_cache.source_key() != before
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path / 'base'))
    from numba.core import config
    monkeypatch.setattr(config, 'CACHE_DIR', config.CACHE_DIR)   # restored after the test
    keyed = numba_cache.configure()
    assert keyed == str(tmp_path / 'base' / numba_cache.source_key()) == config.CACHE_DIR
