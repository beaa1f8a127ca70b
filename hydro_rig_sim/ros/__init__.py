"""
ROS 2 edge of hydro_rig_sim: the node, its parameters, lifecycle and entry point.

The entry point ``hydro_rig_node`` is ``hydro_rig_sim.ros.app:main``; the node class is
``hydro_rig_sim.ros.node.HydroRigNode`` (``lifecycle.py``: the managed variant). The topic
table, the TickSample -> message mapping and the /diagnostics builder are in
``hydro_rig_sim.interface`` (below the bag code too); ``_impl/`` holds the node's private
helpers (pacing, tick thread, command subscriptions, parameter binding, log limiter).
Each module's docstring says what it does.
"""
