"""
Offline bags: run the emulator tick loop as fast as the model runs.

Write what the live node would publish (same topics, types, stamps, QoS metadata) into a
rosbag2 v9 MCAP bag.

Sample messages are the CDR bytes of ``hydro_rig_sim.interface.messages.tick_messages_serialized``,
the very bytes the live node publishes (the same TickSample -> ROS mapping as
``tick_messages``, zero padding, so the same seed gives byte-identical bags). The optional
/diagnostics go through ``rclpy.serialization.serialize_message`` with the padding zeroed
(``canonical_cdr``). Bag time of every message = the sample stamp (sim time since start,
``sample.stamp_ns``); ``/clock`` carries the same time, like the node with ``publish_clock``.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
import math
from pathlib import Path
import shutil
import time
from typing import Any, Callable, Mapping

from hydro_rig_sim.constants import ATMOSPHERIC_PRESSURE
from hydro_rig_sim.emulator import make_emulator
from hydro_rig_sim.errors import BagError
from hydro_rig_sim.interface.topics import (CLOCK_TOPIC, DIAGNOSTICS_TOPIC, FAULTS_TOPIC,
                                            NODE_NAME)
from hydro_rig_sim.rosbag.reading import AMBIENT_KEY
from hydro_rig_sim.rosbag.writer import BagWriter, canonical_cdr, TopicSpec
from hydro_rig_sim.run import batch_reason, run
from hydro_rig_sim.units import NS_PER_S

from .topics import offered_qos, published_topics, resolve_topic


@dataclass
class OfflineResult:
    path: Path
    ticks: int
    counts: dict[str, int]
    duration_s: float          # simulated
    wall_s: float              # elapsed
    bytes: int  # noqa: A003 (public result field, read by cli/bags.py and benchmarks)
    method: str = 'tick'       # 'batch' or 'tick': which path wrote the bag

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


def write_offline_bag(out_dir: Path | str,
                      emulator_factory_or_scenario: Any = 'paper',
                      duration: float | None = None,
                      seed: int = 0, *,
                      parameters: Mapping[str, float] | None = None,
                      sensor_parameters: Mapping[str, Any] | None = None,
                      sample_rate_hz: float = 1000.0,
                      ambient_pressure: float = ATMOSPHERIC_PRESSURE,
                      namespace: str = '/',
                      ground_truth: bool = True,
                      clock: bool = True,
                      diagnostics: bool = False,
                      custom_data: Mapping[str, str] | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      method: str = 'auto') -> OfflineResult:
    """
    Write one offline bag and return what was written.

    ``emulator_factory_or_scenario``: a scenario (name such as ``"paper"``, YAML path or
    ``Scenario``), a ready ``RigEmulator``, or a callable ``factory(seed) -> RigEmulator``.
    ``duration``: simulated seconds (default: the scenario's duration).
    ``progress(done_ticks, total_ticks)`` is called now and then (e.g. a tqdm update).
    ``method``: ``'batch'`` (whole case at once, bags/batch.py), ``'tick'`` (the emulator's
    tick loop) or ``'auto'``: batch unless the case needs the tick path (diagnostics,
    faults; see ``run.batch_reason``). Both write the same bytes.
    """
    from rclpy.serialization import serialize_message

    from hydro_rig_sim.interface.messages import (clock_serialized, fault_labels_message,
                                                  tick_messages_serialized)

    src = emulator_factory_or_scenario
    if hasattr(src, 'tick'):
        emu = src
    elif callable(src) and not hasattr(src, 'prv_setpoint'):
        emu = src(seed)
    else:
        emu = make_emulator(src, seed, parameters=parameters,
                            sensor_parameters=sensor_parameters, sample_rate_hz=sample_rate_hz)
    scenario = emu.scenario
    if duration is None:
        if scenario is None:
            raise BagError('no duration given and the emulator has no scenario duration')
        duration = scenario.duration
    if not (duration > 0 and math.isfinite(duration)):
        raise BagError(f'duration must be > 0 s (got {duration})')
    rate = 1e9 / emu.period_ns   # the emulator's tick rate: what its stamps advance by
    n_ticks = emu.ticks_in(duration)
    if method not in ('auto', 'batch', 'tick'):
        raise BagError(f"method: must be 'auto', 'batch' or 'tick' (got {method!r})")
    reason = ('tick requested' if method == 'tick' else
              'diagnostics requested' if diagnostics else batch_reason(emu))
    if method == 'batch' and reason:
        raise BagError(f'batch path not possible: {reason}')
    use_batch = reason is None

    topics = published_topics(ground_truth=ground_truth, diagnostics=diagnostics, clock=clock)
    if not emu.faults:   # ground_truth/faults only when faults are configured
        topics = [t for t in topics if t.name != FAULTS_TOPIC]
    rel_to_abs = {t.name: resolve_topic(t.name, namespace) for t in topics}
    specs = [TopicSpec(rel_to_abs[t.name], t.type, (offered_qos(t),)) for t in topics]
    meta = {
        'hydro_rig_sim.writer': 'offline',
        'hydro_rig_sim.seed': str(seed),
        'hydro_rig_sim.scenario': scenario.name if scenario is not None else '',
        'hydro_rig_sim.duration_s': repr(float(duration)),
        'hydro_rig_sim.sample_rate_hz': repr(rate),
        AMBIENT_KEY: repr(float(ambient_pressure)),
        'hydro_rig_sim.namespace': namespace,
    }
    if parameters:
        meta['hydro_rig_sim.parameters'] = ','.join(f'{k}={v!r}' for k, v in parameters.items())
    meta.update({str(k): str(v) for k, v in (custom_data or {}).items()})

    diag_fn = _diagnostics_builder(namespace) if diagnostics else None
    t0 = time.perf_counter()
    with _no_partial_output(out_dir), BagWriter(out_dir, specs, custom_data=meta) as bag:
        conns = {rel: (name, bag.connection(name)) for rel, name in rel_to_abs.items()}
        msgtypes = {t.name: t.type for t in topics}
        if use_batch:
            _write_batch(bag, emu, n_ticks, conns, ambient_pressure, ground_truth,
                         CLOCK_TOPIC in conns)
            if progress is not None:
                progress(n_ticks, n_ticks)
        else:
            write = bag.write_conn
            step = max(1, n_ticks // 200)
            first = emu.index
            next_diag_ns = [NS_PER_S]  # like the node: the first status after 1 s

            def put(rel, stamp, data):
                name, conn = conns[rel]
                write(conn, name, stamp, data)

            def put_message(rel, stamp, msg):    # rclpy's CDR with the padding zeroed
                put(rel, stamp, canonical_cdr(msgtypes[rel], serialize_message(msg)))

            def write_tick(emu, s):
                stamp = int(s.stamp_ns)
                if CLOCK_TOPIC in conns:
                    put(CLOCK_TOPIC, stamp, clock_serialized(stamp))
                # The very bytes the live node publishes (zero padding, so reproducible).
                for rel, data in tick_messages_serialized(s, stamp, ambient_pressure,
                                                          ground_truth):
                    put(rel, stamp, data)
                if FAULTS_TOPIC in conns and s.fault_labels is not None:
                    put_message(FAULTS_TOPIC, stamp, fault_labels_message(s.fault_labels, stamp))
                if diag_fn is not None and stamp >= next_diag_ns[0]:
                    put_message(DIAGNOSTICS_TOPIC, stamp, diag_fn(emu, s, stamp))
                    next_diag_ns[0] += NS_PER_S
                k = emu.index - first
                if progress is not None and k % step == 0:
                    progress(k, n_ticks)

            run(emu, n_ticks, strategy='ticks', on_tick=write_tick)
        counts = dict(bag.counts)
    wall = time.perf_counter() - t0
    path = Path(out_dir)
    size = sum(p.stat().st_size for p in path.iterdir())
    return OfflineResult(path, n_ticks, counts, n_ticks / rate, wall, size,
                         'batch' if use_batch else 'tick')


@contextlib.contextmanager
def _no_partial_output(out_dir):
    """Remove ``out_dir`` if the block fails and it did not exist before: no half-written bag."""
    path = Path(out_dir)
    existed = path.exists() or path.is_symlink()
    try:
        yield
    except BaseException:          # a failed or interrupted run (also Ctrl-C)
        if not existed:
            shutil.rmtree(path, ignore_errors=True)
        raise


def _write_batch(bag, emu, n_ticks, conns, ambient, ground_truth, clock):
    from hydro_rig_sim.rosbag.mcap_bulk import write_streams

    from .batch import build_streams

    arrays = run(emu, n_ticks, strategy='batch')
    ids = {rel: conn.id for rel, (_name, conn) in conns.items()}
    streams, rel_topics = build_streams(arrays, ids, ambient, ground_truth, clock)
    write_streams(bag, streams, [conns[rel][0] for rel in rel_topics])


def _diagnostics_builder(namespace: str):
    """
    Return a 1 Hz DiagnosticArray builder like the node's (shared builder, interface/).

    The node's real-time task (``timing``: lag, missed ticks, achieved real-time factor)
    has no meaning offline and is left out; the emulator status says ``offline``.
    """
    from hydro_rig_sim.interface.diagnostics import build_array, emulator_snapshot
    from hydro_rig_sim.model import Contact

    fqn = resolve_topic(NODE_NAME, namespace)

    def build(emu, sample, stamp_ns):
        contact = Contact(sample.truth['contact']).name
        snapshot = emulator_snapshot(emu, fqn, contact, 'sim (offline bag writer)',
                                     message='offline')
        return build_array(snapshot, stamp_ns)

    return build
