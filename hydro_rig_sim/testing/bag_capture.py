"""
The run of a RigHarness as a rosbag2 bag: what the in-process rig published and received.

:class:`RunCapture` taps the rig node itself: each publisher of a rig topic (the topic table,
hydro_rig_sim/interface/topics.py) hands the capture every message it publishes, as CDR bytes, and
each command subscription (``prv/command``, ``bdcv/command``) every message it receives,
before the node handles it.  Nothing of the capture goes over DDS, so it cannot lose a
message and it changes neither the order nor the timing of the lockstep run.
:meth:`RigHarness.command` values are captured as messages on their command topic too.

Bag time is simulation time: a message published with tick k is logged at k*T (the tick's
``/clock``, published first), a command at the time of the last published tick (the sample
it answers).  Stamps continue across ``reset()`` (as the node's do); ``clear()`` (called by
the harness' reset) starts a new run.  :meth:`save` writes the run with the project's
:class:`~hydro_rig_sim.rosbag.writer.BagWriter` (rosbag2 v9, MCAP).
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Tuple

from hydro_rig_sim.bags.continuity import sample_stamp_ns
from hydro_rig_sim.bags.topics import COMMAND_QOS, resolve_topic
from hydro_rig_sim.interface.messages import float64_serialized
from hydro_rig_sim.interface.topics import CLOCK, CLOCK_TOPIC, COMMAND_TOPICS, FLOAT64, TOPICS
from hydro_rig_sim.rosbag.qos import qos_as_discovered, qos_to_rosbags
from hydro_rig_sim.rosbag.writer import BagWriter, canonical_cdr, TopicSpec


class RunCapture:
    """Every message the rig node publishes or receives on a rig topic, in sim time."""

    def __init__(self, node):
        """Tap the publishers and command subscriptions of the rig ``node``."""
        self._node = node
        ns = node.get_namespace()
        self._rig_topics = {resolve_topic(t.name, ns): t for t in TOPICS}
        self._commands = {resolve_topic(t, ns) for t in COMMAND_TOPICS.values()}
        self._by_input = {name: resolve_topic(t, ns) for name, t in COMMAND_TOPICS.items()}
        #: (topic, bag time [ns], CDR bytes, serialized by rclpy: padding to be zeroed)
        self._messages: List[Tuple[str, int, bytes, bool]] = []
        self._publishers: Dict[str, object] = {}
        self._tapped = set()
        self._now_ns = node.stamp_ns(node.tick_count)
        self.attach()

    # ------------------------------------------------------------------ taps
    def attach(self) -> None:
        """Tap publishers and command subscriptions created since (idempotent)."""
        from rclpy.serialization import serialize_message

        append = self._messages.append
        for pub in self._node.publishers:
            topic = pub.topic_name
            if topic not in self._rig_topics or id(pub) in self._tapped:
                continue
            self._tapped.add(id(pub))
            self._publishers[topic] = pub
            pub.publish = self._publish_tap(pub.publish, topic, serialize_message, append)
        for sub in self._node.subscriptions:
            if sub.topic_name not in self._commands or id(sub) in self._tapped:
                continue
            self._tapped.add(id(sub))
            sub.callback = self._receive_tap(sub.callback, sub.topic_name, sub.raw,
                                             serialize_message, append)

    def _publish_tap(self, publish, topic, serialize, append):
        clock = topic == CLOCK_TOPIC

        def tapped(msg):
            if isinstance(msg, (bytes, bytearray, memoryview)):
                data, padded = bytes(msg), False
            else:
                data, padded = serialize(msg), True
            if clock:   # the tick's time, published before its samples
                self._now_ns = sample_stamp_ns(CLOCK, data)
            append((topic, self._now_ns, data, padded))
            return publish(msg)
        return tapped

    def _receive_tap(self, callback, topic, raw, serialize, append):
        def tapped(msg):
            data = bytes(msg) if raw else serialize(msg)
            append((topic, self._now_ns, data, False))   # Float64: no padding
            return callback(msg)
        return tapped

    def command(self, name: str, value: float) -> None:
        """Capture a command set by :meth:`RigHarness.command` as a message on its topic."""
        self._messages.append((self._by_input[name], self._now_ns,
                               float64_serialized(float(value)), False))

    def clear(self) -> None:
        """Forget the messages captured so far (a reset starts a new run)."""
        self._messages.clear()   # the same list: the taps append to it

    # ------------------------------------------------------------------ save
    def _specs(self) -> List[TopicSpec]:
        specs = []
        for topic, pub in self._publishers.items():
            specs.append(TopicSpec(topic, self._rig_topics[topic].type,
                                   (qos_as_discovered(qos_to_rosbags(pub.qos_profile)),)))
        for topic in sorted(self._commands):
            offered = tuple(qos_as_discovered(qos_to_rosbags(info.qos_profile))
                            for info in self._node.get_publishers_info_by_topic(topic)
                            if info.node_name != self._node.get_name())
            specs.append(TopicSpec(topic, FLOAT64, offered or (COMMAND_QOS,)))
        return specs

    def save(self, path, custom_data: Optional[Dict[str, str]] = None) -> Path:
        """Write the captured run to the new bag directory ``path``; return ``path``."""
        path = Path(path)
        specs = self._specs()
        types = {spec.name: spec.msgtype for spec in specs}
        meta = {'hydro_rig_sim.writer': 'harness', 'hydro_rig_sim.clock': 'sim'}
        meta.update(custom_data or {})
        with BagWriter(path, specs, custom_data=meta) as bag:
            conns = {spec.name: bag.connection(spec.name) for spec in specs}
            write = bag.write_conn
            for topic, t_ns, data, padded in self._messages:
                if padded:
                    data = canonical_cdr(types[topic], data)
                write(conns[topic], topic, t_ns, data)
        return path
