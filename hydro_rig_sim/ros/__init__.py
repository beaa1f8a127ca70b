"""
ROS 2 edge of hydro_rig_sim: the node, its parameters, lifecycle and entry point.

The topic table, the TickSample -> message mapping and the /diagnostics builder are in
`hydro_rig_sim.interface` (they need only the generated message packages, so the bag code
can import them too).
The node class lives in `hydro_rig_sim.ros.node`; the entry point `hydro_rig_node` is
`hydro_rig_sim.ros.app:main` (`python -m hydro_rig_sim.ros.app`).

Modules
  params.py         parameter specs: names, defaults, descriptors, ranges, rig.yaml
  config.py         NodeConfig: the immutable, validated snapshot of every parameter
  _impl/param_binding.py declaration, start-up overrides, live updates (public rclpy API only)
  _impl/pacing.py   absolute-deadline loop, LagStats, GcStats (no ROS; clock injectable)
  _impl/ticker.py   tick k: compute, encode, publish; the real-time tick thread
  _impl/commands.py raw command subscriptions, latest valid value per tick
  _impl/rate_limit.py the one once-a-second log limiter (commands, app, lockstep, console)
  live_view.py      optional Foxglove WebSocket live view (foxglove.port; no rclpy)
  console.py        the rig console on the same server: client commands, SDK log bridge
  console_params.py, console_services.py, console_playback.py  its parameters, services
                    (reset, step, inject_fault, clear_faults) and playback control
  node.py           the node class wiring them
  lockstep.py       lockstep mode: the barrier, the step service, the timeout guard
  lifecycle.py      the same node as an rclpy LifecycleNode (--lifecycle)
  app.py            main(): arguments, robust spinning, bounded shutdown
"""
