"""Test and process-isolation helpers for hydro_rig_sim (no rclpy imports here)."""
