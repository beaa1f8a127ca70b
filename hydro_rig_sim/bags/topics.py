"""
The rig's topics as the bag code needs them, read from the interface's table.

``hydro_rig_sim.interface.topics`` owns the table (name, type, QoS); this module only adapts it:
fully qualified names for a namespace, the offered QoS as rosbags objects, and which topics the
node *publishes* (the command topics are subscriptions of the node).
"""

from __future__ import annotations

from hydro_rig_sim.interface.topics import InterfaceTopic, TOPICS
from hydro_rig_sim.rosbag.qos import Qos, qos_as_discovered, qos_from_spec

#: Offered QoS stored for a command topic when its publishers are not known (rclpy's default).
COMMAND_QOS = qos_as_discovered(qos_from_spec(reliable=True))


def resolve_topic(name: str, namespace: str = '/') -> str:
    if name.startswith('/'):
        return name
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{name}'


def offered_qos(topic: InterfaceTopic) -> Qos:
    """Return the QoS a recorder sees for the node's publisher (see ``qos_as_discovered``)."""
    qos = topic.qos
    return qos_as_discovered(qos_from_spec(qos.reliability == 'reliable', qos.depth,
                                           qos.durability == 'transient_local'))


def published_topics(*, ground_truth: bool = True, diagnostics: bool = True,
                     clock: bool = True) -> list[InterfaceTopic]:
    """Topics the node publishes (optionally without ground truth / diagnostics / clock)."""
    left_out = {group for group, wanted in (('ground_truth', ground_truth),
                                            ('diagnostics', diagnostics), ('clock', clock))
                if not wanted}
    return [t for t in TOPICS if t.direction == 'pub' and t.group not in left_out]
