"""
The ROS interface of the rig emulator as data: the topic table.

All names are relative (resolved against the node namespace) except
``/diagnostics`` and ``/clock``, which are global by ROS convention.

This module is plain data: it imports no rclpy at module level, so offline
tools (bag writer, docs) can use it.  ``qos_profile()`` and ``msg_class()``
import lazily.
"""
from __future__ import annotations

from dataclasses import dataclass
import importlib
from typing import Dict, Tuple

from hydro_rig_sim.constants import COMMAND_TOPICS, SENSOR_NAMES

#: The node's default name (its namespace and name are ROS arguments).
NODE_NAME = 'hydro_rig'

FLUID_PRESSURE = 'sensor_msgs/msg/FluidPressure'
FLOAT64 = 'std_msgs/msg/Float64'
JOINT_STATE = 'sensor_msgs/msg/JointState'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
CLOCK = 'rosgraph_msgs/msg/Clock'


@dataclass(frozen=True)
class QoSSpec:
    """A QoS profile as plain data (ROS 2 policy names, lower case)."""

    reliability: str  # "reliable" | "best_effort"
    history: str = 'keep_last'
    depth: int = 10
    durability: str = 'volatile'


RELIABLE_10 = QoSSpec('reliable', 'keep_last', 10, 'volatile')
#: Publisher QoS of every per-tick sample topic: reliable with a history of 1000 samples
#: (1 s at 1 kHz), so a reliable reader stalled for up to about a second still gets every
#: sample resent (with keep-last 10 a 150 ms reader stall lost ~2 % of the samples).
SAMPLE_HISTORY_DEPTH = 1000
RELIABLE_SAMPLES = QoSSpec('reliable', 'keep_last', SAMPLE_HISTORY_DEPTH, 'volatile')
BEST_EFFORT_10 = QoSSpec('best_effort', 'keep_last', 10, 'volatile')


@dataclass(frozen=True)
class InterfaceTopic:
    """One row of the node's topic table (a bag's topic is rosbag.writer.TopicSpec)."""

    name: str          # relative unless it starts with '/'
    type: str  # noqa: A003 - "pkg/msg/Type"
    direction: str     # "pub" (node publishes) | "sub" (node subscribes)
    qos: QoSSpec
    description: str
    group: str   # "command" | "sensor" | "ground_truth" | "faults" | "diagnostics" | "clock"


#: The per-tick signals: (name, message type, quantity, unit and sign).
_SIGNALS = (
    ('p_a', FLUID_PRESSURE, 'chamber A pressure', 'absolute Pa (gauge + ambient_pressure)'),
    ('p_b', FLUID_PRESSURE, 'chamber B pressure', 'absolute Pa'),
    ('p_prv', FLUID_PRESSURE, 'PRV outlet pressure', 'absolute Pa'),
    ('q_a', FLOAT64, 'flow Q_A at port A', 'm^3/s (paper sign: + from supply into chamber A)'),
    ('q_b', FLOAT64, 'flow Q_B at port B', 'm^3/s (paper sign: + from chamber B to tank)'),
)


def _sample_rows(group: str, adjective: str, variance: str) -> list:
    """Return the rows of the sample topics of ``group`` ('sensor' or 'ground_truth')."""
    prefix = 'sensors/' if group == 'sensor' else 'ground_truth/'
    return [(prefix + name, type_, 'pub', RELIABLE_SAMPLES, f'{adjective} {what}, {unit}'
             + (f', variance {variance}' if type_ == FLUID_PRESSURE else ''), group)
            for name, type_, what, unit in _SIGNALS]


TOPICS: Tuple[InterfaceTopic, ...] = tuple(InterfaceTopic(*row) for row in (
    (COMMAND_TOPICS['prv'], FLOAT64, 'sub', BEST_EFFORT_10,
     'PRV set-point, Pa gauge (P_PRV demand); NaN/inf rejected, out of range clamped',
     'command'),
    (COMMAND_TOPICS['bdcv'], FLOAT64, 'sub', BEST_EFFORT_10,
     'BDCV spool command, -1..1 (+1: supply->A, B->tank; -1: supply->B, A->tank; 0: closed)',
     'command'),
    *_sample_rows('sensor', 'measured', 'Pa^2'),
    *_sample_rows('ground_truth', 'true', '0'),
    ('ground_truth/piston', JOINT_STATE, 'pub', RELIABLE_SAMPLES,
     'name [piston]: position x (m), velocity v (m/s), effort net hydraulic force (N)',
     'ground_truth'),
    ('ground_truth/faults', DIAGNOSTIC_ARRAY, 'pub',
     QoSSpec('reliable', 'keep_last', 10, 'transient_local'),
     'fault labels: one status per scenario fault, OK inactive / WARN active; at every '
     'change and 1 Hz (only with faults)', 'faults'),
    ('/diagnostics', DIAGNOSTIC_ARRAY, 'pub', RELIABLE_10,
     '1 Hz status: real-time factor, missed ticks, contact, command ages, RMW', 'diagnostics'),
    ('/clock', CLOCK, 'pub', RELIABLE_SAMPLES,
     'simulation time (only when publish_clock is true)', 'clock'),
))

TOPICS_BY_NAME: Dict[str, InterfaceTopic] = {t.name: t for t in TOPICS}

#: Topics produced by messages.tick_messages (one sample per tick).
SENSOR_TOPICS: Dict[str, str] = {n: 'sensors/' + n for n in SENSOR_NAMES}
GROUND_TRUTH_TOPICS: Dict[str, str] = {n: 'ground_truth/' + n for n in SENSOR_NAMES}
PISTON_TOPIC = 'ground_truth/piston'
PISTON_JOINT_NAME = 'piston'
DIAGNOSTICS_TOPIC = '/diagnostics'
FAULTS_TOPIC = 'ground_truth/faults'
CLOCK_TOPIC = '/clock'


def tick_topics(ground_truth: bool = True) -> Tuple[InterfaceTopic, ...]:
    """Topics that carry per-tick samples (what tick_messages can emit)."""
    groups = ('sensor', 'ground_truth') if ground_truth else ('sensor',)
    return tuple(t for t in TOPICS if t.group in groups)


def msg_class(type_string: str):
    """'sensor_msgs/msg/FluidPressure' -> the generated Python class."""
    pkg, kind, name = type_string.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def qos_profile(spec: QoSSpec):
    """Return the rclpy.qos.QoSProfile of a QoSSpec (imports rclpy lazily)."""
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                           ReliabilityPolicy)
    return QoSProfile(
        reliability={'reliable': ReliabilityPolicy.RELIABLE,
                     'best_effort': ReliabilityPolicy.BEST_EFFORT}[spec.reliability],
        history={'keep_last': HistoryPolicy.KEEP_LAST,
                 'keep_all': HistoryPolicy.KEEP_ALL}[spec.history],
        depth=spec.depth,
        durability={'volatile': DurabilityPolicy.VOLATILE,
                    'transient_local': DurabilityPolicy.TRANSIENT_LOCAL}[spec.durability],
    )
