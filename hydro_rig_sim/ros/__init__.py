"""
ROS 2 edge of hydro_rig_sim: topic table, TickSample -> message mapping, node.

`topics` and `messages` need only the generated message packages (no running
rclpy context), so offline tools such as the bag writer can import them.
The node itself lives in `hydro_rig_sim.ros.node` (entry point `hydro_rig_node`).

Modules
  topics.py, messages.py  the interface as data; TickSample -> messages / CDR bytes
  params.py         parameter specs: names, defaults, descriptors, ranges, rig.yaml
  config.py         NodeConfig: the immutable, validated snapshot of every parameter
  param_binding.py  declaration, start-up overrides, live updates (public rclpy API only)
  pacing.py         absolute-deadline loop, LagStats, GcStats (no ROS; clock injectable)
  ticker.py         tick k: compute, encode, publish; the real-time tick thread
  commands.py       raw command subscriptions, latest valid value per tick
  diagnostics.py    one pure builder DiagnosticsSnapshot -> DiagnosticStatus list
  live_view.py      optional Foxglove WebSocket live view (foxglove.port; no rclpy)
  node.py           the node class wiring them
  lockstep.py       lockstep mode: the barrier, the step service, the timeout guard
  lifecycle.py      the same node as an rclpy LifecycleNode (--lifecycle)
  app.py            main(): arguments, robust spinning, bounded shutdown
  dds_profile.py    the node's Fast DDS writer profile (heartbeats; fastdds_profile.xml)
"""
