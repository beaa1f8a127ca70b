"""
rosbag2 (v9, MCAP) support: offline bags, datasets, live recording, plotting.

>>> from hydro_rig_sim.bags import write_offline_bag, run_dataset, record, recover_bag, plot_file

Names are imported on first use (PEP 562), so importing ``hydro_rig_sim.cli.bags`` for the
command line does not load rosbags, mcap or rclpy (``simulate --csv`` never needs them).
"""

import importlib

_WHERE = {
    'BagError': 'hydro_rig_sim.errors',
    'BagWriter': 'hydro_rig_sim.rosbag.writer',
    'Recorder': 'hydro_rig_sim.bags.recorder',
    'plot_file': 'hydro_rig_sim.bags.plot',
    'record': 'hydro_rig_sim.bags.recorder',
    'recover_bag': 'hydro_rig_sim.rosbag.recovery',
    'run_dataset': 'hydro_rig_sim.bags.dataset',
    'write_offline_bag': 'hydro_rig_sim.bags.offline',
}

__all__ = sorted(_WHERE)


def __getattr__(name):
    """Import ``name`` from its module on first use."""
    if name not in _WHERE:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(_WHERE[name]), name)
    globals()[name] = value
    return value


def __dir__():
    """List the lazily imported names too."""
    return sorted(set(globals()) | set(_WHERE))
