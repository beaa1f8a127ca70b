"""QoS profiles between rclpy, rosbags and a bag's ``offered_qos_profiles``."""

from __future__ import annotations

from hydro_rig_sim.units import NS_PER_S
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

__all__ = ['INFINITE_NS', 'Qos', 'qos_as_discovered', 'qos_from_spec', 'qos_to_rosbags']

INFINITE_NS = 2**63 - 1  # rmw's "infinite" duration (RMW_DURATION_INFINITE)


def _ns_to_time(ns: int) -> QosTime:
    ns = int(ns)
    if ns < 0 or ns >= INFINITE_NS:
        ns = INFINITE_NS
    return QosTime(*divmod(ns, NS_PER_S))


def _duration_ns(value) -> int:
    """Return rclpy Duration, int nanoseconds or None as int ns (0 = unspecified)."""
    if value is None:
        return 0
    if isinstance(value, int):
        return value
    return int(value.nanoseconds)


def qos_to_rosbags(profile) -> Qos:
    """
    Convert an ``rclpy.qos.QoSProfile`` (e.g. from ``get_publishers_info_by_topic``).

    Integer policy values are shared between rmw and rosbags' enums (rmw_qos_*_policy_e).
    """
    def enum(cls, value, unknown):
        try:
            return cls(int(value))
        except (ValueError, TypeError):
            return unknown

    return Qos(
        history=enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        durability=enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        deadline=_ns_to_time(_duration_ns(profile.deadline)),
        lifespan=_ns_to_time(_duration_ns(profile.lifespan)),
        liveliness=enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=_ns_to_time(_duration_ns(profile.liveliness_lease_duration)),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def qos_from_spec(reliable: bool = True, depth: int = 10, transient_local: bool = False) -> Qos:
    """Return a publisher QoS as declared in code (keep last ``depth``)."""
    inf = _ns_to_time(INFINITE_NS)
    return Qos(
        history=QosHistory.KEEP_LAST, depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=inf, lifespan=inf, liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=inf, avoid_ros_namespace_conventions=False)


def qos_as_discovered(qos: Qos) -> Qos:
    """
    Return the offered QoS as another participant sees it through discovery.

    DDS discovery does not carry the history policy, so rmw reports ``history: unknown,
    depth: 0`` for remote publishers; this is exactly what ``ros2 bag record`` (and our live
    recorder) stores. The offline writer stores the same so offline and live bags agree.
    """
    return qos._replace(history=QosHistory.UNKNOWN, depth=0)
