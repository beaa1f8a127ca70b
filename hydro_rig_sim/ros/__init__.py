"""
ROS 2 edge of hydro_rig_sim: topic table, TickSample -> message mapping, node.

`topics` and `messages` need only the generated message packages (no running
rclpy context), so offline tools such as the bag writer can import them.
The node itself lives in `hydro_rig_sim.ros.node` (entry point `hydro_rig_node`).
"""
