"""Faults with ground-truth labels: schema, schedule and the tick-by-tick injector."""
from hydro_rig_sim.faults.injector import (FaultInjector, FaultStatus, HEALTHY, label_statuses,
                                           PlantFaults)
from hydro_rig_sim.faults.schema import (Fault, KINDS, MAX_FAULTS, PLANT_KINDS, read_faults,
                                         SENSOR_KINDS)

__all__ = ['Fault', 'FaultInjector', 'FaultStatus', 'HEALTHY', 'KINDS', 'MAX_FAULTS',
           'PLANT_KINDS', 'PlantFaults', 'SENSOR_KINDS', 'label_statuses', 'read_faults']
