"""
Bind the node's parameters to rclpy with public API only, returning a NodeConfig.

Start-up: the node is created with ``automatically_declare_parameters_from_overrides``,
so every value the user gave (``-p``, ``--params-file``, ``parameter_overrides``) is
declared by rclpy itself and readable with ``get_parameters_by_prefix('')``.  Names that
are neither the node's (params.py) nor rclpy's own (``use_sim_time``,
``start_type_description_service``, ``qos_overrides.*``) are refused, which catches
misspelt names.  Each given value is type-checked (a YAML integer for a double is
taken as that double), the auto-declared parameter is undeclared, the whole set is
validated (config.py: ROS ranges, then the core's rules), and only then every
parameter is declared again with its descriptor (``ignore_override=True``, the value
already being the user's).  ``qos_overrides.*`` are undeclared too, so that rclpy
declares them read-only when the publishers are created.

Run time: ``live_update`` turns a list of rclpy Parameters into the next NodeConfig or
a refusal reason.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

from hydro_rig_sim.errors import one_line, ParameterError, unknown_name

from .. import params as P
from ..config import config_from_values, NodeConfig, spec, updated_config

#: Parameters rclpy declares for every node.
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')
QOS_PREFIX = 'qos_overrides.'
#: Node kwargs the binding relies on.
NODE_KWARGS = {'automatically_declare_parameters_from_overrides': True}
_TYPE_NAMES = {bool: 'bool', int: 'integer', float: 'double', str: 'string', bytes: 'byte array'}


def type_name(value: Any) -> str:
    """Return the ROS type name of a Python parameter value."""
    if isinstance(value, (list, tuple)):
        return 'array'
    return _TYPE_NAMES.get(type(value), type(value).__name__)


def coerce(spec_: P.ParamSpec, value: Any) -> Any:
    """Return ``value`` as the spec's type (integer -> double allowed) or raise ParameterError."""
    want = type(spec_.default)
    if want is list and isinstance(value, (list, tuple)) and all(
            isinstance(v, str) for v in value):
        return list(value)
    if want is float and type(value) is int:
        return float(value)
    if type(value) is not want:
        raise ParameterError(f'{spec_.name}: must be of type {spec_.type_name} '
                             f'({type_name(value)} {value!r} given)')
    return value


_NOT_SET_TEXT = 'PARAMETER_NOT_SET'


def node_init_error(exc: BaseException, node_name: str, kwargs: Dict[str, Any]) -> BaseException:
    """
    Return the error to raise when rclpy's Node() failed while declaring the overrides.

    A value given as ``[]`` (``-p name:=[]`` or in a params file) is an array of no type,
    PARAMETER_NOT_SET, which rclpy cannot declare: its ValueError names no parameter.
    A throw-away node of the same name is asked, with dynamically typed declarations
    (public API), which of the node's parameters came as ``[]``; the answer is one
    ParameterError.  Any other error is returned as it is.
    """
    if not isinstance(exc, ValueError) or _NOT_SET_TEXT not in str(exc):
        return exc
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    probe_kwargs = {k: v for k, v in kwargs.items()
                    if k in ('context', 'cli_args', 'namespace', 'use_global_arguments',
                             'parameter_overrides')}
    empty = []
    try:
        probe = Node(node_name, start_parameter_services=False, enable_rosout=False,
                     **probe_kwargs)
    except Exception:  # noqa: B902 - the probe is a courtesy; fall back to a general line
        probe = None
    if probe is not None:
        try:
            for s in P.parameter_specs():
                declared = probe.declare_parameter(
                    s.name, s.default, ParameterDescriptor(dynamic_typing=True))
                if declared.type_ == Parameter.Type.NOT_SET:
                    empty.append(s)
        finally:
            probe.destroy_node()
    if empty:
        s = empty[0]
        hint = ('omit it for the empty list' if s.type_name == 'string array'
                else f'give a {s.type_name}')
        return ParameterError(f'{s.name}: must be of type {s.type_name} (an empty array [] '
                              f'given, which has no type in ROS 2; {hint})')
    return ParameterError('a parameter was given as an empty array [], which has no type in '
                          'ROS 2 (give a typed value or omit it)')


def given_parameters(node) -> Dict[str, Any]:
    """Return the user-given values of the node's own parameters; refuse unknown names."""
    known = [s.name for s in P.parameter_specs()]
    declared = {n: p.value for n, p in node.get_parameters_by_prefix('').items()}
    check_qos_overrides(node, declared)
    for name in sorted(declared):
        if name in RCLPY_PARAMETERS or name.startswith(QOS_PREFIX) or spec(name) is not None:
            continue
        raise ParameterError(unknown_name(name, known))   # <= 3 close names (difflib)
    return {n: v for n, v in declared.items() if spec(n) is not None}


_QOS_CHOICES = {
    'reliability': ('reliable', 'best_effort', 'system_default', 'best_available'),
    'history': ('keep_last', 'keep_all', 'system_default'),
    'durability': ('volatile', 'transient_local', 'system_default', 'best_available'),
    'liveliness': ('automatic', 'manual_by_topic', 'system_default', 'best_available'),
}
_QOS_INTEGERS = ('depth', 'deadline', 'lifespan', 'liveliness_lease_duration')
#: Largest history depth accepted (the DDS type of the depth is a 32-bit integer).
QOS_DEPTH_MAX = 2 ** 31 - 1


def check_qos_overrides(node, declared: Dict[str, Any]) -> None:
    """Refuse a malformed ``qos_overrides.<topic>.<publisher|subscription>.<policy>``."""
    from hydro_rig_sim.interface.topics import TOPICS

    topics = {node.resolve_topic_name(t.name): t.direction for t in TOPICS}
    for name in sorted(n for n in declared if n.startswith(QOS_PREFIX)):
        value = declared[name]
        rest = name[len(QOS_PREFIX):]
        topic, entity, policy = rest.rsplit('.', 2) if rest.count('.') >= 2 else (rest, '', '')
        want = {'publisher': 'pub', 'subscription': 'sub'}.get(entity)
        if topic not in topics or want is None or topics[topic] != want:
            kinds = {'pub': 'publisher', 'sub': 'subscription'}
            known = ', '.join(f'{t}.{kinds[d]}' for t, d in sorted(topics.items()))
            raise ParameterError(f'{name}: no such entity (known: {known})')
        if policy in _QOS_CHOICES:
            if not isinstance(value, str) or value.lower() not in _QOS_CHOICES[policy]:
                raise ParameterError(f'{name}: must be one of '
                                     f'{", ".join(_QOS_CHOICES[policy])} (got {value!r})')
        elif policy in _QOS_INTEGERS:
            low = 1 if policy == 'depth' else 0
            if type(value) is not int or not low <= value <= QOS_DEPTH_MAX:
                raise ParameterError(f'{name}: must be an integer within [{low}, '
                                     f'{QOS_DEPTH_MAX}] (got {value!r})')
        else:
            raise ParameterError(f'{name}: unknown QoS policy {policy!r} (known: '
                                 f'{", ".join(sorted(_QOS_CHOICES) + list(_QOS_INTEGERS))})')


def declare(node) -> NodeConfig:
    """Declare every parameter with its descriptor on ``node``; return the start-up config."""
    given = given_parameters(node)
    values: Dict[str, Any] = {}
    explicit: Tuple[str, ...] = ()
    for s in P.parameter_specs():
        if s.name in given:
            values[s.name] = coerce(s, given[s.name])
            explicit += (s.name,)
        else:
            values[s.name] = s.default
    config = config_from_values(values, explicit)
    for name in list(given) + [n for n in node.get_parameters_by_prefix('')
                               if n.startswith(QOS_PREFIX)]:
        node.undeclare_parameter(name)
    from rclpy.exceptions import ParameterException

    for s in P.parameter_specs():
        try:
            node.declare_parameter(s.name, values[s.name], P.descriptor(s), ignore_override=True)
        except (ParameterException, ValueError, TypeError) as exc:  # a range rclpy refuses
            raise ParameterError(f'{s.name}: {exc}') from None
    return config


def live_update(config: NodeConfig, parameters) -> Tuple[Optional[NodeConfig], str]:
    """Return (next config, '') for accepted rclpy Parameters, else (None, reason)."""
    changes = {p.name: p.value for p in parameters if spec(p.name) is not None}
    if not changes:
        return config, ''
    try:
        return updated_config(config, changes), ''
    except (ParameterError, ArithmeticError, ValueError, TypeError) as exc:
        reason = one_line(exc)
        if not isinstance(exc, ParameterError):      # the core failed on a value: name it
            reason = f'{", ".join(sorted(changes))}: refused ({reason})'
        return None, reason
