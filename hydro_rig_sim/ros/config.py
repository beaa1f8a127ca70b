"""
The node's typed configuration: one immutable snapshot of every parameter (no rclpy).

``NodeConfig`` is what the parameter binding (param_binding.py) hands to the node at
start-up and after every accepted live change.  The node swaps its reference to the
snapshot in one assignment, so the tick thread always sees a consistent set of values
(it reads ``node.config`` once per tick and never a half-applied change).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import functools
import types
from typing import Any, Dict, Mapping, Optional, Tuple

from hydro_rig_sim.constants import SENSOR_NAMES
from hydro_rig_sim.errors import one_line, ParameterError
from hydro_rig_sim.lockstep_barrier import check_wait_for
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.sensors import default_sensor_parameters, SensorParameters
from hydro_rig_sim.units import NS_PER_S

from . import params as P


def _node_values(cls):
    """
    Give ``cls`` a read-only attribute per node parameter (ros/params.py), of its type.

    Named as the parameter with ``.`` as ``_`` (``foxglove.rate_hz``: ``foxglove_rate_hz``);
    a list parameter reads as a tuple.
    """
    for spec_ in P.node_specs():
        kind = tuple if isinstance(spec_.default, list) else type(spec_.default)
        value = property(lambda self, name=spec_.name, kind=kind: kind(self.values[name]),
                         doc=spec_.description)
        setattr(cls, spec_.name.replace('.', '_'), value)
    return cls


@_node_values
@dataclass(frozen=True)
class NodeConfig:
    """Every parameter of the node, validated, as one immutable value (and by attribute)."""

    values: Mapping[str, Any]                 # ROS parameter name -> value (every spec)
    rig: RigParameters
    sensors: Mapping[str, SensorParameters]
    period_ns: int = field(init=False)

    def __post_init__(self):
        """Freeze the mappings and derive the sample period."""
        object.__setattr__(self, 'values', types.MappingProxyType(dict(self.values)))
        object.__setattr__(self, 'sensors', types.MappingProxyType(dict(self.sensors)))
        object.__setattr__(self, 'period_ns', P.period_ns(self.values['sample_rate_hz']))

    @property
    def sim_time(self) -> bool:
        """Tell whether the node is the time source (/clock, stamps k*T from 0)."""
        return self.publish_clock or self.lockstep

    @property
    def status_period_ns(self) -> int:
        """Status log period in ns (0 = off)."""
        return int(self.status_period * NS_PER_S)


@functools.lru_cache(maxsize=None)
def _specs() -> Dict[str, P.ParamSpec]:
    return {s.name: s for s in P.parameter_specs()}


def config_from_values(values: Mapping[str, Any],
                       explicit: Tuple[str, ...] = ()) -> NodeConfig:
    """
    Validate a complete set of start-up values; raise ParameterError naming the culprit.

    ``explicit`` lists the names the user set: their errors are reported first, so a
    refused value is named even when the core's message names a derived quantity.
    """
    specs = _specs()
    given = ', '.join(explicit) or 'the defaults'
    try:
        rig = P.rig_parameters({n: values[n] for n, s in specs.items() if s.group == 'plant'})
        sensors = {}
        for sensor in SENSOR_NAMES:
            fields = {s.field: values[n] for n, s in specs.items() if s.sensor == sensor}
            sensors[sensor] = P.sensor_parameters(sensor, fields)
        failure = None
    except (ArithmeticError, ValueError, TypeError) as exc:
        failure = exc
    if failure is not None:
        # Refused as a whole: name the user-set value that the core refuses on its own, so
        # the error names it even when the core's message names a derived quantity. Values
        # valid together (e.g. prv_model 1 with a smaller dt) are never checked alone.
        for name in explicit:
            _check_alone(specs[name], values[name])
    for name in explicit + tuple(specs):
        reason = P.check_range(specs[name], values[name])
        if reason:
            raise ParameterError(reason)
    if failure is not None:
        if isinstance(failure, ParameterError):
            raise failure
        raise ParameterError(f'{given}: refused ({one_line(failure)})') from None
    config = NodeConfig(values, rig, sensors)
    if not config.publish_clock and config.real_time_factor != 1.0:
        raise ParameterError(
            f'real_time_factor: must be 1.0 unless publish_clock is true '
            f'(got {config.real_time_factor:g})')
    try:
        check_wait_for(config.lockstep_wait_for)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    if config.lockstep_wait_for and not config.lockstep:
        raise ParameterError('lockstep.wait_for: only with lockstep:=true')
    if config.prv_initial_setpoint > rig.p_prv_max:
        raise ParameterError(
            f'prv.initial_setpoint: must be within [0, plant.p_prv_max={rig.p_prv_max:g}] Pa '
            f'(got {config.prv_initial_setpoint:g})')
    return config


def _check_alone(spec_: P.ParamSpec, value: Any) -> None:
    """Validate one user-set value on the defaults; the error names that parameter."""
    try:
        if spec_.group == 'plant':
            P.rig_parameters({spec_.name: value})
        elif spec_.group == 'sensor':
            P.sensor_parameters(spec_.sensor, {spec_.field: value},
                                base=default_sensor_parameters()[spec_.sensor])
    except (ArithmeticError, ValueError, TypeError) as exc:
        text = one_line(exc)
        if isinstance(exc, ParameterError) and text.startswith(spec_.name + ':'):
            raise
        raise ParameterError(f'{spec_.name}: {value!r} refused ({text})') from None


def updated_config(config: NodeConfig, changes: Mapping[str, Any]) -> NodeConfig:
    """
    Return ``config`` with live ``changes`` applied; raise ParameterError if refused.

    Names that are not the node's (``use_sim_time``, ``qos_overrides.*``) are ignored:
    rclpy handles them.
    """
    specs = _specs()
    plant: Dict[str, Any] = {}
    sensors: Dict[str, Dict[str, Any]] = {}
    values = dict(config.values)
    for name, value in changes.items():
        spec = specs.get(name)
        if spec is None:
            continue
        if spec.read_only:   # rclpy refuses these before calling us; belt and braces
            raise ParameterError(f'{name}: read-only at run time')
        reason = P.check_range(spec, value)
        if reason:
            raise ParameterError(reason)
        if spec.group == 'plant':
            plant[spec.field] = value
        elif spec.group == 'sensor':
            sensors.setdefault(spec.sensor, {})[spec.field] = value
        values[name] = value
    rig = P.rig_parameters(plant, base=config.rig) if plant else config.rig
    new_sensors = dict(config.sensors)
    for sensor, fields in sensors.items():
        new_sensors[sensor] = P.sensor_parameters(sensor, fields, base=config.sensors[sensor])
    return NodeConfig(values, rig, new_sensors)


def emulator_for(config: NodeConfig):
    """Return (RigEmulator, scenario name) for a config; ParameterError if it cannot be built."""
    from hydro_rig_sim.emulator import RigEmulator
    from hydro_rig_sim.errors import HydroRigError
    from hydro_rig_sim.scenarios import load_scenario

    try:
        scenario = load_scenario(config.scenario) if config.scenario else None
    except HydroRigError as exc:
        raise ParameterError(f'scenario: {one_line(exc)}') from None
    try:
        emu = RigEmulator(
            config.rig, dict(config.sensors), sample_rate_hz=config.sample_rate_hz,
            seed=config.seed, scenario=scenario,
            initial_prv_setpoint=config.prv_initial_setpoint,
            initial_bdcv_command=config.bdcv_initial_command)
    except (HydroRigError, ValueError) as exc:
        raise ParameterError(one_line(exc)) from None
    return emu, scenario.name if scenario else ''


def spec(name: str) -> Optional[P.ParamSpec]:
    """Return the spec of a node parameter (None for rclpy's own parameters)."""
    return _specs().get(name)
