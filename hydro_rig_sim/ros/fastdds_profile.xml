<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS default DataWriter profile of hydro_rig_node (see hydro_rig_sim/ros/dds_profile.py).

  A reliable writer repairs a stalled reader only after the reader answers a HEARTBEAT
  with an ACKNACK. Fast DDS sends periodic heartbeats every 3 s by default; a sample lost
  in a stalled reader's shared-memory queue, whose first repair was lost as well, then
  waited for a heartbeat after it had left the writer's 1000-sample (1 s) history and
  was gone. 50 ms heartbeats repair well inside the history. ROS QoS (history, depth,
  reliability, durability) still comes from the node: RMW_FASTRTPS_USE_QOS_FROM_XML is
  left unset.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="hydro_rig_sim_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
