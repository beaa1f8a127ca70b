"""hydro_rig_sim: real-time emulator of a hydraulic cylinder test rig (ROS 2 Jazzy)."""
