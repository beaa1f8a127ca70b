"""
The one place that relies on rosbags internals: a Jazzy-compatible MCAP storage plugin.

rosbags' public API (``rosbags.rosbag2.Writer``) takes storage plugins through
``Writer.STORAGE_PLUGINS`` (its ``StorageWriter`` protocol). This module registers a subclass of
rosbags' own ``McapWriter`` that differs in three ways, none of which the public API offers:

* the storage file is ``<bag>/<bag>_0.mcap`` (rosbags writes ``<bag>.mcap``, which does not
  match the ``<name>_<N>.<ext>`` pattern of ``ros2 bag reindex``);
* each channel's metadata holds ``offered_qos_profiles`` *and* ``topic_type_hash``, as Jazzy's
  ``rosbag2_storage_mcap`` writes and reads them back;
* chunks close at a configurable size and are flushed to the OS at once, so a killed recorder
  leaves a file readable up to its last chunk;
* :class:`BulkChunks` (``BagWriter.bulk_chunks()``) appends whole chunks laid out elsewhere
  (``mcap_bulk``, the offline batch path) and keeps the counters rosbags writes the summary
  and ``metadata.yaml`` from.

``write()`` emits the same Message record as ``McapWriter.write`` (opcode 0x05, channel id,
sequence 0, log and publish time) without its per-record buffer; ``test/test_bags_storage.py``
checks record for record that the layout equals rosbags' own writer, so an upgrade that changes
it fails there; ``test/test_bags_batch.py`` does the same for the bulk chunks.

Specification of the records: https://mcap.dev/spec (Message 0x05, Chunk 0x06, Message Index
0x07, Chunk Index 0x08).
"""

from __future__ import annotations

from collections import defaultdict
from io import BytesIO
import os
from pathlib import Path
from typing import Mapping, TYPE_CHECKING

import numpy as np
from rosbags.rosbag2 import storage_mcap as _mcap_storage
from rosbags.rosbag2 import StoragePlugin, Writer

if TYPE_CHECKING:
    from rosbags.interfaces import Connection

DEFAULT_CHUNK_BYTES = 1 << 20
_INDEX_ENTRY = np.dtype([('log_time', '<u8'), ('offset', '<u8')])


def storage_file_name(bag_dir: Path | str) -> str:
    """Return the storage file name of a bag directory, as Jazzy's rosbag2 names it."""
    return f'{Path(bag_dir).name}_0.mcap'


class JazzyMcapWriter(_mcap_storage.McapWriter):
    """rosbags' MCAP storage writer with Jazzy naming, channel metadata and flushing."""

    chunk_bytes = DEFAULT_CHUNK_BYTES

    def __init__(self, path: Path, compression) -> None:
        """Create ``<path>/<name>_0.mcap`` (rosbags creates ``<name>.mcap``; renamed open)."""
        super().__init__(path, compression)
        new_path = path / storage_file_name(path)
        os.replace(self.path, new_path)
        self.path = new_path
        self.bio.flush()

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """Add a channel whose metadata also holds ``topic_type_hash``."""
        metadata = BytesIO()
        _mcap_storage.write_string(metadata, 'offered_qos_profiles')
        _mcap_storage.write_string(metadata, offered_qos_profiles)
        _mcap_storage.write_string(metadata, 'topic_type_hash')
        _mcap_storage.write_string(metadata, connection.digest or '')
        self.channels.append(_mcap_storage.Channel(
            connection.id, connection.msgtype, connection.topic,
            connection.ext.serialization_format, metadata.getvalue()))
        self.channel_stats[connection.id] = 0
        _mcap_storage.write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def write(self, connection: Connection, timestamp: int, data) -> None:
        """Append one Message record (the layout of ``McapWriter.write``) to the chunk."""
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
        """Close the pending chunk and hand it to the OS."""
        super().close_chunk()
        self.bio.flush()

    def pending_messages(self) -> int:
        """Return the number of messages in the open chunk."""
        return sum(len(v) for v in self.chunk.msgs.values())

    def pending_bytes(self) -> int:
        """Return the size of the open chunk."""
        return self.chunk.bio.tell()


class JazzyWriter(Writer):
    """rosbags' Writer with :class:`JazzyMcapWriter` as its MCAP storage plugin."""

    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: JazzyMcapWriter}

    def set_chunk_bytes(self, chunk_bytes: int) -> None:
        """Close chunks past ``chunk_bytes`` from now on (the bag must be open)."""
        self.storage.chunk_bytes = int(chunk_bytes)

    def flush_chunk(self) -> None:
        """Close the open chunk if it holds messages and hand it to the OS."""
        if self.storage is not None and self.storage.pending_messages():
            self.storage.close_chunk()

    def bytes_written(self) -> int | None:
        """Return the file size with the open chunk, or None when the bag is not open."""
        if self.storage is None:
            return None
        return self.storage.bio.tell() + self.storage.pending_bytes()


class BulkChunks:
    """
    Whole chunks appended to the MCAP file of an open :class:`JazzyWriter`.

    The caller lays out each chunk's Message records; :meth:`write_chunk` writes the Chunk
    record around them, one Message Index per channel (in the order of its first message in
    the chunk) and the Chunk Index entry, as ``McapWriter.close_chunk`` does. :meth:`finish`
    updates the counters rosbags writes the summary, the footer and ``metadata.yaml`` from.
    """

    def __init__(self, writer: JazzyWriter) -> None:
        """Close the open chunk if it holds messages; keep its schema and channel records."""
        storage = writer.storage
        if storage.pending_messages():
            storage.close_chunk()
        self._writer, self._storage = writer, storage
        self.prefix = storage.chunk.bio.getvalue()   # schema and channel records not yet written
        self.chunk_bytes = storage.chunk_bytes

    def write_chunk(self, prefix: bytes, body, chans: np.ndarray, stamps: np.ndarray,
                    offsets: np.ndarray) -> None:
        """
        Write one uncompressed chunk: ``prefix`` (schema/channel records) then ``body``.

        ``chans``, ``stamps`` [ns] and ``offsets`` (from the start of the chunk's records)
        describe each Message record of ``body``, in file order.
        """
        bio = self._storage.bio
        t_start, t_end = int(stamps[0]), int(stamps[-1])
        n_bytes = len(prefix) + len(body)
        head = (t_start.to_bytes(8, 'little') + t_end.to_bytes(8, 'little')
                + n_bytes.to_bytes(8, 'little') + (0).to_bytes(4, 'little') + _string('')
                + n_bytes.to_bytes(8, 'little'))
        chunk_start = bio.tell()
        bio.write(bytes([0x06]) + (len(head) + n_bytes).to_bytes(8, 'little'))
        bio.write(head)
        bio.write(prefix)
        bio.write(body)
        chunk_end = bio.tell()
        ids, first = np.unique(chans, return_index=True)
        index_offsets = []
        for cid in ids[np.argsort(first)]:
            mask = chans == cid
            entries = np.empty(int(mask.sum()), dtype=_INDEX_ENTRY)
            entries['log_time'] = stamps[mask]
            entries['offset'] = offsets[mask]
            data = entries.tobytes()
            index_offsets.append((int(cid), bio.tell()))
            bio.write(_record(0x07, int(cid).to_bytes(2, 'little')
                              + len(data).to_bytes(4, 'little') + data))
        rec = BytesIO()
        rec.write(t_start.to_bytes(8, 'little') + t_end.to_bytes(8, 'little'))
        rec.write(chunk_start.to_bytes(8, 'little')
                  + (chunk_end - chunk_start).to_bytes(8, 'little'))
        rec.write((len(index_offsets) * 10).to_bytes(4, 'little'))
        for cid, offset in index_offsets:
            rec.write(cid.to_bytes(2, 'little') + offset.to_bytes(8, 'little'))
        rec.write((bio.tell() - chunk_end).to_bytes(8, 'little'))
        rec.write(_string(''))
        rec.write(n_bytes.to_bytes(8, 'little') + n_bytes.to_bytes(8, 'little'))
        self._storage.chunks.append(rec)

    def finish(self, counts: Mapping[int, int], t_min: int, t_max: int) -> None:
        """Count ``{channel id: messages}`` in [t_min, t_max] ns; hand the file to the OS."""
        storage, writer = self._storage, self._writer
        storage.chunk = _mcap_storage.PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        storage.bio.flush()
        storage.message_start_time = min(storage.message_start_time, t_min)
        storage.message_end_time = max(storage.message_end_time, t_max)
        writer.min_timestamp = min(writer.min_timestamp, t_min)
        writer.max_timestamp = max(writer.max_timestamp, t_max)
        for cid, n in counts.items():
            storage.channel_stats[cid] += n
            writer.counts[cid] += n


def _string(text: str) -> bytes:
    data = text.encode()
    return len(data).to_bytes(4, 'little') + data


def _record(op: int, body: bytes) -> bytes:
    return bytes([op]) + len(body).to_bytes(8, 'little') + body
