"""
Scenario = command profiles of the two inputs + an initial state + faults, read from YAML.

Profiles are points (``[t, value]`` pairs, step or linear) and/or excitation segments
(profiles.py, reader.py); faults follow hydro_rig_sim/faults/schema.py. The PRV setpoint is
in Pa gauge within [0, p_prv_max], the BDCV command in [-1, 1] (constants.py).
Limits: a file of at most MAX_FILE_BYTES, at most MAX_POINTS points and MAX_SEGMENTS
segments per profile, MAX_FAULTS faults; beyond them a one-line ScenarioError.
"""
from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
import math
import os
from pathlib import Path

from hydro_rig_sim.constants import BDCV_COMMAND_RANGE, PRV_SETPOINT_MIN
from hydro_rig_sim.errors import refuse_unknown, ScenarioError
from hydro_rig_sim.faults.schema import read_faults
from hydro_rig_sim.model.rig import RigState
from hydro_rig_sim.scenarios.reader import number, read_profile
from hydro_rig_sim.yaml_files import parse_yaml, read_yaml
import numpy as np

BUILT_IN = ('paper', 'reversal', 'identification', 'reversal_cycles', 'lab')
#: Largest scenario file read [bytes] (10 000 points take about 0.2 MB).
MAX_FILE_BYTES = 1 << 20
_FIELDS = {'name', 'description', 'duration', 'initial_state', 'prv_setpoint', 'bdcv_command',
           'faults'}


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    initial: dict          # RigState fields given by the scenario; the rest default
    prv_setpoint: object   # Profile or Segments: at(t) [Pa gauge]
    bdcv_command: object   # Profile or Segments: at(t) [-]
    description: str = ''
    faults: tuple = ()     # hydro_rig_sim.faults.Fault
    warnings: tuple = ()   # one-line notes from reading it (values clamped)

    def initial_state(self, params) -> RigState:
        """Return the initial state for these parameters: given fields, else x = L, 0, spool 1."""
        return RigState(**{'x': params.L, **self.initial})

    def commands(self, times: np.ndarray):
        """(PRV setpoint [Pa], BDCV command [-]) arrays at the given times [s]."""
        times = np.asarray(times, dtype=float)
        return (np.asarray(self.prv_setpoint(times), dtype=float),
                np.asarray(self.bdcv_command(times), dtype=float))


def prv_range_warnings(scenario: Scenario, p_prv_max: float) -> list:
    """Check the PRV profile against the rig's p_prv_max [Pa]: warnings, or ScenarioError."""
    low, high = scenario.prv_setpoint.bounds()
    where = f'{scenario.name}: prv_setpoint'
    if low > p_prv_max:
        raise ScenarioError(f'{where}: every value in [{low:g}, {high:g}] Pa is above '
                            f'p_prv_max={p_prv_max:g} Pa')
    if high > p_prv_max:
        return [f'{where}: can reach {high:g} Pa, above p_prv_max={p_prv_max:g} Pa: clamped']
    return []


def load_scenario(name_or_path: str) -> Scenario:
    """Load a built-in scenario by name, or a YAML file."""
    where = f'scenario {name_or_path}'
    if name_or_path in BUILT_IN:
        text = resources.files('hydro_rig_sim.scenarios').joinpath(
            f'{name_or_path}.yaml').read_text()
        return scenario_from_mapping(parse_yaml(text, where, ScenarioError), name_or_path)
    path = Path(name_or_path)
    if not path.is_file():
        raise ScenarioError(f'scenario {name_or_path!r}: no such built-in scenario '
                            f'({", ".join(BUILT_IN)}) or file')
    size = os.path.getsize(path)
    if size > MAX_FILE_BYTES:
        raise ScenarioError(f'{where}: {size} bytes, more than the limit of {MAX_FILE_BYTES}')
    return scenario_from_mapping(read_yaml(path, where, ScenarioError), name_or_path)


def scenario_from_mapping(data, source: str = 'scenario') -> Scenario:
    """Build a Scenario from a parsed YAML mapping; one-line ScenarioError naming the field."""
    if not isinstance(data, dict):
        raise ScenarioError(f'{source}: must be a mapping with name, duration, prv_setpoint, '
                            'bdcv_command')
    refuse_unknown(data, _FIELDS, source, ScenarioError)
    duration = number(data.get('duration', 3.0), f'{source}: duration')
    if not duration > 0:
        raise ScenarioError(f'{source}: duration must be > 0 s (got {duration:g})')
    initial = data.get('initial_state') or {}
    if not isinstance(initial, dict) or set(initial) - set(RigState._fields):
        raise ScenarioError(f'{source}: initial_state must map some of '
                            f'{", ".join(RigState._fields)}')
    state = {k: number(v, f'{source}: initial_state.{k}') for k, v in initial.items()}
    warnings = []
    prv = read_profile(data.get('prv_setpoint'), f'{source}: prv_setpoint', PRV_SETPOINT_MIN,
                       math.inf, warnings)
    bdcv = read_profile(data.get('bdcv_command'), f'{source}: bdcv_command',
                        *BDCV_COMMAND_RANGE, warnings)
    return Scenario(name=str(data.get('name', source)), duration=duration, initial=state,
                    prv_setpoint=prv, bdcv_command=bdcv,
                    description=str(data.get('description', '')),
                    faults=read_faults(data.get('faults'), f'{source}: faults'),
                    warnings=tuple(warnings))
