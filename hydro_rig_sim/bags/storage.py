"""
rosbag2 storage, by job (kept as one import point for the bag tools and tests).

* :mod:`hydro_rig_sim.bags.qos`: QoS conversion rclpy <-> rosbags <-> metadata.yaml;
* :mod:`hydro_rig_sim.bags.mcap_storage`: the Jazzy-compatible MCAP storage plugin (the only
  code that relies on rosbags internals, tested against rosbags' own writer);
* :mod:`hydro_rig_sim.bags.writer`: :class:`BagWriter` (rosbags' public ``Writer``), topics,
  typestore, canonical CDR, output-folder checks;
* :mod:`hydro_rig_sim.bags.recovery`: reading a crashed MCAP and completing the bag.
"""

from hydro_rig_sim.bags.mcap_storage import DEFAULT_CHUNK_BYTES, storage_file_name
from hydro_rig_sim.bags.qos import (INFINITE_NS, Qos, qos_as_discovered, qos_from_spec,
                                    qos_to_rosbags, qos_yaml_list)
from hydro_rig_sim.bags.recovery import read_mcap_messages, recover_bag
from hydro_rig_sim.bags.writer import (BAG_VERSION, BagWriter, canonical_cdr, check_output_dir,
                                       jazzy_typestore, message_definition, TopicSpec)
from hydro_rig_sim.errors import BagError

__all__ = [
    'BAG_VERSION', 'BagError', 'BagWriter', 'DEFAULT_CHUNK_BYTES', 'INFINITE_NS', 'Qos',
    'TopicSpec', 'canonical_cdr', 'check_output_dir', 'jazzy_typestore', 'message_definition',
    'qos_as_discovered', 'qos_from_spec', 'qos_to_rosbags', 'qos_yaml_list',
    'read_mcap_messages', 'recover_bag', 'storage_file_name',
]
