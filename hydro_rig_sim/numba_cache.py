"""
Key numba's on-disk cache by this package's source, so stale compiled code is never loaded.

numba's ``cache=True`` reloads a compiled function as long as the file that defines it is
unchanged, even when a function it calls (and compiled into it) lives in another file that
did change: after a ``git pull`` that touched ``plant.py`` only, the cached integrator would
still run the old right-hand side (numba's documentation, "Cache Notes"). Every process that
imports :mod:`hydro_rig_sim` therefore points ``NUMBA_CACHE_DIR`` at a subfolder named by a
hash of the package's ``.py`` files, below the folder the user (or the Makefile) chose, or
below ``~/.cache/hydro_rig_sim/numba``. Child processes inherit the keyed folder as it is.
"""

import hashlib
import os
from pathlib import Path
import sys

PACKAGE_DIR = Path(__file__).resolve().parent
DEFAULT_BASE = Path.home() / '.cache' / 'hydro_rig_sim' / 'numba'
KEY_PREFIX = 'src-'


def source_key() -> str:
    """Return a short hash of every .py file of the package (names and contents)."""
    digest = hashlib.sha1()
    for path in sorted(PACKAGE_DIR.rglob('*.py')):
        digest.update(str(path.relative_to(PACKAGE_DIR)).encode())
        digest.update(path.read_bytes())
    return KEY_PREFIX + digest.hexdigest()[:16]


def configure() -> str:
    """Set NUMBA_CACHE_DIR to the keyed folder (before numba compiles); return it."""
    key = source_key()
    current = os.environ.get('NUMBA_CACHE_DIR', '')
    if Path(current).name == key:
        return current                       # inherited from a parent process: keyed already
    keyed = str(Path(current or DEFAULT_BASE) / key)
    os.environ['NUMBA_CACHE_DIR'] = keyed
    numba_config = sys.modules.get('numba.core.config')
    if numba_config is not None:             # numba was imported first: tell it too
        numba_config.CACHE_DIR = keyed
    return keyed
