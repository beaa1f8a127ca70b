"""
The single mapping from an emulator TickSample to ROS 2 messages.

Used by the live node and by the offline bag writer, so both produce identical
messages for identical samples.  Pure functions: no node, no rclpy context,
no state.

Conventions (see topics.py):
* pressures are published ABSOLUTE: Pa = gauge (core) + ambient_pressure;
  ``variance`` = sensor noise variance (Pa^2), 0 for ground truth;
  ``header.frame_id`` = sensor name ("p_a", "p_b", "p_prv").
* flows are std_msgs/Float64 in m^3/s with the paper's signs.
* ground_truth/piston: JointState name ["piston"], position x (m),
  velocity v (m/s), effort = net hydraulic force (N).
* sensors whose value is None in the sample (decimation) are not emitted.

Two encodings of the same mapping (``_tick_fields`` is the mapping itself):
``tick_messages`` returns message objects; ``tick_messages_serialized``
returns the CDR bytes (little-endian XCDR1, what rmw_fastrtps puts on the
wire, with zeroed padding) built with ``struct``, which the node publishes
with ``Publisher.publish(bytes)`` -- about 15 us less per message than
converting message objects.  test/test_node_messages.py checks that both
deserialize to equal messages.
"""
from __future__ import annotations

import struct
from typing import Any, Iterator, List, Tuple

from builtin_interfaces.msg import Time
from hydro_rig_sim.constants import ATMOSPHERIC_PRESSURE, FLOW_SENSORS, PRESSURE_SENSORS
from hydro_rig_sim.units import NS_PER_S
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, Header

from .topics import GROUND_TRUTH_TOPICS, PISTON_JOINT_NAME, PISTON_TOPIC, SENSOR_TOPICS

# Field kinds produced by the mapping.
PRESSURE, FLOW, PISTON = 'pressure', 'flow', 'piston'


def stamp_from_ns(stamp_ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time (exact, no float rounding)."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def ns_from_stamp(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def _tick_fields(sample: Any, ambient_pressure: float,
                 ground_truth: bool) -> Iterator[Tuple[str, str, str, tuple, int]]:
    """
    Yield THE mapping: ``(topic, kind, frame_id, values, lag_ns)`` per message of one tick.

    pressure: values = (absolute Pa, variance Pa^2); flow: (m^3/s,);
    piston: (x m, v m/s, force N). lag_ns: how much older the measurement is than the tick
    (a delayed sample keeps its measurement stamp: ``sample.stamps``), else 0.
    """
    ambient = float(ambient_pressure)
    sensors = sample.sensors
    variances = sample.variances
    stamps = getattr(sample, 'stamps', None)
    for name in PRESSURE_SENSORS:
        value = sensors.get(name)
        if value is not None:
            lag = sample.stamp_ns - stamps[name] if stamps and name in stamps else 0
            yield (SENSOR_TOPICS[name], PRESSURE, name,
                   (float(value) + ambient, float(variances.get(name, 0.0))), lag)
    for name in FLOW_SENSORS:
        value = sensors.get(name)
        if value is not None:
            yield SENSOR_TOPICS[name], FLOW, '', (float(value),), 0
    if ground_truth:
        truth = sample.truth
        for name in PRESSURE_SENSORS:
            yield (GROUND_TRUTH_TOPICS[name], PRESSURE, name,
                   (float(truth[name]) + ambient, 0.0), 0)
        for name in FLOW_SENSORS:
            yield GROUND_TRUTH_TOPICS[name], FLOW, '', (float(truth[name]),), 0
        yield (PISTON_TOPIC, PISTON, '',
               (float(truth['x']), float(truth['v']), float(truth['force'])), 0)


# ------------------------------------------------------------ message objects
def tick_messages(sample: Any, stamp_ns: int, ambient_pressure: float = ATMOSPHERIC_PRESSURE,
                  ground_truth: bool = True) -> List[Tuple[str, Any]]:
    """
    Messages for one emulator tick, as ``[(relative_topic, msg), ...]``.

    ``sample`` is a hydro_rig_sim.emulator.TickSample (``.sensors``, ``.variances``,
    ``.truth``); ``stamp_ns`` the header stamp in integer nanoseconds (the
    sample's instant on whatever clock the caller publishes on; the node uses
    start + k * period, the bag writer sample.stamp_ns).  Order: sensors
    (p_a, p_b, p_prv, q_a, q_b; absent when None), then ground truth (same order,
    then piston) if ``ground_truth``.  Every message gets its own stamp object,
    so callers may mutate messages independently.
    """
    out: List[Tuple[str, Any]] = []
    for topic, kind, frame_id, values, lag in _tick_fields(sample, ambient_pressure,
                                                           ground_truth):
        header = Header(stamp=stamp_from_ns(int(stamp_ns) - lag), frame_id=frame_id)
        if kind == PRESSURE:
            msg = FluidPressure(header=header, fluid_pressure=values[0], variance=values[1])
        elif kind == FLOW:
            msg = Float64(data=values[0])
        else:
            msg = JointState(header=header, name=[PISTON_JOINT_NAME], position=[values[0]],
                             velocity=[values[1]], effort=[values[2]])
        out.append((topic, msg))
    return out


# --------------------------------------------------------------- CDR bytes
_ENCAPSULATION = b'\x00\x01\x00\x00'   # CDR little endian, options 0


def _pressure_struct(frame_id: str) -> struct.Struct:
    # payload: int32 sec, uint32 nanosec, uint32 len, chars+NUL, pad to 8, float64 x2
    n = len(frame_id.encode()) + 1
    pad = -(12 + n) % 8
    return struct.Struct(f'<4siII{n}s{pad}xdd')


_PRESSURE_STRUCTS = {name: (_pressure_struct(name), name.encode(),
                            len(name.encode()) + 1) for name in PRESSURE_SENSORS}
_FLOAT64 = struct.Struct('<4sd')
# JointState: header (frame_id ''), name [piston], position/velocity/effort of length 1.
_JOINT_NAME = PISTON_JOINT_NAME.encode()
_JN = len(_JOINT_NAME) + 1
_JOINT_STATE = struct.Struct(
    f'<4siII1s3xII{_JN}s{-(24 + _JN) % 4}x'  # header, name count, string
    + 'I4xd' + 'I4xd' + 'I4xd')             # three float64[1] (count, pad to 8, value)
_CLOCK = struct.Struct('<4siI')


def tick_messages_serialized(sample: Any, stamp_ns: int,
                             ambient_pressure: float = ATMOSPHERIC_PRESSURE,
                             ground_truth: bool = True) -> List[Tuple[str, bytes]]:
    """Return what tick_messages returns, each message as its CDR bytes (see module doc)."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    out: List[Tuple[str, bytes]] = []
    for topic, kind, frame_id, values, lag in _tick_fields(sample, ambient_pressure,
                                                           ground_truth):
        if kind == PRESSURE:
            st, name, n = _PRESSURE_STRUCTS[frame_id]
            s, ns = divmod(int(stamp_ns) - lag, NS_PER_S) if lag else (sec, nanosec)
            data = st.pack(_ENCAPSULATION, s, ns, n, name, values[0], values[1])
        elif kind == FLOW:
            data = float64_serialized(values[0])
        else:
            data = _JOINT_STATE.pack(_ENCAPSULATION, sec, nanosec, 1, b'', 1, _JN, _JOINT_NAME,
                                     1, values[0], 1, values[1], 1, values[2])
        out.append((topic, data))
    return out


def float64_serialized(value: float) -> bytes:
    """Return the CDR bytes of a std_msgs/Float64 (a command, a flow sample)."""
    return _FLOAT64.pack(_ENCAPSULATION, value)


def clock_serialized(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock CDR bytes for a stamp in ns."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return _CLOCK.pack(_ENCAPSULATION, sec, nanosec)


def cdr_matches_rmw() -> bool:
    """
    Tell whether tick_messages_serialized gives what the RMW's own serializer gives.

    Checked once at node start-up on a probe sample (same encapsulation, same length,
    deserializes to the same messages); otherwise the node publishes message objects.
    """
    from types import SimpleNamespace

    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock

    values = {'p_a': 1.5e6, 'p_b': -2.5e4, 'p_prv': 1.1e6, 'q_a': 1.25e-4, 'q_b': -3.5e-5,
              'x': 0.125, 'v': -0.25, 'force': 1234.5, 'contact': 0}
    names = PRESSURE_SENSORS + FLOW_SENSORS
    probe = SimpleNamespace(index=7, stamp_ns=7_000_000, truth=values,
                            sensors={n: values[n] for n in names},
                            variances=dict.fromkeys(names, 4.0))
    stamp = 1_234_567_890_123_456_789
    try:
        for (_, msg), (_, data) in zip(
                tick_messages(probe, stamp, ATMOSPHERIC_PRESSURE, True),
                tick_messages_serialized(probe, stamp, ATMOSPHERIC_PRESSURE, True)):
            ref = serialize_message(msg)
            back = deserialize_message(data, type(msg))
            if ref[:4] != data[:4] or len(ref) != len(data) or back != msg:
                return False
        return serialize_message(Clock(clock=stamp_from_ns(stamp))) == clock_serialized(stamp)
    except Exception:  # noqa: B902 - any failure: use the generic path
        return False


def fault_labels_message(statuses, stamp_ns: int):
    """ground_truth/faults: the plain-data label statuses (emulator.fault_labels) as a message."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    array = DiagnosticArray(status=[
        DiagnosticStatus(level=bytes([s['level']]), name=s['name'], message=s['message'],
                         hardware_id=s['hardware_id'],
                         values=[KeyValue(key=k, value=v) for k, v in s['values']])
        for s in statuses])
    array.header.stamp = stamp_from_ns(stamp_ns)
    return array
