"""The single mapping from an emulator TickSample to ROS 2 messages.

Used by the live node and by the offline bag writer, so both produce identical
messages for identical samples.  Pure functions: no node, no rclpy context,
no state.

Conventions (see topics.py / api_spec.md):
* pressures are published ABSOLUTE: Pa = gauge (core) + ambient_pressure;
  ``variance`` = sensor noise variance (Pa^2), 0 for ground truth;
  ``header.frame_id`` = sensor name ("p_a", "p_b", "p_prv").
* flows are std_msgs/Float64 in m^3/s with the paper's signs.
* ground_truth/piston: JointState name ["piston"], position x (m),
  velocity v (m/s), effort = net hydraulic force (N).
* sensors whose value is None in the sample (decimation) are not emitted.
"""
from __future__ import annotations

from typing import Any, List, Tuple

from builtin_interfaces.msg import Time
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, Header

from .topics import (FLOW_NAMES, GROUND_TRUTH_TOPICS, PISTON_JOINT_NAME,
                     PISTON_TOPIC, PRESSURE_NAMES, SENSOR_TOPICS)

_NS = 1_000_000_000

DEFAULT_AMBIENT_PRESSURE = 101325.0  # Pa


def stamp_from_ns(stamp_ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time (exact, no float rounding)."""
    sec, nanosec = divmod(int(stamp_ns), _NS)
    return Time(sec=sec, nanosec=nanosec)


def ns_from_stamp(stamp: Time) -> int:
    return stamp.sec * _NS + stamp.nanosec


def fluid_pressure(stamp: Time, frame_id: str, gauge_pa: float, variance: float,
                   ambient_pressure: float) -> FluidPressure:
    return FluidPressure(header=Header(stamp=stamp, frame_id=frame_id),
                         fluid_pressure=float(gauge_pa) + ambient_pressure,
                         variance=float(variance))


def piston_state(stamp: Time, x: float, v: float, force: float) -> JointState:
    return JointState(header=Header(stamp=stamp), name=[PISTON_JOINT_NAME],
                      position=[float(x)], velocity=[float(v)], effort=[float(force)])


def tick_messages(sample: Any, stamp_ns: int, ambient_pressure: float = DEFAULT_AMBIENT_PRESSURE,
                  ground_truth: bool = True) -> List[Tuple[str, Any]]:
    """Messages for one emulator tick, as ``[(relative_topic, msg), ...]``.

    ``sample`` is a hydro_rig_sim.emulator.TickSample (``.sensors``, ``.variances``,
    ``.truth``); ``stamp_ns`` the header stamp in integer nanoseconds (the
    sample's instant on whatever clock the caller publishes on; the node uses
    start + index * period, the bag writer sample.stamp_ns).  Order: sensors
    (p_a, p_b, p_prv, q_a, q_b; absent when None), then ground truth (same order,
    then piston) if ``ground_truth``.  Every message gets its own stamp object,
    so callers may mutate messages independently.
    """
    sec, nanosec = divmod(int(stamp_ns), _NS)
    ambient = float(ambient_pressure)
    out: List[Tuple[str, Any]] = []
    sensors = sample.sensors
    variances = sample.variances
    for name in PRESSURE_NAMES:
        value = sensors.get(name)
        if value is not None:
            out.append((SENSOR_TOPICS[name],
                        fluid_pressure(Time(sec=sec, nanosec=nanosec), name, value, variances.get(name, 0.0), ambient)))
    for name in FLOW_NAMES:
        value = sensors.get(name)
        if value is not None:
            out.append((SENSOR_TOPICS[name], Float64(data=float(value))))
    if ground_truth:
        truth = sample.truth
        for name in PRESSURE_NAMES:
            out.append((GROUND_TRUTH_TOPICS[name],
                        fluid_pressure(Time(sec=sec, nanosec=nanosec), name, truth[name], 0.0, ambient)))
        for name in FLOW_NAMES:
            out.append((GROUND_TRUTH_TOPICS[name], Float64(data=float(truth[name]))))
        out.append((PISTON_TOPIC, piston_state(Time(sec=sec, nanosec=nanosec), truth["x"], truth["v"], truth["force"])))
    return out
