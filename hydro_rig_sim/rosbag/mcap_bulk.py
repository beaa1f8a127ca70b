"""
Append whole MCAP chunks (records and message indexes built with numpy) to a BagWriter.

rosbags' ``Writer.write`` costs about 2.8 us per message; a bag of the offline batch path
has every message ready at once, so this module lays out the chunks itself, in exactly the
form the MCAP storage writer produces message by message: the same Message records
(opcode 0x05, channel, sequence 0, log time = publish time), the same chunk boundaries (a
chunk is closed after the record that takes it past ``chunk_bytes``; the first chunk starts
with the schema and channel records rosbags put there). The chunk records, indexes and
counters are written by ``BagWriter.bulk_chunks()`` (``mcap_storage.BulkChunks``; that module
cites the MCAP specification of the records), so the file is byte for byte what
``BagWriter.write`` would give (test/test_bags_batch.py checks that record for record, and
reads the result with rosbags, the ``mcap`` library and ``@mcap/core``).
"""

from __future__ import annotations

from typing import Sequence

from numba import njit
import numpy as np

MESSAGE_HEADER = 31   # opcode u8, length u64, channel u16, sequence u32, log u64, publish u64


class Stream:
    """The messages of one channel: one CDR size, a template patched per message."""

    def __init__(self, channel_id: int, rank: int, rows: np.ndarray, stamps: np.ndarray,
                 template: bytes, fields: dict):
        """
        Lay out the Message records of one channel.

        rows: 0-based tick of each message (sort key), stamps [ns]; template: the CDR of
        one message; fields: ``{name: (offset in the CDR, numpy format, values)}`` patched
        into every message (stamps, readings).
        """
        self.channel_id = int(channel_id)
        self.rank = int(rank)          # position within a tick (write order of the tick path)
        self.rows = np.asarray(rows, dtype=np.int64)
        self.stamps = np.asarray(stamps, dtype=np.uint64)
        n, size = len(self.rows), MESSAGE_HEADER + len(template)
        names = ['op', 'length', 'channel', 'log_time', 'publish_time', *fields]
        formats = ['u1', '<u8', '<u2', '<u8', '<u8', *(f[1] for f in fields.values())]
        offsets = [0, 1, 9, 15, 23, *(MESSAGE_HEADER + f[0] for f in fields.values())]
        layout = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                           'itemsize': size})
        rec = np.zeros((n, size), dtype=np.uint8)
        rec[:, MESSAGE_HEADER:] = np.frombuffer(template, dtype=np.uint8)
        view = rec.reshape(-1).view(layout)
        view['op'] = 0x05
        view['length'] = size - 9
        view['channel'] = channel_id
        view['log_time'] = self.stamps
        view['publish_time'] = self.stamps
        for name, (_offset, _fmt, values) in fields.items():
            view[name] = values
        self.records = rec


@njit(cache=True)
def _scatter(dst, src, offsets):
    size = src.shape[1]
    for r in range(src.shape[0]):
        o = offsets[r]
        for b in range(size):
            dst[o + b] = src[r, b]


def write_streams(bag, streams: Sequence[Stream], topics: Sequence[str]) -> None:
    """
    Write every message of streams (topics[i]: the BagWriter topic of streams[i]).

    Order: by tick, then by rank (the tick path's order within a tick).
    """
    original = list(streams)
    streams = sorted(streams, key=lambda s: s.rank)
    if not streams or not any(len(s.rows) for s in streams):
        return
    sink = bag.bulk_chunks()
    n_ticks = max(int(s.rows.max()) + 1 for s in streams if len(s.rows))
    n_streams = len(streams)
    widths = np.array([s.records.shape[1] for s in streams], dtype=np.int64)
    if all(len(s.rows) == n_ticks for s in streams):
        # Every topic at every tick: fixed-size tick blocks, one strided copy per topic.
        block = int(widths.sum())
        buffer = np.empty(n_ticks * block, dtype=np.uint8)
        grid = buffer.reshape(n_ticks, block)
        column = np.concatenate(([0], np.cumsum(widths)))
        for j, s in enumerate(streams):
            grid[:, column[j]:column[j + 1]] = s.records
        starts = (np.arange(n_ticks, dtype=np.int64)[:, None] * block
                  + column[None, :-1]).reshape(-1)
        sizes_m = np.tile(widths, n_ticks)
        chans = np.tile(np.array([s.channel_id for s in streams], dtype=np.int64), n_ticks)
        stamps = np.stack([s.stamps for s in streams], axis=1).reshape(-1)
    else:
        # Some topics skip ticks (decimation): place every (tick, topic) slot, then compact.
        present = np.zeros((n_ticks, n_streams), dtype=bool)
        sizes = np.zeros((n_ticks, n_streams), dtype=np.int64)
        chan = np.zeros((n_ticks, n_streams), dtype=np.int64)
        stamp = np.zeros((n_ticks, n_streams), dtype=np.uint64)
        for j, s in enumerate(streams):
            present[s.rows, j] = True
            sizes[s.rows, j] = widths[j]
            chan[s.rows, j] = s.channel_id
            stamp[s.rows, j] = s.stamps
        flat_sizes = sizes.reshape(-1)
        starts_all = np.cumsum(flat_sizes) - flat_sizes
        buffer = np.empty(int(flat_sizes.sum()), dtype=np.uint8)
        for j, s in enumerate(streams):
            _scatter(buffer, s.records, starts_all[s.rows * n_streams + j])
        mask = present.reshape(-1)
        starts, sizes_m = starts_all[mask], flat_sizes[mask]
        chans, stamps = chan.reshape(-1)[mask], stamp.reshape(-1)[mask]
    ends = starts + sizes_m
    n_total = len(starts)

    prefix = sink.prefix            # schema and channel records: they open the first chunk
    limit = sink.chunk_bytes
    begin = 0
    while begin < n_total:
        base = int(starts[begin]) - len(prefix)
        # rosbags' rule: close the chunk after the record that takes it past the limit.
        end = min(int(np.searchsorted(ends, base + limit, side='right')) + 1, n_total)
        body = memoryview(buffer[starts[begin]:ends[end - 1]])
        sink.write_chunk(prefix, body, chans[begin:end], stamps[begin:end],
                         starts[begin:end] - base)
        prefix = b''
        begin = end
    counts: dict = {}
    for s, topic in zip(original, topics):
        counts[s.channel_id] = counts.get(s.channel_id, 0) + len(s.rows)
        bag.counts[topic] += len(s.rows)
    sink.finish(counts, int(stamps.min()), int(stamps.max()))
