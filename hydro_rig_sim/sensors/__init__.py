"""Emulated pressure transmitters and flow meters: parameters (with ranges) and the bank."""
from hydro_rig_sim.sensors.bank import SensorBank
from hydro_rig_sim.sensors.parameters import (BANDWIDTH_MAX_HZ, DECIMATION_MAX,
                                              default_sensor_parameters, KIND_LIMITS,
                                              PRESSURE_BANDWIDTH_HZ, SensorParameters)

__all__ = ['BANDWIDTH_MAX_HZ', 'DECIMATION_MAX', 'KIND_LIMITS', 'PRESSURE_BANDWIDTH_HZ',
           'SensorBank', 'SensorParameters', 'default_sensor_parameters']
