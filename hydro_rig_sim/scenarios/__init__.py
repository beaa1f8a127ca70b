"""Scenarios: command profiles for the PRV and the BDCV plus an initial state."""
from hydro_rig_sim.errors import ScenarioError
from hydro_rig_sim.scenarios.scenario import (BUILT_IN, Profile, Scenario, load_scenario,
                                              scenario_from_mapping)

__all__ = ["BUILT_IN", "Profile", "Scenario", "ScenarioError", "load_scenario",
           "scenario_from_mapping"]
