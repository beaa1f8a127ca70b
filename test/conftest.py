"""
Session-wide isolation for the test suite (packaging helper).

Runs at import time, before any test module imports rclpy:
* ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so DDS never leaves loopback;
* a private ROS_DOMAIN_ID (kept if already set, e.g. by `make test`), reserved with a lock
  file for the whole session so concurrent test runs on this machine cannot hear each other;
* NUMBA_CACHE_DIR (if unset), so numba-compiled code is cached across runs.
Fixtures belong in the individual test files.
"""

import os
import sys
import tempfile

from hydro_rig_sim.testing.isolated_dds import isolated_environment

# The lock fd (None if ROS_DOMAIN_ID was given) stays open for the whole session.
ROS_DOMAIN_ID, _DOMAIN_LOCK_FD = isolated_environment()

if not os.environ.get('NUMBA_CACHE_DIR'):
    if sys.prefix != sys.base_prefix:  # in a venv: same place as the Makefile uses
        os.environ['NUMBA_CACHE_DIR'] = os.path.join(sys.prefix, 'numba_cache')
    else:
        os.environ['NUMBA_CACHE_DIR'] = os.path.join(tempfile.gettempdir(),
                                                     'hydro_rig_sim-numba-cache')
