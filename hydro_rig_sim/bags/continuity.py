"""
Sample continuity of a recorded bag: messages, stamp gaps and duplicates per topic.

Used by the stall test, ``benchmarks/bench_record.py`` and ``benchmarks/soak.py``. Every
stamped sample message of the rig (``sensor_msgs/FluidPressure``, ``sensor_msgs/JointState``)
starts with a ``std_msgs/Header``, so in little-endian CDR its stamp is the ``int32 sec,
uint32 nanosec`` pair right after the 4-byte encapsulation header; reading those 8 bytes
keeps a one-hour bag (tens of millions of messages) quick to check. ``std_msgs/Float64`` and
``rosgraph_msgs/Clock`` samples carry no header: they are counted, and Clock's own time is
checked like a stamp.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import struct

from hydro_rig_sim.units import NS_PER_S
from rosbags.rosbag2 import Reader

HEADER_STAMPED = ('sensor_msgs/msg/FluidPressure', 'sensor_msgs/msg/JointState')
CLOCK = 'rosgraph_msgs/msg/Clock'
_STAMP = struct.Struct('<iI')
_CDR_LE = (b'\x00\x01', b'\x00\x03')  # CDR / PL_CDR little-endian encapsulation ids


@dataclass
class TopicContinuity:
    """What one topic of a bag holds: counts, and where stamps skip or repeat."""

    topic: str
    msgtype: str
    messages: int = 0
    stamped: bool = False
    gaps: int = 0              # steps longer than one period
    missing: int = 0           # samples absent inside those gaps
    duplicates: int = 0        # steps of zero or negative length
    first_gaps: list = field(default_factory=list)   # (seconds after first stamp, samples missing)
    first_ns: int | None = None    # first stamp [ns] (None for unstamped topics)
    last_ns: int | None = None     # last stamp [ns] (None for unstamped topics)

    def add(self, stamp_ns: int | None, period_ns: int) -> None:
        """Account one message (stamp in ns, or None for an unstamped type)."""
        self.messages += 1
        if stamp_ns is None:
            return
        self.stamped = True
        if self.last_ns is None:
            self.first_ns = stamp_ns
        else:
            step = stamp_ns - self.last_ns
            if step <= 0:
                self.duplicates += 1
            elif step > period_ns:
                lost = round(step / period_ns) - 1
                self.gaps += 1
                self.missing += lost
                if len(self.first_gaps) < 4:
                    self.first_gaps.append(((self.last_ns - self.first_ns) / 1e9, lost))
        self.last_ns = stamp_ns

    @property
    def span_ns(self) -> int:
        """Last stamp minus first stamp [ns] (0 for unstamped topics)."""
        return 0 if self.first_ns is None else self.last_ns - self.first_ns


def sample_stamp_ns(msgtype: str, raw: bytes) -> int | None:
    """Stamp [ns] of a serialized rig sample, or None when its type carries none."""
    if msgtype not in HEADER_STAMPED and msgtype != CLOCK:
        return None
    if bytes(raw[:2]) not in _CDR_LE:
        raise ValueError(f'{msgtype}: not little-endian CDR')
    sec, nanosec = _STAMP.unpack_from(raw, 4)
    return sec * NS_PER_S + nanosec


def bag_continuity(bag_dir: Path | str, period_ns: int) -> dict:
    """``{topic: TopicContinuity}`` of a rosbag2 folder, in the order messages were stored."""
    result = {}
    with Reader(Path(bag_dir)) as reader:
        for conn in reader.connections:
            result[conn.topic] = TopicContinuity(conn.topic, conn.msgtype)
        for conn, _, raw in reader.messages():
            result[conn.topic].add(sample_stamp_ns(conn.msgtype, raw), period_ns)
    return result


def format_continuity(report: dict) -> str:
    """One line per topic: messages, gaps, samples missing, duplicates, first gaps."""
    lines = [f'{"topic":28} {"messages":>9} {"gaps":>5} {"missing":>8} {"duplicates":>10}']
    for topic in sorted(report):
        c = report[topic]
        if c.stamped:
            where = ' '.join(f'{t:.3f}s+{n}' for t, n in c.first_gaps)
            lines.append(f'{topic:28} {c.messages:9d} {c.gaps:5d} {c.missing:8d} '
                         f'{c.duplicates:10d}  {where}')
        else:
            lines.append(f'{topic:28} {c.messages:9d} {"-":>5} {"-":>8} {"-":>10}')
    return '\n'.join(lines)
