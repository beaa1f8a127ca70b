"""Calibration of the rig model from a recording (``hydro_rig calibrate``)."""
