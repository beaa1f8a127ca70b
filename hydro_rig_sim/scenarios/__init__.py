"""Scenarios: command profiles for the PRV and the BDCV, an initial state and faults."""
from hydro_rig_sim.errors import ScenarioError
from hydro_rig_sim.scenarios.profiles import (Chirp, Multisine, Prbs, Profile, Segments, Sine)
from hydro_rig_sim.scenarios.scenario import (BUILT_IN, load_scenario, Scenario,
                                              scenario_from_mapping)

__all__ = ['BUILT_IN', 'Chirp', 'Multisine', 'Prbs', 'Profile', 'Scenario', 'ScenarioError',
           'Segments', 'Sine', 'load_scenario', 'scenario_from_mapping']
