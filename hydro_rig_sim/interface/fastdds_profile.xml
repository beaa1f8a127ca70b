<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS default profiles of hydro_rig_node and hydro_rig record
  (see hydro_rig_sim/interface/dds_profile.py).

  DataWriter: a reliable writer repairs a stalled reader only after the reader answers a
  HEARTBEAT with an ACKNACK. Fast DDS sends periodic heartbeats every 3 s by default; a
  sample lost in a stalled reader's shared-memory queue, whose first repair was lost as
  well, then waited for a heartbeat after it had left the writer's 1000-sample (1 s)
  history and was gone. 50 ms heartbeats repair well inside the history.

  Participant: a participant that starts next to one already running discovers it by the
  old one's periodic announcement (DATA(p)), every 3 s by default; on loopback that took
  0 to 2.8 s (benchmarks/bench_discovery.py). A lockstep rig publishes sample 0 once the
  graph has been unchanged for its settle window (0.5 s), so a recorder announcing every
  3 s could be found after sample 0. Announcing every 100 ms keeps discovery well inside
  the window.

  ROS QoS (history, depth, reliability, durability) still comes from the node:
  RMW_FASTRTPS_USE_QOS_FROM_XML is left unset.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="hydro_rig_sim_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>100000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="hydro_rig_sim_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
