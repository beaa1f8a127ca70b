"""
Writing rosbag2 (version 9, MCAP storage) bags from serialized CDR messages.

Built on ``rosbags.rosbag2.Writer`` with the Jazzy-compatible MCAP storage of
:mod:`hydro_rig_sim.rosbag.mcap_storage`. ``metadata.yaml`` is written only by
:meth:`BagWriter.close` (rosbags writes it at close): a directory without it is an unfinished
or crashed recording, never a finished one (see :mod:`hydro_rig_sim.rosbag.recovery`).
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import os
from pathlib import Path
import tempfile
from typing import Iterable, Mapping, TYPE_CHECKING

from hydro_rig_sim.errors import BagError
from hydro_rig_sim.rosbag.mcap_storage import (BulkChunks, DEFAULT_CHUNK_BYTES, JazzyWriter,
                                               storage_file_name)
from hydro_rig_sim.rosbag.qos import Qos
from rosbags.rosbag2 import StoragePlugin, WriterError
from rosbags.typesys import get_typestore, Stores

if TYPE_CHECKING:
    from rosbags.interfaces import Connection

__all__ = ['BAG_VERSION', 'BagError', 'BagWriter', 'canonical_cdr', 'check_output_dir',
           'jazzy_typestore', 'message_definition', 'TopicSpec']

BAG_VERSION = 9


@functools.cache
def jazzy_typestore():
    """Return the rosbags typestore for ROS 2 Jazzy (message definitions, RIHS01 hashes)."""
    return get_typestore(Stores.ROS2_JAZZY)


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
    """
    Return the same CDR message with its alignment padding bytes zeroed.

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


@dataclass(frozen=True)
class TopicSpec:
    """One topic of a bag: fully qualified name, type, offered QoS profiles."""

    name: str
    msgtype: str
    offered_qos: tuple[Qos, ...] = ()
    type_hash: str | None = None  # checked against the typestore's hash when given


class BagWriter:
    """
    Write a rosbag2 v9 MCAP bag from already serialized CDR messages.

    >>> with BagWriter(path, topics) as bag:
    ...     bag.write('/sensors/p_a', stamp_ns, cdr_bytes)
    """

    def __init__(self, path: Path | str, topics: Iterable[TopicSpec] = (), *,
                 chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 custom_data: Mapping[str, str] | None = None) -> None:
        self.path = Path(path)
        check_output_dir(self.path)
        self._writer = JazzyWriter(self.path, version=BAG_VERSION,
                                   storage_plugin=StoragePlugin.MCAP)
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

    def open(self) -> None:  # noqa: A003 - BagWriter's public API (offline.py, recorder.py)
        try:
            self._writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f'cannot create bag {self.path}: {err}') from None
        self._writer.set_chunk_bytes(self._chunk_bytes)
        self._opened = True
        for spec in self._pending_topics:
            self.add_topic(spec)
        self._pending_topics = []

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

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        self.write_conn(self._conns[topic], topic, int(timestamp_ns), data)

    def connection(self, topic: str):
        return self._conns[topic]

    def write_conn(self, conn, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Fast path: ``conn`` from :meth:`connection`."""
        self._writer.write(conn, timestamp_ns, data)
        self.counts[topic] += 1

    def bulk_chunks(self) -> BulkChunks:
        """Return the writer of whole chunks (``mcap_bulk``); the bag must be open."""
        return BulkChunks(self._writer)

    def flush(self) -> None:
        """Close the pending chunk (if it holds messages) and hand it to the OS."""
        self._writer.flush_chunk()

    @property
    def bytes_written(self) -> int:
        written = self._writer.bytes_written()
        if written is None:      # not open (yet, or any more): the file as it is on disk
            storage = self.path / storage_file_name(self.path)
            return storage.stat().st_size if storage.exists() else 0
        return written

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
