"""
The node's ROS parameters as data: names, defaults, descriptors, validation.

Single source of truth for the parameter names and descriptors of ``hydro_rig``
and for ``config/rig.yaml`` (``render_parameter_file()``).  The plant and valve
parameters come from ``RigParameters.describe()`` (``plant.<name>``), the
sensors from ``SensorParameters.describe()`` and ``default_sensor_parameters()``
(``sensors.<sensor>.<field>``); values are validated by the core
(``RigParameters.replace`` / ``SensorParameters.replace``), which raise
``ParameterError`` with a one-line message naming the field; here the message
is prefixed with the ROS parameter path (``plant.m: must be > 0 (got -1)``).

No rclpy at import time (descriptors are built lazily), so docs/tools can use it.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Mapping, Optional, Tuple

from hydro_rig_sim.constants import (ATMOSPHERIC_PRESSURE, BDCV_COMMAND_RANGE, PRV_SETPOINT_MIN,
                                     SENSOR_NAMES)
from hydro_rig_sim.errors import one_line, ParameterError
from hydro_rig_sim.lockstep_barrier import LOCKSTEP_TIMEOUT_MIN
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.parameter_files import yaml_float
from hydro_rig_sim.scenarios.scenario import BUILT_IN
from hydro_rig_sim.sensors import default_sensor_parameters, SensorParameters
from hydro_rig_sim.sensors.parameters import sensor_kind

PLANT_PREFIX = 'plant.'
SENSOR_PREFIX = 'sensors.'
INF = math.inf

# ROS-side ranges come from the fields' declared bounds: RigParameters.ranges() and
# SensorParameters.ranges(kind) (descriptor ranges, inclusive ends); validate() stays the
# authority (open ends such as "> 0", span-relative and cross-field rules).
#: Ambient pressure range [Pa] (Everest summit ~3.4e4 Pa; a pressurised room ~1.1e5 Pa).
AMBIENT_PRESSURE_RANGE = (3.0e4, 1.2e5)
#: Shortest status log period [s] (0 = off).
STATUS_PERIOD_MIN = 0.01


@dataclass(frozen=True)
class ParamSpec:
    name: str                  # full ROS parameter name
    default: Any               # bool | int | float | str
    description: str           # with unit (and paper symbol)
    read_only: bool
    group: str                 # "node" | "plant" | "sensor"
    field: str = ''            # RigParameters / SensorParameters field
    sensor: str = ''           # sensor name for group "sensor"
    range: Optional[Tuple[float, float]] = None  # noqa: A003 - inclusive (from, to)
    constraints: str = ''      # additional_constraints text
    min_nonzero: float = 0.0   # > 0: values in (0, min_nonzero) are refused (0 = off)

    @property
    def type_name(self) -> str:
        return {bool: 'bool', int: 'integer', float: 'double', str: 'string',
                list: 'string array'}[type(self.default)]


def node_specs() -> List[ParamSpec]:
    """Every node-level parameter (NodeConfig: an attribute each)."""
    return [
        ParamSpec('sample_rate_hz', 1000.0,
                  'tick / sample rate of the emulator and of every sensors/* and ground_truth/* '
                  'topic [Hz]; 1e9/sample_rate_hz must be a whole number of ns', True, 'node',
                  range=(1.0, 100000.0)),
        ParamSpec('ambient_pressure', ATMOSPHERIC_PRESSURE,
                  "ambient (atmospheric) pressure added to the core's gauge pressures on "
                  'FluidPressure topics, which are absolute [Pa]; 3e4..1.2e5 (Everest summit '
                  '~3.4e4, a pressurised lab ~1.1e5)', False, 'node',
                  range=AMBIENT_PRESSURE_RANGE),
        ParamSpec('seed', 0, 'seed of the sensor noise generators (same seed, same noise) [-]',
                  True, 'node', range=(0, 2 ** 31 - 1)),
        ParamSpec('publish_ground_truth', True,
                  'publish ground_truth/* (true plant state) besides sensors/* [bool]',
                  False, 'node'),
        ParamSpec('publish_clock', False,
                  'publish /clock: simulation time starting at 0, stamps in simulation time, '
                  'paced by real_time_factor; false = wall-clock pacing, stamps = node clock '
                  'at start + k/sample_rate_hz [bool]', True, 'node'),
        ParamSpec('real_time_factor', 1.0,
                  'simulation speed relative to wall clock with publish_clock: 1 = real time, '
                  '10 = ten times faster, 0 = as fast as possible; must be 1 without '
                  'publish_clock [-]', True, 'node', range=(0.0, 1000.0)),
        ParamSpec('scenario', '',
                  'command profile played from start/reset: built-in name '
                  f"({', '.join(BUILT_IN)}), a scenario YAML path, or '' for none; a topic "
                  'command takes over its input [-]', True, 'node'),
        ParamSpec('prv.initial_setpoint', 0.0,
                  'PRV outlet pressure setpoint at start/reset without a scenario, gauge '
                  '[Pa] (P_PRV demand); 0..plant.p_prv_max', True, 'node',
                  range=(PRV_SETPOINT_MIN, INF)),
        ParamSpec('bdcv.initial_command', 1.0,
                  'BDCV spool command at start/reset without a scenario [-] (+1: supply->A, '
                  'B->tank; -1: reversed; 0: closed)', True, 'node', range=BDCV_COMMAND_RANGE),
        ParamSpec('realtime_priority', 0,
                  'SCHED_FIFO priority of the tick thread (1..99; needs CAP_SYS_NICE or an '
                  'rtprio limit, else a warning and normal scheduling); 0 = normal scheduling. '
                  'Ignored when real_time_factor is 0 [-]', True, 'node', range=(0, 99)),
        ParamSpec('lockstep', False,
                  'lockstep mode: the node is its own time source (/clock and stamps k*T from '
                  '0) and never advances on the wall clock, only when every lockstep.wait_for '
                  'topic has delivered since the last tick, on the step service or on the '
                  'lockstep.timeout guard; command subscriptions become reliable [bool]',
                  True, 'node'),
        ParamSpec('lockstep.wait_for', [],
                  'relative command topics (prv/command, bdcv/command) a controller publishes '
                  'once per sample; the next tick waits for one message on each (empty: only '
                  'the step service advances) [topic names]', True, 'node',
                  constraints='each of prv/command, bdcv/command; only with lockstep'),
        ParamSpec('lockstep.timeout', 0.0,
                  'lockstep guard [s, wall clock]: when the barrier has waited this long the '
                  'node advances with the commands in force and counts a lockstep timeout in '
                  '/diagnostics (WARN); 0 = wait forever, else 0.01..3600 (a shorter guard '
                  'fires on a healthy controller)', True, 'node', range=(0.0, 3600.0),
                  min_nonzero=LOCKSTEP_TIMEOUT_MIN, constraints='0 (wait forever) or >= 0.01 s'),
        ParamSpec('lockstep.steps_per_call', 1,
                  'ticks advanced by one call of the step service (std_srvs/Trigger) [-]',
                  False, 'node', range=(1, 1_000_000)),
        ParamSpec('status_period', 0.0,
                  'period of the one-line status log (sim time, x, P_A, P_B [bar gauge], '
                  'contact, real-time factor) [s]; 0 = off, else 0.01..3600 (at most 100 '
                  'lines/s: a log flood into an undrained stderr pipe freezes the process)',
                  False, 'node', range=(0.0, 3600.0), min_nonzero=STATUS_PERIOD_MIN,
                  constraints='0 (off) or >= 0.01 s'),
        ParamSpec('foxglove.port', 0,
                  'TCP port of the Foxglove WebSocket console (ros/console.py); 0 = off [-]',
                  True, 'node', range=(0, 65535)),
        ParamSpec('foxglove.host', '127.0.0.1',
                  'address the Foxglove console binds; it has no authentication, so an '
                  'address that is not loopback needs foxglove.allow_remote [host name or IP '
                  'address]', True, 'node'),
        ParamSpec('foxglove.allow_remote', False,
                  'let foxglove.host be an address other hosts can reach: anyone who can '
                  'reach it can then operate the rig (no authentication) [bool]',
                  True, 'node'),
        ParamSpec('foxglove.rate_hz', 100.0,
                  'rate of the Foxglove live view per topic: every n-th tick, '
                  'n = round(sample_rate_hz / rate_hz); live-changeable [Hz]', False, 'node',
                  range=(0.1, 100000.0)),
    ]


def _plant_specs() -> List[ParamSpec]:
    defaults = RigParameters.defaults().as_dict()
    plant_ranges = RigParameters.ranges()
    specs = []
    for name, unit, description, symbol, live, source in RigParameters.describe():
        text = f'{description} [{unit}]'
        if symbol:
            text += f'; paper symbol {symbol}'
        if source:
            text += f'; source: {source}'
        text += '; live-changeable' if live else '; read-only at run time'
        specs.append(ParamSpec(PLANT_PREFIX + name, float(defaults[name]), text, not live,
                               'plant', field=name, range=plant_ranges.get(name),
                               constraints='validated by RigParameters.validate()'))
    return specs


def _sensor_specs() -> List[ParamSpec]:
    defaults = default_sensor_parameters()
    fields = SensorParameters.describe()
    specs = []
    for sensor in SENSOR_NAMES:
        values = defaults[sensor].as_dict()
        ranges = SensorParameters.ranges(sensor_kind(sensor))
        signal_unit = 'Pa, gauge' if sensor.startswith('p_') else 'm^3/s'
        for field, unit, description in fields:
            if unit.startswith('signal unit'):
                unit = signal_unit
            value = values[field]      # an int (decimation) or a float, as declared
            specs.append(ParamSpec(
                f'{SENSOR_PREFIX}{sensor}.{field}', value,
                f'sensor {sensor}: {description} [{unit}]; live-changeable', False, 'sensor',
                field=field, sensor=sensor, range=tuple(map(type(value), ranges[field])),
                constraints='validated by SensorParameters.validate()'))
    return specs


def parameter_specs() -> List[ParamSpec]:
    """Every parameter the node declares (besides use_sim_time and qos_overrides.*)."""
    return node_specs() + _plant_specs() + _sensor_specs()


def descriptor(spec: ParamSpec):
    """rcl_interfaces/ParameterDescriptor for a spec (imports rcl_interfaces lazily)."""
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)
    kind = getattr(ParameterType, 'PARAMETER_' + spec.type_name.upper().replace(' ', '_'))
    d = ParameterDescriptor(name=spec.name, type=kind,
                            description=spec.description, read_only=spec.read_only,
                            additional_constraints=spec.constraints)
    if spec.range is not None:
        lo, hi = spec.range
        if spec.type_name == 'integer':
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                         step=0.0)]
    return d


# --------------------------------------------------------------------- validation
def check_range(spec: ParamSpec, value) -> Optional[str]:
    """Reason if ``value`` is not finite or outside the spec's ROS range (None if it is in)."""
    if isinstance(value, float) and not math.isfinite(value):
        return f'{spec.name}: must be finite (got {value!r})'
    if spec.range is None:
        return None
    lo, hi = spec.range
    if not lo <= value <= hi:
        return f'{spec.name}: must be within [{lo:g}, {hi:g}] (got {value!r})'
    if spec.min_nonzero and 0 < value < spec.min_nonzero:
        return f'{spec.name}: must be 0 (off) or >= {spec.min_nonzero:g} (got {value!r})'
    return None


def rig_parameters(values: Mapping[str, float],
                   base: RigParameters | None = None) -> RigParameters:
    """
    ``{"plant.m": 20.0, ...}`` (or field names) -> validated RigParameters.

    Raises ParameterError whose message starts with ``plant.<field>``.
    """
    changes = {k[len(PLANT_PREFIX):] if k.startswith(PLANT_PREFIX) else k: v
               for k, v in values.items()}
    try:
        return RigParameters.from_mapping(changes, base=base)
    except ParameterError as exc:
        raise ParameterError(_prefixed(PLANT_PREFIX, str(exc))) from None


def sensor_parameters(sensor: str, values: Mapping[str, Any],
                      base: SensorParameters | None = None) -> SensorParameters:
    """
    ``{"noise_sigma": ...}`` for one sensor -> validated SensorParameters.

    Raises ParameterError whose message starts with ``sensors.<sensor>.<field>``.
    """
    try:
        return SensorParameters.from_mapping(dict(values), base=base)
    except (ParameterError, ValueError, TypeError) as exc:
        raise ParameterError(_prefixed(f'{SENSOR_PREFIX}{sensor}.', str(exc))) from None


def _prefixed(prefix: str, message: str) -> str:
    message = one_line(message)
    head = message.split(':', 1)[0]
    if head and ' ' not in head:      # "field: reason" -> "prefix.field: reason"
        return prefix + message
    return f"{prefix.rstrip('.')}: {message}"


def period_ns(sample_rate_hz: float) -> int:
    """Sample period in integer ns; ParameterError unless 1e9/rate is a whole number of ns."""
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise ParameterError(f'sample_rate_hz: must be > 0 and finite (got {sample_rate_hz!r})')
    exact = 1e9 / sample_rate_hz
    rounded = round(exact)
    if rounded < 1 or abs(exact - rounded) > 1e-3:
        raise ParameterError(
            f'sample_rate_hz: the period 1e9/sample_rate_hz must be a whole number of ns for '
            f'exactly periodic stamps (got {sample_rate_hz:g} Hz -> {exact:.3f} ns)')
    return int(rounded)


# ------------------------------------------------------------- parameter file
def _yaml_value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return '.inf' if value > 0 else '-.inf'
        return yaml_float(value)
    if isinstance(value, list):
        return '[' + ', '.join(_yaml_value(v) for v in value) + ']'
    return "'" + str(value).replace("'", "''") + "'"


def render_parameter_file() -> str:
    """Return the text of config/rig.yaml: every parameter at its default, each commented."""
    lines = [
        '# hydro_rig_node parameters (ROS 2 parameter file).',
        '#   hydro_rig_node --ros-args --params-file config/rig.yaml',
        "# '/**' applies to every node that loads the file, so it works for any namespace",
        '# (--ros-args -r __ns:=/rig1). Units are SI; the core works in gauge pressure',
        '# (tank P_t = 0), FluidPressure topics are absolute (+ ambient_pressure).',
        '# plant.*: Table I of the paper + documented assumptions (= RigParameters.defaults());',
        '# read-only at run time unless marked live. sensors.*: live-changeable.',
        '# Publisher QoS can be overridden with the standard qos_overrides, e.g.',
        '#   qos_overrides:',
        '#     /sensors/p_a:',
        '#       publisher: {reliability: best_effort, depth: 100}',
        '# Regenerate: python -m hydro_rig_sim.ros.params > config/rig.yaml',
        '/**:',
        '  ros__parameters:',
    ]
    tree: Dict = {}
    comments: Dict[Tuple[str, ...], str] = {}
    specs = parameter_specs()
    leaves = {spec.name for spec in specs}
    for spec in specs:
        path = tuple(spec.name.split('.'))
        for i in range(1, len(path)):   # a parameter that is also a prefix: dotted keys
            if '.'.join(path[:i]) in leaves:
                path = path[:i - 1] + ('.'.join(path[i - 1:]),)
                break
        node = tree
        for part in path[:-1]:
            node = node.setdefault(part, {})
        node[path[-1]] = spec.default
        comments[path] = spec.description

    def emit(node, path, indent):
        for key, value in node.items():
            sub = path + (key,)
            pad = '  ' * indent
            if isinstance(value, dict):
                lines.append(f'{pad}{key}:')
                emit(value, sub, indent + 1)
            elif value == []:   # a parameter file cannot hold an empty array (no type)
                lines.append(f"{pad}# {key}: ['prv/command']  # default empty; {comments[sub]}")
            else:
                lines.append(f'{pad}{key}: {_yaml_value(value)}  # {comments[sub]}')

    emit(tree, (), 2)
    return '\n'.join(lines) + '\n'


if __name__ == '__main__':  # pragma: no cover
    import sys
    sys.stdout.write(render_parameter_file())
