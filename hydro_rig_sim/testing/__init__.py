"""Test and process-isolation helpers for hydro_rig_sim (no rclpy imports here)."""

from hydro_rig_sim.testing.isolated_dds import allocate_domain_id, isolated_environment

__all__ = ['allocate_domain_id', 'isolated_environment']
