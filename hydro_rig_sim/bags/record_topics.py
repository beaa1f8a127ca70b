"""
What ``hydro_rig record`` subscribes to, with which type and QoS (the recorder's topic plan).

* A topic of the rig's table (hydro_rig_sim/interface/topics.py), resolved in the recorder's
  ``--namespace`` (default ``/``), is *known*: its type and QoS come from the table, so the
  recorder subscribes to it at start-up, before the rig node exists.  A lockstep rig then
  finds the recorder's subscriptions on the graph and waits for them to match before it
  publishes sample 0 (ros/lockstep.py ``Discovery``), so the bag starts with sample 0.
* Any other topic is *discovered*: the recorder waits for a publisher and takes the type
  and QoS it offers (as ``ros2 bag record`` does).

Default (no topic named): every topic of the table, the command topics ``prv/command`` and
``bdcv/command`` included.  Subscriptions are reliable where the rig publishes reliable, and
always for the command topics (lockstep controllers publish reliable, rclpy's default; rclpy
warns about a best-effort publisher, which a reliable reader cannot match).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from hydro_rig_sim.interface.topics import qos_profile, QoSSpec, TOPICS
from hydro_rig_sim.rosbag.qos import Qos, qos_to_rosbags

from .topics import COMMAND_QOS, offered_qos, resolve_topic

_UNSPECIFIED_HASH = 'RIHS00_' + '0' * 64


@dataclass(frozen=True)
class PlannedTopic:
    """One topic to record: fully qualified name; type and QoS (None: to be discovered)."""

    name: str
    msgtype: str | None = None
    reliable: bool = True
    transient_local: bool = False
    offered: Qos | None = None     # what the rig offers (metadata if the graph shows nothing)

    @property
    def known(self) -> bool:
        """Tell whether type and QoS are known without discovery."""
        return self.msgtype is not None


def plan_topics(requested: Sequence[str] = (), namespace: str | None = None) -> list:
    """Return the PlannedTopic list for ``requested`` names (default: the whole table)."""
    ns = namespace or '/'
    table = {}
    for t in TOPICS:
        command = t.direction == 'sub'
        name = resolve_topic(t.name, ns)
        table[name] = PlannedTopic(
            name, t.type, reliable=t.qos.reliability == 'reliable' or command,
            transient_local=t.qos.durability == 'transient_local',
            offered=COMMAND_QOS if command else offered_qos(t))
    if not requested:
        return list(table.values())
    names = dict.fromkeys(resolve_topic(str(t), ns) for t in requested)
    return [table.get(name, PlannedTopic(name)) for name in names]


def discovered(topic: PlannedTopic, infos) -> PlannedTopic:
    """Return ``topic`` with type and QoS from its publishers' ``TopicEndpointInfo``."""
    from hydro_rig_sim.errors import BagError

    types = sorted({i.topic_type for i in infos})
    if len(types) != 1:
        raise BagError(f'topic {topic.name} has publishers of several types: {", ".join(types)}')
    return PlannedTopic(
        topic.name, types[0],
        reliable=all(int(i.qos_profile.reliability) == 1 for i in infos),
        transient_local=all(int(i.qos_profile.durability) == 1 for i in infos))


def subscription_qos(topic: PlannedTopic, depth: int):
    """Return the recorder's rclpy QoSProfile for ``topic`` (keep last ``depth``)."""
    return qos_profile(QoSSpec('reliable' if topic.reliable else 'best_effort', 'keep_last',
                               depth, 'transient_local' if topic.transient_local else 'volatile'))


def bag_topic(topic: PlannedTopic, infos):
    """
    Return the bag's TopicSpec for ``topic``, written when its first message is.

    Offered QoS and type hash come from the publishers the graph shows then (one profile per
    publisher, as ``ros2 bag record`` stores them); the rig's own QoS if it shows none.
    """
    from hydro_rig_sim.rosbag.writer import TopicSpec

    offered = tuple(qos_to_rosbags(i.qos_profile) for i in infos)
    if not offered and topic.offered is not None:
        offered = (topic.offered,)
    hashes = {str(i.topic_type_hash) for i in infos} - {'', _UNSPECIFIED_HASH}
    return TopicSpec(topic.name, topic.msgtype, offered,
                     type_hash=next(iter(hashes)) if len(hashes) == 1 else None)
