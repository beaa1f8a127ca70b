"""
The console's Parameters capability: Foxglove get/set/subscribe on the node's ROS parameters.

A get or set runs in the node's executor thread (console.ExecutorQueue) through the node's
public parameter API (``get_parameters_by_prefix``, ``set_parameters``), so the same
descriptors (types, ranges, read-only) and the same ``on_set_parameters`` validation decide
as for ``ros2 param set``.  A refused value is left unchanged; the clients get an error
status message with the node's one-line reason and the value in force.  Every accepted
change, from ROS or from a client, reaches the subscribed clients (the node's
post-set-parameters callback -> ``publish_parameter_values``).
"""

from __future__ import annotations

from contextlib import suppress
import math
from typing import Callable, List

from foxglove import Parameter as FgParameter, ParameterType
from hydro_rig_sim.errors import one_line
from rclpy.parameter import Parameter

_T = Parameter.Type


def to_foxglove(param: Parameter) -> FgParameter:
    """Return the Foxglove parameter of an rclpy Parameter (doubles typed as float64)."""
    t, value = param.type_, param.value
    if t == _T.DOUBLE:
        return FgParameter(param.name, value=float(value), type=ParameterType.Float64)
    if t == _T.DOUBLE_ARRAY:
        return FgParameter(param.name, value=[float(v) for v in value],
                           type=ParameterType.Float64Array)
    if t == _T.BYTE_ARRAY:
        return FgParameter(param.name, value=bytes(b[0] if isinstance(b, bytes) else b
                                                   for b in value))
    if t in (_T.INTEGER_ARRAY, _T.BOOL_ARRAY, _T.STRING_ARRAY):
        return FgParameter(param.name, value=list(value))
    if t == _T.NOT_SET:
        return FgParameter(param.name)
    return FgParameter(param.name, value=value)


def _number(value, integer: bool):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError
    if integer:
        if isinstance(value, float) and not value.is_integer():
            raise ValueError
        return int(value)
    value = float(value)
    if not math.isfinite(value):
        raise ValueError
    return value


def from_foxglove(fp: FgParameter, declared: Parameter) -> Parameter:
    """Return an rclpy Parameter of the declared type; raise ValueError naming the type."""
    value, t = fp.get_value(), declared.type_
    try:
        if t == _T.BOOL and isinstance(value, bool):
            return Parameter(fp.name, t, value)
        if t in (_T.INTEGER, _T.DOUBLE):
            return Parameter(fp.name, t, _number(value, t == _T.INTEGER))
        if t == _T.STRING and isinstance(value, str):
            return Parameter(fp.name, t, value)
        if t in (_T.DOUBLE_ARRAY, _T.INTEGER_ARRAY) and isinstance(value, list):
            return Parameter(fp.name, t, [_number(v, t == _T.INTEGER_ARRAY) for v in value])
        if t == _T.STRING_ARRAY and isinstance(value, list) and all(
                isinstance(v, str) for v in value):
            return Parameter(fp.name, t, list(value))
        if t == _T.BOOL_ARRAY and isinstance(value, list) and all(
                isinstance(v, bool) for v in value):
            return Parameter(fp.name, t, list(value))
    except (ValueError, TypeError, OverflowError):
        pass
    kind = t.name.lower().replace('_', ' ')
    raise ValueError(f'{fp.name}: must be a finite {kind} (got {value!r}); value unchanged')


class ParameterBridge:
    """Get and set the node's parameters for the console (see the module docstring)."""

    def __init__(self, node, queue, status: Callable[[str, str], None]):
        """Serve ``node``'s parameters; ``status(text, level)`` tells the clients."""
        self._node, self._queue, self._status = node, queue, status
        self.server = None           # set once the server runs

    def _declared(self):
        return self._node.get_parameters_by_prefix('')

    def get(self, names: List[str]) -> List[FgParameter]:
        """Return the named parameters (every one when ``names`` is empty); report unknowns."""
        def run():
            declared = self._declared()
            wanted = sorted(declared) if not names else names
            unknown = [n for n in wanted if n not in declared]
            if unknown:
                self._status(f'unknown parameter(s): {", ".join(map(repr, unknown[:10]))}',
                             'warning')
            return [to_foxglove(declared[n]) for n in wanted if n in declared]
        return self._queue.call(run)

    def set(self, parameters: List[FgParameter]) -> List[FgParameter]:  # noqa: A003
        """Set each parameter through the node; return the values in force afterwards."""
        def run():
            declared = self._declared()
            names = []
            for fp in parameters:
                if fp.name not in declared:
                    self._refuse(f'{fp.name}: unknown parameter: nothing set')
                    continue
                names.append(fp.name)
                try:
                    param = from_foxglove(fp, declared[fp.name])
                except ValueError as exc:
                    self._refuse(str(exc))
                    continue
                try:
                    result = self._node.set_parameters([param])[0]
                except Exception as exc:  # noqa: B902 - rclpy's type/declaration errors
                    self._refuse(f'{fp.name}: refused ({one_line(exc)}); value unchanged')
                    continue
                if not result.successful:
                    now = self._node.get_parameter(fp.name).value
                    self._refuse(f'{fp.name}: refused ({one_line(result.reason)}); '
                                 f'the value stays {now!r}')
            declared = self._declared()
            return [to_foxglove(declared[n]) for n in dict.fromkeys(names)]
        return self._queue.call(run)

    def _refuse(self, text: str) -> None:
        self._status(text, 'error')

    def on_ros_change(self, parameters: List[Parameter]) -> None:
        """Publish accepted changes (any source) to the subscribed clients."""
        server = self.server
        if server is None or not parameters:
            return
        with suppress(Exception):             # a stopped server: nobody to tell
            server.publish_parameter_values([to_foxglove(p) for p in parameters])
