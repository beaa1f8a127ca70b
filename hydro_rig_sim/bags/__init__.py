"""rosbag2 (v9, MCAP) support: offline bags, datasets, live recording, plotting.

>>> from hydro_rig_sim.bags import write_offline_bag, run_dataset, record, recover_bag, plot_file

rclpy is imported only where needed (serialization, recording), rosbags/mcap always.
"""

from .dataset import run_dataset
from .offline import make_emulator, write_offline_bag
from .plot import plot_file
from .recorder import Recorder, record
from .storage import BagError, BagWriter, recover_bag

__all__ = ['BagError', 'BagWriter', 'Recorder', 'make_emulator', 'plot_file', 'record',
           'recover_bag', 'run_dataset', 'write_offline_bag']
