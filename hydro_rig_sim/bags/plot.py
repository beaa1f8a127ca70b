"""
``hydro_rig plot BAG_OR_CSV``: pressures [bar gauge] and flows [l/min] against time.

Loads a bag or a simulate CSV and draws it with hydro_rig_sim.plotting (the paper's layout,
sensors and ground truth overlaid).  A bag's messages are placed at their header stamps
(simulation time for a lockstep or /clock run), not at their bag time, which for a live
recording is the time of reception. The bag holds absolute pressures (FluidPressure, Pa), the plot
shows gauge = absolute - ambient (``--ambient``, else the bag's: rosbag.reading.ambient_pressure,
constants.ATMOSPHERIC_PRESSURE if its custom data does not say, a one-line error if it says
something that is not a number), as the axis label states. From the simulate CSV
(``t,x,v,p_a,p_b,q_a,q_b,p_prv,u_bdcv``, SI, gauge) the columns are plotted as they are.
matplotlib with the Agg backend (no display needed).
"""

from __future__ import annotations

from collections import defaultdict
import csv
from pathlib import Path
from typing import Sequence

from hydro_rig_sim.errors import BagError
from hydro_rig_sim.plotting import KINDS, plot_signals, SIGNALS


def _classify(topic: str) -> tuple[str, str] | None:
    """'/ns/sensors/p_a' -> ('sensors', 'p_a'); None for other topics."""
    parts = topic.strip('/').split('/')
    if len(parts) >= 2 and parts[-2] in KINDS and parts[-1] in SIGNALS:
        return parts[-2], parts[-1]
    return None


def _wanted(topic: str, selection: Sequence[str] | None) -> bool:
    if not selection:
        return True
    return any(topic == s or topic.endswith('/' + s.strip('/')) for s in selection)


def _reception_to_stamp(log_ns, stamp_ns):
    """
    Return ``f(log times) -> stamp times`` for messages that carry no stamp (Float64 flows).

    ``log_ns``/``stamp_ns``: bag time and header stamp of every stamped message (and /clock's
    time).  A message recorded at bag time t is placed at the latest stamp recorded at or
    before t (the tick it came with): in a bag written at the stamps (offline, save_bag) that
    is its own tick; in a receive-time bag the tick whose samples arrived with it.
    """
    import numpy as np

    order = np.argsort(log_ns, kind='stable')
    logs = np.asarray(log_ns, dtype=np.int64)[order]
    latest = np.maximum.accumulate(np.asarray(stamp_ns, dtype=np.int64)[order])

    def place(times):
        idx = np.searchsorted(logs, np.asarray(times, dtype=np.int64), side='right') - 1
        return np.where(idx >= 0, latest[np.maximum(idx, 0)], latest[0])
    return place


def load_bag(path: Path | str, topics: Sequence[str] | None = None,
             ambient: float | None = None) -> tuple[dict, float, str]:
    """
    ``({(kind, signal): (t [s from the first stamp], values SI gauge)}, ambient, t-label)``.

    Stamped messages (FluidPressure) are placed at their header stamps, not at their bag
    time (for a recording: the reception time), so a lockstep run plots on its simulation
    time; flows (std_msgs/Float64, no stamp) at the stamp of the tick they were recorded
    with (see ``_reception_to_stamp``).
    """
    import numpy as np
    from rosbags.rosbag2 import Reader

    from hydro_rig_sim.rosbag.reading import ambient_pressure, bag_directory
    from hydro_rig_sim.rosbag.writer import jazzy_typestore

    from .continuity import CLOCK, HEADER_STAMPED, sample_stamp_ns

    path = bag_directory(path)
    ts = jazzy_typestore()
    series: dict = defaultdict(lambda: ([], [], []))    # stamps, bag times, values
    clock_log, clock_stamp = [], []
    try:
        with Reader(path) as reader:
            amb = ambient_pressure(path) if ambient is None else ambient
            conns = [c for c in reader.connections
                     if _classify(c.topic) and _wanted(c.topic, topics)]
            if not conns:
                have = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
                raise BagError(f'{path}: no pressure/flow topic to plot (topics: {have})')
            timing = [c for c in reader.connections if c.msgtype in HEADER_STAMPED + (CLOCK,)]
            wanted = {c.id for c in conns}
            read = list({c.id: c for c in conns + timing}.values())
            for conn, log_ns, raw in reader.messages(connections=read):
                stamp = sample_stamp_ns(conn.msgtype, raw)
                if stamp is not None:
                    clock_log.append(log_ns)
                    clock_stamp.append(stamp)
                sides = _classify(conn.topic)
                if conn.id not in wanted:
                    continue
                msg = ts.deserialize_cdr(raw, conn.msgtype)
                if conn.msgtype == 'sensor_msgs/msg/FluidPressure':
                    value = msg.fluid_pressure - amb
                else:
                    value = msg.data
                stamps, logs, values = series[sides]
                stamps.append(stamp)
                logs.append(log_ns)
                values.append(value)
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001 - rosbags raises several types for bad bags
        raise BagError(f'{path}: cannot read bag ({err})') from None
    place = _reception_to_stamp(clock_log, clock_stamp) if clock_log else None
    times = {}
    for key, (stamps, logs, _values) in series.items():
        if stamps and stamps[0] is not None:
            times[key] = np.asarray(stamps, dtype=np.int64)
        elif place is not None:
            times[key] = place(logs)
        else:   # no stamped message at all: bag time is all there is
            times[key] = np.asarray(logs, dtype=np.int64)
    start = min(int(t.min()) for t in times.values()) if times else 0
    out = {k: ((times[k] - start) * 1e-9, np.asarray(v[2], dtype=float))
           for k, v in series.items()}
    label = ('time since the first stamp [s]' if clock_log else 'time since bag start [s]')
    return out, amb, label


def load_csv(path: Path | str, topics: Sequence[str] | None = None) -> dict:
    import numpy as np

    try:
        with open(path, newline='') as f:
            rows = list(csv.reader(f))
    except OSError as err:
        raise BagError(f'{path}: cannot read ({err.strerror})') from None
    if not rows or 't' not in rows[0]:
        raise BagError(f'{path}: not a simulate CSV (expected a header t,x,v,p_a,...)')
    header = rows[0]
    try:
        data = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float)
    except ValueError:
        raise BagError(f'{path}: non-numeric value in the CSV') from None
    if data.size == 0:
        raise BagError(f'{path}: no data rows')
    t = data[:, header.index('t')]
    out = {}
    for sig in SIGNALS:
        if sig in header and (not topics or any(s.strip('/').split('/')[-1] == sig
                                                for s in topics)):
            out[('ground_truth', sig)] = (t, data[:, header.index(sig)])
    if not out:
        raise BagError(f'{path}: none of the columns {", ".join(SIGNALS)}')
    return out


def plot_file(path: Path | str, out: Path | str | None = None,
              topics: Sequence[str] | None = None, *, ambient: float | None = None,
              title: str | None = None) -> Path:
    """Plot a bag directory (or its .mcap) or a simulate CSV to a PNG; returns the PNG path."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    is_csv = path.is_file() and path.suffix.lower() == '.csv'
    if is_csv:
        data, amb, tlabel = load_csv(path, topics), None, 'time [s]'
    else:
        data, amb, tlabel = load_bag(path, topics, ambient)
    if out is None:
        out = (path.with_suffix('.png') if is_csv else path.parent / f'{path.name}.png')
    out = Path(out)
    if not out.parent.resolve().is_dir():
        raise BagError(f'{out}: folder does not exist')

    gauge = 'bar gauge' if is_csv else f'bar gauge = absolute − {amb:.0f} Pa'
    plot_signals(out, data, title or f'hydro_rig_sim: {path.name}', gauge, tlabel,
                 '' if is_csv else ' ground truth')
    return out
