"""Faults with ground-truth labels: schema, schedule and the tick-by-tick injector."""
from hydro_rig_sim.faults.injector import FaultInjector, HEALTHY, label_statuses
from hydro_rig_sim.faults.schema import Fault, KINDS, MAX_FAULTS, read_faults

__all__ = ['Fault', 'FaultInjector', 'HEALTHY', 'KINDS', 'MAX_FAULTS', 'label_statuses',
           'read_faults']
