"""Emulated pressure transmitters and flow meters: parameters (with ranges) and the bank."""
from hydro_rig_sim.constants import SENSOR_NAMES
from hydro_rig_sim.sensors.bank import SensorBank
from hydro_rig_sim.sensors.parameters import (BANDWIDTH_MAX_HZ, DECIMATION_MAX,
                                              default_sensor_parameters, FLOW_BANDWIDTH_HZ,
                                              KIND_LIMITS, PRESSURE_BANDWIDTH_HZ,
                                              PRESSURE_RISE_TIME_S, sensor_kind,
                                              SensorParameters)

__all__ = [
    'BANDWIDTH_MAX_HZ', 'DECIMATION_MAX', 'FLOW_BANDWIDTH_HZ', 'KIND_LIMITS',
    'PRESSURE_BANDWIDTH_HZ', 'PRESSURE_RISE_TIME_S', 'SENSOR_NAMES', 'SensorBank',
    'SensorParameters', 'default_sensor_parameters', 'sensor_kind',
]
