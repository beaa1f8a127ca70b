"""
The batch path of the offline bag: the bag's message streams from a Run's arrays.

The arrays come from ``hydro_rig_sim.run.run`` (batch strategy). Every sample message of a
topic has the same CDR size: its first message comes from the live node's serializer
(``tick_messages_serialized``), the others are that template with stamp and values patched
by numpy; the last one is checked against the serializer again. ``mcap_bulk.write_streams``
lays out the MCAP chunks.
"""

from __future__ import annotations

import numpy as np

from ..rosbag.mcap_bulk import MESSAGE_HEADER, Stream
from ..run import COLUMNS, RunArrays
from ..units import NS_PER_S

TRUTH_COLUMN = {name: COLUMNS.index(name)
                for name in ('x', 'v', 'p_a', 'p_b', 'q_a', 'q_b', 'p_prv')}


class _Sample:
    """A TickSample look-alike for row k, for the real serializer."""

    def __init__(self, run: RunArrays, k: int):
        row = run.samples[k + 1]
        self.truth = {name: float(row[col]) for name, col in TRUTH_COLUMN.items()}
        self.truth['force'] = float(run.force[k + 1])
        self.sensors = {}
        for name, (due, values) in run.sensors.items():
            i = np.searchsorted(due, k)
            hit = i < len(due) and due[i] == k
            self.sensors[name] = float(values[i]) if hit else None
        self.variances = dict(run.variances)


def _fields(size: int, kind: str, stamps: np.ndarray, values: dict) -> dict:
    """Patch list for mcap_bulk.Stream: ``{name: (CDR offset, format, values)}``."""
    offsets = {'pressure': {'value': size - 16, 'variance': size - 8},
               'flow': {'value': 4},
               'piston': {'position': size - 40, 'velocity': size - 24, 'effort': size - 8},
               'clock': {}}[kind]
    fields = {name: (offset, '<f8', values[name]) for name, offset in offsets.items()}
    if kind != 'flow':     # header.stamp (Clock: its clock field) right after encapsulation
        fields['sec'] = (4, '<i4', stamps // NS_PER_S)
        fields['nanosec'] = (8, '<u4', stamps % NS_PER_S)
    return fields


def build_streams(run: RunArrays, channel_ids: dict, ambient: float, ground_truth: bool,
                  clock: bool) -> tuple[list, list]:
    """Streams of every topic (relative name -> id in channel_ids) and their topic names."""
    from ..interface.messages import clock_serialized, tick_messages_serialized
    from ..constants import FLOW_SENSORS, PRESSURE_SENSORS
    from ..interface.topics import GROUND_TRUTH_TOPICS, PISTON_TOPIC, SENSOR_TOPICS

    n = len(run.stamps_ns)
    every = np.arange(n)
    plan = []      # (relative topic, kind, rows, values)
    for name in PRESSURE_SENSORS:
        due, values = run.sensors[name]
        plan.append((SENSOR_TOPICS[name], 'pressure', due,
                     {'value': values + ambient, 'variance': run.variances[name]}))
    for name in FLOW_SENSORS:
        due, values = run.sensors[name]
        plan.append((SENSOR_TOPICS[name], 'flow', due, {'value': values}))
    if ground_truth:
        for name in PRESSURE_SENSORS:
            plan.append((GROUND_TRUTH_TOPICS[name], 'pressure', every,
                         {'value': run.samples[1:, TRUTH_COLUMN[name]] + ambient,
                          'variance': 0.0}))
        for name in FLOW_SENSORS:
            plan.append((GROUND_TRUTH_TOPICS[name], 'flow', every,
                         {'value': run.samples[1:, TRUTH_COLUMN[name]]}))
        plan.append((PISTON_TOPIC, 'piston', every,
                     {'position': run.samples[1:, TRUTH_COLUMN['x']],
                      'velocity': run.samples[1:, TRUTH_COLUMN['v']],
                      'effort': run.force[1:]}))

    def serialized(k):
        return dict(tick_messages_serialized(_Sample(run, k), int(run.stamps_ns[k]), ambient,
                                             ground_truth))

    streams, topics = [], []
    if clock and n:
        template = clock_serialized(int(run.stamps_ns[0]))
        fields = _fields(len(template), 'clock', run.stamps_ns, {})
        streams.append(Stream(channel_ids['/clock'], 0, every, run.stamps_ns, template, fields))
        topics.append('/clock')
    for rank, (topic, kind, rows, values) in enumerate(plan, start=1):
        if not len(rows):
            continue
        template = serialized(int(rows[0]))[topic]
        stamps = run.stamps_ns[rows]
        stream = Stream(channel_ids[topic], rank, rows, stamps, template,
                        _fields(len(template), kind, stamps, values))
        last = serialized(int(rows[-1]))[topic]
        if stream.records[-1, MESSAGE_HEADER:].tobytes() != last:   # pragma: no cover
            raise RuntimeError(f'{topic}: batch CDR differs from the serializer')
        streams.append(stream)
        topics.append(topic)
    return streams, topics
