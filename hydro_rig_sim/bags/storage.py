"""rosbag2 (version 9, MCAP storage) writing shared by the offline writer and the live recorder.

Built on ``rosbags.rosbag2.Writer`` with a small MCAP storage subclass that makes the file look like
one written by Jazzy's ``rosbag2_storage_mcap``:

* the storage file is ``<bag>/<bag>_0.mcap`` (rosbags' default ``<bag>.mcap`` does not match the
  ``.+_(\\d+)\\.<ext>`` pattern ``ros2 bag reindex`` looks for, so a crashed bag could not be
  reindexed);
* each channel's metadata holds ``offered_qos_profiles`` *and* ``topic_type_hash`` (what Jazzy's
  plugin writes and reads back when it rebuilds metadata from the file alone);
* chunks are closed at a configurable size and flushed to the OS right away, and the recorder
  closes a chunk at least once a second, so a process killed mid-recording leaves an MCAP file
  that is readable up to the last closed chunk (no footer/summary, no ``metadata.yaml``:
  see :func:`recover_bag`).

``metadata.yaml`` is written only by :meth:`BagWriter.close` (atomically, via a temporary
file). A directory without it is an unfinished or crashed recording, never a finished one.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections import defaultdict
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Iterator, Mapping, Sequence

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2 import storage_mcap as _mcap_storage
from rosbags.rosbag2.storage_mcap import McapWriter, write_channel, write_string
from rosbags.typesys import Stores, get_typestore

if TYPE_CHECKING:
    from rosbags.interfaces import Connection

__all__ = [
    'BAG_VERSION',
    'BagError',
    'canonical_cdr',
    'BagWriter',
    'TopicSpec',
    'INFINITE_NS',
    'jazzy_typestore',
    'message_definition',
    'qos_to_rosbags',
    'qos_from_spec',
    'qos_as_discovered',
    'read_mcap_messages',
    'recover_bag',
    'storage_file_name',
]

BAG_VERSION = 9
DEFAULT_CHUNK_BYTES = 1 << 20
INFINITE_NS = 2**63 - 1  # rmw's "infinite" duration (RMW_DURATION_INFINITE)


try:
    from hydro_rig_sim.errors import HydroRigError as _Base
except ImportError:  # pragma: no cover - package layout without errors.py
    _Base = RuntimeError


class BagError(_Base):
    """A bag could not be written or read; the message is one line meant for the user."""


_TYPESTORE = None


def jazzy_typestore():
    """The rosbags typestore for ROS 2 Jazzy (message definitions and RIHS01 hashes)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def message_definition(msgtype: str) -> tuple[str, str]:
    """Return ``(full concatenated .msg definition, RIHS01 hash)`` for a Jazzy message type."""
    ts = jazzy_typestore()
    if msgtype not in ts.fielddefs:
        raise BagError(f'message type {msgtype} is unknown to the ROS 2 Jazzy typestore')
    msgdef, _ = ts.generate_msgdef(msgtype, ros_version=2)
    return msgdef, ts.hash_rihs01(msgtype)


#: CDR of these types has no alignment padding, so rclpy's serialization is already canonical.
_NO_PADDING = {'std_msgs/msg/Float64', 'rosgraph_msgs/msg/Clock'}


def canonical_cdr(msgtype: str, data: bytes) -> bytes:
    """The same CDR message with its alignment padding bytes zeroed.

    ``rclpy.serialization.serialize_message`` (Fast CDR) leaves padding bytes uninitialized
    (heap garbage), so two serializations of one message may differ byte-wise. A round trip
    through rosbags' CDR codec rewrites the identical layout with zero padding; the values
    are copied bit for bit.
    """
    if msgtype in _NO_PADDING:
        return data
    ts = jazzy_typestore()
    out = ts.serialize_cdr(ts.deserialize_cdr(data, msgtype), msgtype)
    if len(out) != len(data):  # pragma: no cover - would mean a layout difference
        raise BagError(f'{msgtype}: CDR round trip changed the size ({len(data)} -> {len(out)})')
    return bytes(out)


def storage_file_name(bag_dir: Path | str) -> str:
    """File name of the (single) storage file of a bag directory, as Jazzy's rosbag2 names it."""
    return f'{Path(bag_dir).name}_0.mcap'


# --------------------------------------------------------------------------------------------
# QoS
# --------------------------------------------------------------------------------------------


def _ns_to_time(ns: int) -> QosTime:
    ns = int(ns)
    if ns < 0 or ns >= INFINITE_NS:
        ns = INFINITE_NS
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def _duration_ns(value) -> int:
    """rclpy Duration, int nanoseconds or None -> int ns (0 = unspecified/infinite per rmw)."""
    if value is None:
        return 0
    if isinstance(value, int):
        return value
    return int(value.nanoseconds)


def qos_to_rosbags(profile) -> Qos:
    """Convert an ``rclpy.qos.QoSProfile`` (e.g. from ``get_publishers_info_by_topic``).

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
    """A publisher QoS as declared in code (keep last ``depth``)."""
    inf = _ns_to_time(INFINITE_NS)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=inf,
        lifespan=inf,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=inf,
        avoid_ros_namespace_conventions=False,
    )


def qos_as_discovered(qos: Qos) -> Qos:
    """The offered QoS as another participant sees it through discovery.

    DDS discovery does not carry the history policy, so rmw reports ``history: unknown,
    depth: 0`` for remote publishers; this is exactly what ``ros2 bag record`` (and our live
    recorder) stores. The offline writer stores the same so offline and live bags agree.
    """
    return qos._replace(history=QosHistory.UNKNOWN, depth=0)


# --------------------------------------------------------------------------------------------
# MCAP storage subclass
# --------------------------------------------------------------------------------------------


class _JazzyMcapWriter(McapWriter):
    """rosbags' MCAP storage writer with Jazzy-compatible naming, channel metadata and flushing."""

    chunk_bytes = DEFAULT_CHUNK_BYTES

    def __init__(self, path: Path, compression) -> None:
        super().__init__(path, compression)
        # Rename the freshly created file (the open descriptor stays valid on POSIX).
        new_path = path / storage_file_name(path)
        os.replace(self.path, new_path)
        self.path = new_path
        self.bio.flush()
        self.bytes_flushed = self.bio.tell()

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        metadata = BytesIO()
        write_string(metadata, 'offered_qos_profiles')
        write_string(metadata, offered_qos_profiles)
        write_string(metadata, 'topic_type_hash')
        write_string(metadata, connection.digest or '')
        self.channels.append(
            _mcap_storage.Channel(
                connection.id,
                connection.msgtype,
                connection.topic,
                connection.ext.serialization_format,
                metadata.getvalue(),
            )
        )
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def write(self, connection: Connection, timestamp: int, data) -> None:
        # Same record layout as rosbags' McapWriter.write, with a configurable chunk size and a
        # per-channel sequence number (as the MCAP C++ writer in rosbag2 leaves it: 0).
        if timestamp < self.message_start_time:
            self.message_start_time = timestamp
        if timestamp > self.message_end_time:
            self.message_end_time = timestamp
        self.channel_stats[connection.id] += 1
        chunk = self.chunk
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        bio = chunk.bio
        chunk.msgs[connection.id].append((timestamp, bio.tell()))
        bio.write(b'\x05')
        bio.write((22 + len(data)).to_bytes(8, 'little'))
        bio.write(connection.id.to_bytes(2, 'little'))
        bio.write(b'\x00\x00\x00\x00')
        ts = timestamp.to_bytes(8, 'little')
        bio.write(ts)
        bio.write(ts)
        bio.write(data)
        if bio.tell() > self.chunk_bytes:
            self.close_chunk()

    def close_chunk(self) -> None:
        super().close_chunk()
        self.bio.flush()
        self.bytes_flushed = self.bio.tell()

    def pending_messages(self) -> int:
        return sum(len(v) for v in self.chunk.msgs.values())


class _Writer(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _JazzyMcapWriter}


# --------------------------------------------------------------------------------------------
# Public writer
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TopicSpec:
    """One topic of a bag: fully qualified name, type, offered QoS profiles."""

    name: str
    msgtype: str
    offered_qos: tuple[Qos, ...] = ()
    type_hash: str | None = None  # checked against the typestore's hash when given


class BagWriter:
    """Write a rosbag2 v9 MCAP bag from already serialized CDR messages.

    >>> with BagWriter(path, topics) as bag:
    ...     bag.write('/sensors/p_a', stamp_ns, cdr_bytes)
    """

    def __init__(self, path: Path | str, topics: Iterable[TopicSpec] = (), *,
                 chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 custom_data: Mapping[str, str] | None = None) -> None:
        self.path = Path(path)
        check_output_dir(self.path)
        self._writer = _Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(str(key), str(value))
        self._chunk_bytes = int(chunk_bytes)
        self._conns: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self._opened = False
        self._closed = False
        self._pending_topics = list(topics)

    # context manager --------------------------------------------------------------------
    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False

    def open(self) -> None:
        try:
            self._writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f'cannot create bag {self.path}: {err}') from None
        self._storage.chunk_bytes = self._chunk_bytes
        self._opened = True
        for spec in self._pending_topics:
            self.add_topic(spec)
        self._pending_topics = []

    @property
    def _storage(self) -> _JazzyMcapWriter:
        return self._writer.storage  # type: ignore[return-value]

    @property
    def storage_path(self) -> Path:
        return self.path / storage_file_name(self.path)

    def add_topic(self, spec: TopicSpec) -> None:
        if spec.name in self._conns:
            raise BagError(f'topic {spec.name} added twice')
        msgdef, rihs01 = message_definition(spec.msgtype)
        if spec.type_hash and spec.type_hash != rihs01:
            raise BagError(
                f'{spec.name}: publisher type hash {spec.type_hash} differs from the Jazzy '
                f'definition of {spec.msgtype} ({rihs01})')
        self._conns[spec.name] = self._writer.add_connection(
            spec.name, spec.msgtype, msgdef=msgdef, rihs01=rihs01,
            serialization_format='cdr', offered_qos_profiles=list(spec.offered_qos))
        self.counts[spec.name] = 0

    @property
    def topics(self) -> list[str]:
        return list(self._conns)

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self._writer.write(self._conns[topic], int(timestamp_ns), data)
        self.counts[topic] += 1

    def connection(self, topic: str):
        return self._conns[topic]

    def write_conn(self, conn, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Fast path: ``conn`` from :meth:`connection`."""
        self._writer.write(conn, timestamp_ns, data)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Close the pending chunk (if it holds messages) and hand it to the OS."""
        st = self._storage
        if st is not None and st.pending_messages():
            st.close_chunk()

    @property
    def bytes_written(self) -> int:
        st = self._storage
        if st is None:
            return self.storage_path.stat().st_size if self.storage_path.exists() else 0
        return st.bio.tell() + st.chunk.bio.tell()

    def close(self) -> None:
        if self._closed or not self._opened:
            return
        self._closed = True
        try:
            self._writer.close()
        except OSError as err:
            raise BagError(f'cannot finish bag {self.path}: {err}') from None

    def abort(self) -> None:
        """Stop without summary and metadata.yaml (the bag stays marked unfinished)."""
        if self._closed:
            return
        self._closed = True
        self._writer.abort()


def check_output_dir(path: Path) -> None:
    """Fail with a one-line reason if ``path`` cannot become a new bag directory."""
    if path.exists() or path.is_symlink():
        raise BagError(f'output {path} exists already; choose a new directory')
    parent = path.parent if str(path.parent) else Path('.')
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise BagError(f'cannot create {path}: {probe} is not a directory')
    if not os.access(probe, os.W_OK | os.X_OK):
        raise BagError(f'cannot create {path}: {probe} is not writable')
    try:  # the real test (root passes os.access everywhere; read-only file systems do not)
        os.rmdir(tempfile.mkdtemp(prefix='.hydro_rig_probe_', dir=probe))
    except OSError as err:
        raise BagError(f'cannot create {path}: {probe} is not writable ({err.strerror})') from None


# --------------------------------------------------------------------------------------------
# Reading an unfinished MCAP file and recovering a crashed bag
# --------------------------------------------------------------------------------------------


def read_mcap_messages(mcap_path: Path | str) -> Iterator[tuple]:
    """Yield ``(schema, channel, message)`` from an MCAP file, complete or truncated.

    Uses the ``mcap`` package's non-seeking (linear) reader, which needs neither summary nor
    footer; a record cut off by a crash ends the iteration instead of raising.
    """
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader

    with open(mcap_path, 'rb') as f:
        reader = NonSeekingReader(f, validate_crcs=False)
        it = reader.iter_messages(log_time_order=False)   # streaming: survives a torn tail
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except (McapError, EOFError, ValueError, OSError):
                return  # truncated tail of a crashed recording
            except Exception as err:  # noqa: BLE001 - any decoding failure of the torn tail
                if type(err).__module__.startswith('mcap'):
                    return
                raise
            yield item


def recover_bag(bag_dir: Path | str) -> dict:
    """Turn a crashed recording (MCAP without summary, no metadata.yaml) into a complete bag.

    Every message up to the last complete record is copied, with its channel's QoS and type,
    into a fresh MCAP with summary and a ``metadata.yaml``; the original file is kept as
    ``<name>_0.mcap.crashed``. Returns ``{topic: count}``. (Jazzy's ``ros2 bag reindex <dir>
    -s mcap`` also works on such a directory: it only writes metadata.yaml.)
    """
    from rosbags.rosbag2.metadata import parse_qos

    bag_dir = Path(bag_dir)
    if (bag_dir / 'metadata.yaml').exists():
        raise BagError(f'{bag_dir} already has metadata.yaml: nothing to recover')
    candidates = sorted(bag_dir.glob('*.mcap'))
    if not candidates:
        raise BagError(f'{bag_dir}: no .mcap file to recover')
    src = candidates[0]
    crashed = src.with_name(src.name + '.crashed')
    os.replace(src, crashed)
    tmp_dir = Path(tempfile.mkdtemp(prefix='.recover_', dir=bag_dir.parent))
    tmp_bag = tmp_dir / bag_dir.name
    counts: dict[str, int] = defaultdict(int)
    try:
        writer = BagWriter(tmp_bag, custom_data={'recovered_from': crashed.name})
        writer.open()
        for _schema, channel, message in read_mcap_messages(crashed):
            if channel.topic not in writer.counts:
                qos = parse_qos(channel.metadata.get('offered_qos_profiles', '') or [])
                writer.add_topic(TopicSpec(channel.topic, _schema.name if _schema else '',
                                           tuple(qos)))
            writer.write(channel.topic, message.log_time, message.data)
            counts[channel.topic] += 1
        writer.close()
        for item in tmp_bag.iterdir():
            shutil.move(str(item), bag_dir / item.name)
    except BaseException:
        os.replace(crashed, src)
        raise
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    return dict(counts)


def qos_yaml_list(qos: Sequence[Qos]):
    """``offered_qos_profiles`` as it appears in a v9 metadata.yaml."""
    from rosbags.rosbag2.metadata import dump_qos_v9

    return dump_qos_v9(list(qos))

