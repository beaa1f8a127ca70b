"""Scenario = time profiles of the two commands + an initial state, read from YAML.

Profile points are ``[t, value]`` pairs (t in s from the start); ``step`` holds
each value until the next point, ``linear`` interpolates; before the first point
the first value holds, after the last the last. The PRV setpoint is in Pa gauge,
the BDCV command in [-1, 1].
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from hydro_rig_sim.errors import ScenarioError
from hydro_rig_sim.model.rig import RigState
from hydro_rig_sim.yaml_files import parse_yaml, read_yaml

BUILT_IN = ("paper", "reversal", "lab")


@dataclass(frozen=True)
class Profile:
    times: tuple
    values: tuple
    interpolation: str = "step"

    def __call__(self, t):
        """Value at time t [s] (a float), or an array of values for an array of times.

        One scalar rule serves both, so the node's tick-by-tick commands and the batch
        simulation's sampled ones are identical to the bit.
        """
        if np.ndim(t) == 0:
            return self.at(float(t))
        return np.array([self.at(float(x)) for x in np.ravel(t)]).reshape(np.shape(t))

    def at(self, t: float) -> float:
        times, values = self.times, self.values
        i = bisect_right(times, t) - 1
        if i < 0:
            return values[0]
        if self.interpolation == "step" or i == len(times) - 1:
            return values[i]
        fraction = (t - times[i]) / (times[i + 1] - times[i])
        return values[i] + fraction * (values[i + 1] - values[i])


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    initial: dict          # RigState fields given by the scenario; the rest default
    prv_setpoint: Profile
    bdcv_command: Profile
    description: str = ""

    def initial_state(self, params) -> RigState:
        """Initial state for these parameters: given fields, else x = L, 0, spool 1."""
        return RigState(**{"x": params.L, **self.initial})

    def commands(self, times: np.ndarray):
        """(PRV setpoint [Pa], BDCV command [-]) arrays at the given times [s]."""
        times = np.asarray(times, dtype=float)
        return (np.asarray(self.prv_setpoint(times), dtype=float),
                np.asarray(self.bdcv_command(times), dtype=float))


def load_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name, or a YAML file."""
    if name_or_path in BUILT_IN:
        text = resources.files("hydro_rig_sim.scenarios").joinpath(f"{name_or_path}.yaml").read_text()
        return scenario_from_mapping(parse_yaml(text, name_or_path, ScenarioError), name_or_path)
    if not Path(name_or_path).is_file():
        raise ScenarioError(f"scenario {name_or_path!r}: no such built-in scenario "
                            f"({', '.join(BUILT_IN)}) or file")
    data = read_yaml(name_or_path, f"scenario {name_or_path}", ScenarioError)
    return scenario_from_mapping(data, name_or_path)


def scenario_from_mapping(data, source: str = "scenario") -> Scenario:
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: must be a mapping with name, duration, prv_setpoint, bdcv_command")
    known = {"name", "description", "duration", "initial_state", "prv_setpoint", "bdcv_command"}
    unknown = set(data) - known
    if unknown:
        raise ScenarioError(f"{source}: unknown field(s) {', '.join(sorted(unknown))}")
    duration = _number(data.get("duration", 3.0), f"{source}: duration")
    if not duration > 0:
        raise ScenarioError(f"{source}: duration must be > 0 s (got {duration:g})")
    initial = data.get("initial_state") or {}
    if not isinstance(initial, dict) or set(initial) - set(RigState._fields):
        raise ScenarioError(f"{source}: initial_state must map some of {', '.join(RigState._fields)}")
    state = {k: _number(v, f"{source}: initial_state.{k}") for k, v in initial.items()}
    return Scenario(
        name=str(data.get("name", source)),
        description=str(data.get("description", "")),
        duration=duration,
        initial=state,
        prv_setpoint=_profile(data.get("prv_setpoint"), f"{source}: prv_setpoint", 0.0, math.inf),
        bdcv_command=_profile(data.get("bdcv_command"), f"{source}: bdcv_command", -1.0, 1.0),
    )


def _profile(data, where, low, high) -> Profile:
    if not isinstance(data, dict) or "points" not in data:
        raise ScenarioError(f"{where}: must be a mapping with 'points: [[t, value], ...]'")
    interpolation = data.get("interpolation", "step")
    if interpolation not in ("step", "linear"):
        raise ScenarioError(f"{where}.interpolation: must be 'step' or 'linear' (got {interpolation!r})")
    points = data["points"]
    if not isinstance(points, list) or not points:
        raise ScenarioError(f"{where}.points: must be a non-empty list of [t, value]")
    times, values = [], []
    for i, point in enumerate(points):
        if not isinstance(point, (list, tuple)) or len(point) != 2:
            raise ScenarioError(f"{where}.points[{i}]: must be [t, value]")
        t = _number(point[0], f"{where}.points[{i}] time")
        value = _number(point[1], f"{where}.points[{i}] value")
        if t < 0 or (times and t <= times[-1]):
            raise ScenarioError(f"{where}.points[{i}]: times must be >= 0 and increasing")
        if not low <= value <= high:
            raise ScenarioError(f"{where}.points[{i}]: value {value:g} outside [{low:g}, {high:g}]")
        times.append(t)
        values.append(value)
    return Profile(tuple(times), tuple(values), interpolation)


def _number(value, where) -> float:
    if isinstance(value, bool):
        raise ScenarioError(f"{where}: must be a number (got {value!r})")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{where}: must be a number (got {value!r})") from None
    if not math.isfinite(number):
        raise ScenarioError(f"{where}: must be finite (got {value!r})")
    return number
