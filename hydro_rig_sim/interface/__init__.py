"""
The rig's ROS 2 interface as data: the topic table, the message mapping, the DDS profile.

The Fast DDS profile of the rig's processes is dds_profile.py.

Below both the node (:mod:`hydro_rig_sim.ros`) and the bag code: it imports only the generated
message packages (``rclpy`` itself only lazily, for QoS profiles).
"""
