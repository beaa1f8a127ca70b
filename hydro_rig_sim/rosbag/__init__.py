"""
rosbag2 (v9, MCAP) input/output, by job.

* :mod:`~hydro_rig_sim.rosbag.qos`: QoS conversion rclpy <-> rosbags <-> metadata.yaml;
* :mod:`~hydro_rig_sim.rosbag.mcap_storage`: the Jazzy-compatible MCAP storage plugin and the
  appending of whole chunks (the only module that touches rosbags' internals);
* :mod:`~hydro_rig_sim.rosbag.mcap_bulk`: whole MCAP chunks written from column arrays;
* :mod:`~hydro_rig_sim.rosbag.writer`: :class:`BagWriter` (rosbags' public ``Writer``), topics,
  typestore, canonical CDR, output-folder checks;
* :mod:`~hydro_rig_sim.rosbag.recovery`: reading a crashed MCAP and completing the bag;
* :mod:`~hydro_rig_sim.rosbag.reading`: the directory a bag argument (directory or .mcap) names,
  the ambient pressure in its metadata.
"""
