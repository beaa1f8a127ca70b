"""hydro_rig_sim: real-time emulator of a hydraulic cylinder test rig (ROS 2 Jazzy)."""

from hydro_rig_sim.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()   # before any numba-compiled module is imported (see numba_cache.py)
