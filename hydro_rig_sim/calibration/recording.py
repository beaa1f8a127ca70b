"""
Read a rig recording (rosbag2) into uniformly sampled arrays for the calibration.

Time base: the header stamps of ``sensors/p_a`` (the sample instants, simulation time in
offline bags, the node clock in live recordings), never the bag time, which a live
recording stamps with the receive time. ``std_msgs/Float64`` topics (flows, BDCV commands)
carry no header. The node publishes one flow sample per tick, in tick order, over a reliable
QoS (topics.RELIABLE_SAMPLES), so the flows are aligned *by order*: the i-th message of a flow
topic belongs to tick i + c, and only the constant c is taken from the receive times, as the
most frequent value of (tick of the ``sensors/p_a`` received nearest to it) - i
(``_Grid.place_unstamped``). A live recording delivers a topic's messages in bursts now and
then (resent history, executor batching), so a single message's receive time can be tens of
ticks off (-98 to +31 in lockstep recordings); the most frequent difference (the messages
that arrived promptly) over a block of messages is not. A lost flow message (a gap that the
order cannot show) is found where that difference steps from one block to the next. A
command acts from the interval after the one it arrives in (``_Grid.tick_after``);
``prv/command`` (the PRV setpoint) is read too, for ``--supply command``. The grid is
the median stamp interval of ``sensors/p_a``; pressures are converted from absolute
(FluidPressure) to gauge with the bag's ambient pressure (rosbag.reading.ambient_pressure:
``hydro_rig_sim.ambient_pressure_pa`` in its metadata, else ATMOSPHERIC_PRESSURE; a value
that is not a number is refused). The replay starts at ``start``, the first grid
point with P_A, P_B, P_PRV and (if the bag has it) ``ground_truth/piston`` all recorded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hydro_rig_sim.constants import BDCV_COMMAND_RANGE
from hydro_rig_sim.errors import BagError, one_line
from hydro_rig_sim.interface.topics import COMMAND_TOPICS, FLOAT64, FLUID_PRESSURE, SENSOR_TOPICS
from hydro_rig_sim.rosbag.reading import ambient_pressure, bag_directory
from hydro_rig_sim.rosbag.writer import jazzy_typestore
from hydro_rig_sim.units import NS_PER_S
import numpy as np

#: Signals the fit compares; the pressures must be in the bag, the flows are used if they are.
FITTED_SIGNALS = ('p_a', 'p_b', 'q_a', 'q_b')
REQUIRED_SIGNALS = ('p_a', 'p_b', 'p_prv')
PISTON_TOPIC = 'ground_truth/piston'
#: Messages per block over which the order-to-tick offset of a flow topic is taken.
ORDER_WINDOW = 200


@dataclass
class Recording:
    """
    A recording on a uniform grid t_k = k * period (s since the first sample).

    ``signals[name]`` is the recorded value at each grid point (SI, gauge; NaN where no sample
    arrived), ``bdcv[k]`` the BDCV command in force over (t_k, t_k+1].
    """

    path: Path
    period: float
    signals: dict
    bdcv: np.ndarray
    bdcv_source: str
    piston: tuple | None            # (x, v) at t_start from ground_truth/piston, if recorded
    ambient: float
    start: int = 0                  # grid index where the replay starts
    topics: dict = field(default_factory=dict)   # signal -> topic name in the bag
    prv_command: np.ndarray | None = None        # PRV setpoint [Pa gauge] over (t_k, t_k+1]
    prv_source: str = 'not recorded'
    bdcv_recorded: bool = False

    @property
    def n(self) -> int:
        """Return the number of grid points."""
        return len(self.bdcv)

    @property
    def duration(self) -> float:
        """Time of the last grid point [s]."""
        return (self.n - 1) * self.period

    def supply(self) -> np.ndarray:
        """P_PRV on the grid, gaps filled linearly [Pa gauge]."""
        p = self.signals['p_prv']
        ok = np.isfinite(p)
        return np.interp(np.arange(self.n), np.flatnonzero(ok), p[ok])


def _topic_for(names: set, relative: str, namespace: str | None, path: Path) -> str | None:
    """Return the bag topic that is ``relative`` in the rig's namespace; None if absent."""
    if namespace is not None:
        ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
        wanted = f'{ns}/{relative}'
        return wanted if wanted in names else None
    hits = sorted(n for n in names if n == '/' + relative or n.endswith('/' + relative))
    if len(hits) > 1:
        raise BagError(f'{path}: several rigs record {relative} ({", ".join(hits)}): '
                       'choose one with --namespace')
    return hits[0] if hits else None


def _read_messages(path: Path, namespace: str | None) -> tuple[dict, dict, dict]:
    """({topic: [(bag_ns, stamp_ns or None, value...)]}, {signal: topic}, {signal: msgtype})."""
    from rosbags.rosbag2 import Reader

    ts = jazzy_typestore()
    try:
        with Reader(path) as reader:
            names = {c.topic: c.msgtype for c in reader.connections}
            wanted = {sig: _topic_for(set(names), rel, namespace, path)
                      for sig, rel in {**SENSOR_TOPICS, 'bdcv': COMMAND_TOPICS['bdcv'],
                                       'prv': COMMAND_TOPICS['prv'],
                                       'piston': PISTON_TOPIC}.items()}
            for sig in REQUIRED_SIGNALS:
                if wanted[sig] is None:
                    have = ', '.join(sorted(names)) or 'none'
                    raise BagError(f'{path}: no topic {SENSOR_TOPICS[sig]} in the bag '
                                   f'(topics: {have})')
            topics = {sig: top for sig, top in wanted.items() if top is not None}
            conns = [c for c in reader.connections if c.topic in topics.values()]
            rows: dict = {top: [] for top in topics.values()}
            for conn, bag_ns, raw in reader.messages(connections=conns):
                msg = ts.deserialize_cdr(raw, conn.msgtype)
                rows[conn.topic].append(_row(conn.msgtype, bag_ns, msg))
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001 - rosbags raises several types for bad bags
        why = one_line(f'{type(err).__name__}: {err}')
        raise BagError(f'{path}: cannot read bag ({why[:300]})') from None
    types = {sig: names[top] for sig, top in topics.items()}
    return rows, topics, types


def _row(msgtype: str, bag_ns: int, msg) -> tuple:
    if msgtype == FLOAT64:
        return (bag_ns, None, float(msg.data))
    stamp = int(msg.header.stamp.sec) * NS_PER_S + int(msg.header.stamp.nanosec)
    if msgtype == FLUID_PRESSURE:
        return (bag_ns, stamp, float(msg.fluid_pressure))
    x = float(msg.position[0]) if len(msg.position) else np.nan   # JointState
    v = float(msg.velocity[0]) if len(msg.velocity) else 0.0
    return (bag_ns, stamp, x, v)


def load_recording(path: Path | str, namespace: str | None = None,
                   bdcv_default: float = 1.0) -> Recording:
    """Read the bag at ``path``; BagError (one line) for anything that is not a usable bag."""
    path = bag_directory(path)
    rows, topics, types = _read_messages(path, namespace)
    ref = np.array([r[:2] for r in rows[topics['p_a']]], dtype=np.int64)
    if len(ref) < 3:
        raise BagError(f'{path}: {topics["p_a"]} has {len(ref)} samples; need at least 3')
    order = np.argsort(ref[:, 1], kind='stable')
    ref = ref[order]
    steps = np.diff(ref[:, 1])
    period_ns = int(np.median(steps))
    if period_ns <= 0:
        raise BagError(f'{path}: {topics["p_a"]} header stamps do not increase')
    t0 = ref[0, 1]
    n = int(round((ref[-1, 1] - t0) / period_ns)) + 1
    ambient = ambient_pressure(path)
    grid = _Grid(t0, period_ns, n, ref)
    signals = {}
    for sig, top in topics.items():
        if sig in ('bdcv', 'prv', 'piston'):
            continue
        if types[sig] == FLUID_PRESSURE:
            signals[sig] = grid.place_stamped(rows[top]) - ambient
        else:
            signals[sig] = grid.place_unstamped(rows[top])
    bdcv, source = _commands(rows.get(topics.get('bdcv')), grid, n, float(bdcv_default),
                             BDCV_COMMAND_RANGE)
    bdcv_recorded = source is not None
    source = source or f'--bdcv {bdcv_default:g} (no bdcv/command in the bag)'
    prv, prv_source = _commands(rows.get(topics.get('prv')), grid, n, np.nan, (0.0, np.inf))
    if prv_source is not None and not np.isfinite(prv).all():
        first = int(np.argmax(np.isfinite(prv)))
        prv[:first] = prv[first]      # before the first command: as the first one
    have = np.all([np.isfinite(signals[sig]) for sig in REQUIRED_SIGNALS], axis=0)
    piston, pose = None, None
    if 'piston' in topics and rows[topics['piston']]:
        pose = np.full((n, 2), np.nan)
        for _bag, stamp, x, v in rows[topics['piston']]:
            k = grid.index(stamp)
            if 0 <= k < n:
                pose[k] = (x, v)
        have &= np.isfinite(pose[:, 0])
    if not have.any():
        raise BagError(f'{path}: no instant with P_A, P_B, P_PRV'
                       f'{" and the piston" if pose is not None else ""} all recorded')
    start = int(np.argmax(have))
    if pose is not None:
        piston = tuple(map(float, pose[start]))
    return Recording(path, period_ns * 1e-9, signals, bdcv, source, piston, ambient,
                     topics=topics, start=start,
                     prv_command=prv if prv_source is not None else None,
                     prv_source=prv_source or 'not recorded', bdcv_recorded=bdcv_recorded)


def _commands(rows, grid, n: int, default: float, limits) -> tuple:
    """(command over each grid interval, source text or None if not recorded)."""
    out = np.full(n, default)
    if not rows:
        return out, None
    lo, hi = limits
    for bag_ns, _, value in rows:
        if np.isfinite(value):      # the node rejects non-finite commands, clamps the rest
            out[grid.tick_after(bag_ns):] = min(max(value, lo), hi)
    return out, f'{len(rows)} commands recorded'


class _Grid:
    """Map stamps and bag times of a recording onto the grid of the reference topic."""

    def __init__(self, t0: int, period_ns: int, n: int, ref: np.ndarray):
        self.t0, self.period_ns, self.n = t0, period_ns, n
        by_bag = np.argsort(ref[:, 0], kind='stable')
        self.ref_bag = ref[by_bag, 0]
        self.ref_stamp = ref[by_bag, 1]

    def index(self, stamp_ns: int) -> int:
        return int(round((stamp_ns - self.t0) / self.period_ns))

    def place_stamped(self, rows: list) -> np.ndarray:
        out = np.full(self.n, np.nan)
        for _bag, stamp, value in rows:
            k = self.index(stamp)
            if 0 <= k < self.n:
                out[k] = value
        return out

    def stamp_at(self, bag_ns: np.ndarray) -> np.ndarray:
        """
        Return the stamp of the last reference sample received before each bag time.

        Exact for offline bags (bag time = stamp); in a live recording the node publishes a
        tick's messages together, so a message received after p_a of tick k and before p_a of
        tick k + 1 belongs to tick k, or to k + 1 if it overtook that p_a.
        """
        j = np.clip(np.searchsorted(self.ref_bag, bag_ns, side='right') - 1, 0, None)
        return self.ref_stamp[j]

    def nearest_stamp(self, bag_ns: np.ndarray) -> np.ndarray:
        """Return the stamp of the reference sample received nearest to each bag time."""
        j = np.clip(np.searchsorted(self.ref_bag, bag_ns), 1, len(self.ref_bag) - 1)
        before = bag_ns - self.ref_bag[j - 1] <= self.ref_bag[j] - bag_ns
        return self.ref_stamp[np.where(before, j - 1, j)]

    def place_unstamped(self, rows: list) -> np.ndarray:
        """
        Place messages without a header on the grid by their order (see the module docstring).

        Message i goes to tick i + c_i, where c_i is the most frequent value of (tick of the
        p_a received nearest to message i) - i over its block of ORDER_WINDOW messages, made
        non-decreasing (a lost message raises c by one from there on; none can lower it).
        """
        if not rows:
            return np.full(self.n, np.nan)
        values = np.array([r[2] for r in rows], dtype=float)
        est = self.nearest_stamp(np.array([r[0] for r in rows], dtype=np.int64)) - self.t0
        offset = est // self.period_ns - np.arange(len(est))
        chunk = np.empty(len(offset), dtype=np.int64)
        for lo in range(0, len(offset), ORDER_WINDOW):
            seen, counts = np.unique(offset[lo:lo + ORDER_WINDOW], return_counts=True)
            chunk[lo:lo + ORDER_WINDOW] = seen[np.argmax(counts)]
        k = np.arange(len(est)) + np.maximum.accumulate(chunk)
        out = np.full(self.n, np.nan)
        ok = (k >= 0) & (k < self.n)
        out[k[ok]] = values[ok]
        return out

    def tick_after(self, bag_ns: int) -> int:
        """
        Return the grid interval that a command received at bag time ``bag_ns`` acts on.

        The node computes tick k + 1, which integrates (t_k, t_k+1] with the commands it holds,
        right after it has published tick k, then waits for t_k+1 (ros/node.py): a command
        received between the samples of t_j and t_j+1 is first used by tick j + 2, on
        (t_j+1, t_j+2].
        """
        stamp = int(self.stamp_at(np.array([bag_ns], dtype=np.int64))[0])
        if bag_ns < self.ref_bag[0]:
            return 0
        return min(self.n - 1, max(0, (stamp - self.t0) // self.period_ns + 1))
