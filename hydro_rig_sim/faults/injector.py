"""
FaultInjector: plays a scenario's faults tick by tick (no ROS), with ground-truth labels.

Plant faults are evaluated at the start of each tick (like the commands) and returned as
``PlantFaults`` for the emulator to apply to the model. Sensor faults act at each sample's
instant on the transmitter's output, in the order the scenario lists them, and the result is
saturated to the sensor's range again.

Stacked faults compose to finite values: each fault's output is limited to the float range
(+-inf -> +-1.8e308, ``_limited``), so the next fault works on a finite number and no chain
of finite operations can form inf - inf or inf * 0 (two ``scale`` faults 1e308 and 0 give 0,
two ``noise`` faults of 1e308 a reading at a range end); the final saturation is NaN-safe
(``bounds.saturate``: a NaN reads range_max). Every random draw comes from the fault's
own stream, ``random_streams.named_stream(seed, id, (FAULT_STREAM_KEY,))``: the same seed gives
the same faults to the bit, and adding a fault does not change another's draws.
"""
from __future__ import annotations

from collections import deque
import dataclasses
import sys
from typing import NamedTuple

from hydro_rig_sim.bounds import saturate
from hydro_rig_sim.constants import HARDWARE_ID, OK, WARN
from hydro_rig_sim.errors import ScenarioError
from hydro_rig_sim.faults.schema import Fault, MAX_DELAY_S, MAX_FAULTS, PLANT
from hydro_rig_sim.random_streams import named_stream
from hydro_rig_sim.units import NS_PER_S

#: First spawn-key word of the fault streams (the sensor noise streams use other keys).
FAULT_STREAM_KEY = 0x46415554
#: Labels are published at every change of a level and at this period of simulation time.
LABEL_PERIOD_NS = NS_PER_S
_FLOAT_MAX = sys.float_info.max


def _limited(value):
    """Return ``value`` with +-inf made +-float max (None and finite values unchanged)."""
    if value is None or -_FLOAT_MAX <= value <= _FLOAT_MAX:
        return value
    if value > 0:
        return _FLOAT_MAX
    if value < 0:
        return -_FLOAT_MAX
    return value            # NaN: the final saturation maps it (saturate)


class PlantFaults(NamedTuple):
    """What the plant faults change over one tick (healthy: 0, 0, 0, 1, 1, False)."""

    internal_leakage: float = 0.0    # m^3/(s Pa), A -> B
    external_leakage_a: float = 0.0  # m^3/(s Pa), A -> tank
    external_leakage_b: float = 0.0  # m^3/(s Pa), B -> tank
    friction: float = 1.0            # factor on c4 and c5
    supply: float = 1.0              # factor on the PRV setpoint
    spool_stuck: bool = False


HEALTHY = PlantFaults()


class FaultStatus(NamedTuple):
    id: str  # noqa: A003 (the schema's field name)
    target: str
    kind: str
    active: bool
    magnitude: float   # the kind's magnitude in force (0, or 1 for factors, while inactive)


class _SensorFault:
    __slots__ = ('fault', 'rng', 'held', 'previous', 'history', 'order', 'depth', 'last_out')

    def __init__(self, fault: Fault, seed: int, period: float):
        self.fault = fault
        self.rng = named_stream(seed, fault.id, (FAULT_STREAM_KEY,))
        self.held = None                        # stuck: the value repeated
        self.previous = None                    # stuck: the last reading before onset
        self.depth = int(round(MAX_DELAY_S / period)) + 2 if fault.kind == 'delay' else 0
        self.history = {}                       # delay: tick index -> (value, stamp)
        self.order = deque()                    # delay: the indices in history, oldest first
        self.last_out = -1                      # index of the last sample passed on (delay)


class FaultInjector:
    """The faults of one run: plant state per tick, sensor chains per sample, labels."""

    def __init__(self, faults, seed: int, period_ns: int):
        self.scheduled = tuple(faults)
        self.seed = int(seed)
        self.period_ns = int(period_ns)
        self.period = self.period_ns * 1e-9
        self.reset()

    def reset(self) -> None:
        """
        Go back to the scheduled faults (injected ones dropped), re-seed the streams.

        Delay lines and stuck values are cleared; labels are published again.
        """
        self.faults, self.plant_faults, self.injected, self._sensor = (), (), (), {}
        for f in self.scheduled:
            self._add(f)
        self._last_levels = None
        self._next_label_ns = 0

    def _add(self, fault: Fault) -> None:
        """Play ``fault`` from now on: a plant fault, or a link of its sensor's chain."""
        self.faults += (fault,)
        if fault.target == PLANT:
            self.plant_faults += (fault,)
        else:
            self._sensor.setdefault(fault.target, []).append(
                _SensorFault(fault, self.seed, self.period))

    # -- run-time injection -----------------------------------------------------------------
    def inject(self, fault: Fault) -> None:
        """Add ``fault`` (times absolute, as scheduled ones) to the run; labels due at once."""
        if any(f.id == fault.id for f in self.faults):
            raise ScenarioError(f'faults[{fault.id}].id: {fault.id!r} is used already '
                                '(reset forgets the injected faults)')
        if len(self.faults) >= MAX_FAULTS:
            raise ScenarioError(f'faults: {len(self.faults)} faults in this run, the limit is '
                                f'{MAX_FAULTS} (reset forgets the injected faults)')
        self._add(fault)
        self.injected += (fault.id,)

    def end_injected(self, t: float) -> tuple:
        """
        End every injected fault at t [s]; return their ids.

        One that has begun keeps its label (inactive from t on); one that has not begun is
        removed.  Scheduled faults are left as they are.
        """
        ended, kept, replaced = [], [], {}
        for f in self.faults:
            if f.id not in self.injected or f.end <= t:
                kept.append(f)
                continue
            ended.append(f.id)
            if f.start < t:
                replaced[f.id] = dataclasses.replace(f, duration=t - f.start)
                kept.append(replaced[f.id])
        gone = set(ended) - set(replaced)
        self.faults = tuple(kept)
        self.injected = tuple(i for i in self.injected if i not in gone)
        self.plant_faults = tuple(f for f in self.faults if f.target == PLANT)
        for name, chain in list(self._sensor.items()):
            chain[:] = [sf for sf in chain if sf.fault.id not in gone]
            for sf in chain:
                sf.fault = replaced.get(sf.fault.id, sf.fault)
            if not chain:
                del self._sensor[name]
        return tuple(ended)

    # -- plant ------------------------------------------------------------------------------
    def plant(self, t: float) -> PlantFaults:
        """Combine the plant faults in force over the tick starting at t [s]."""
        if not self.plant_faults:
            return HEALTHY
        leak, ext_a, ext_b, friction, supply, stuck = 0.0, 0.0, 0.0, 1.0, 1.0, False
        for f in self.plant_faults:
            if not f.active(t):
                continue
            m = f.current_magnitude(t)
            if f.kind == 'internal_leakage':
                leak += m
            elif f.kind == 'external_leakage':
                if f.chamber == 'a':
                    ext_a += m
                else:
                    ext_b += m
            elif f.kind == 'friction':
                friction *= m
            elif f.kind == 'supply_drop':
                supply *= m
            elif f.kind == 'bdcv_stuck':
                stuck = True
        return PlantFaults(leak, ext_a, ext_b, friction, supply, stuck)

    # -- sensors ----------------------------------------------------------------------------
    def apply_sensors(self, index: int, stamp_ns: int, readings: dict, ranges: dict):
        """
        Apply the sensor faults to one tick's readings.

        ``readings``: name -> reading or None (not due); ``ranges``: name -> (low, high).
        Returns (readings, stamps) with stamps: name -> measurement stamp [ns] for every
        sensor that has faults (the tick stamp unless a delay holds the sample back).
        """
        if not self._sensor:
            return readings, None
        out = dict(readings)
        stamps = {}
        t = stamp_ns * 1e-9
        for name, chain in self._sensor.items():
            value, stamp, source = readings.get(name), stamp_ns, index
            for sf in chain:
                value, stamp, source = self._apply(sf, t, index, value, stamp, source)
                value = _limited(value)
            if value is not None:
                low, high = ranges[name]
                value = saturate(value, low, high)
            out[name] = value
            stamps[name] = stamp
        return out, stamps

    def _apply(self, sf: _SensorFault, t, index, value, stamp, source):
        f = sf.fault
        kind = f.kind
        if kind == 'delay':
            return self._delay(sf, t, index, value, stamp, source)
        active = f.active(t)
        if kind == 'stuck':
            if not active:
                sf.held = None
                if value is not None:
                    sf.previous = value
                return value, stamp, source
            if sf.held is None:
                sf.held = sf.previous if sf.previous is not None else value
            return (sf.held if value is not None else None), stamp, source
        if value is None or not active:
            return value, stamp, source
        share = f.envelope(t)
        if kind == 'dropout':
            return None, stamp, source
        if kind == 'bias':
            return value + f.magnitude * share, stamp, source
        if kind == 'drift':
            return value + f.magnitude * f.exposure(t), stamp, source
        if kind == 'scale':
            return value * (1.0 + (f.magnitude - 1.0) * share), stamp, source
        if kind == 'noise':
            return value + f.magnitude * share * float(sf.rng.standard_normal()), stamp, source
        # spikes: one uniform draw per active sample; below p/2 up, below p down.
        u = float(sf.rng.random())
        if u < f.probability:
            sign = 1.0 if u < 0.5 * f.probability else -1.0
            return value + sign * f.magnitude * share, stamp, source
        return value, stamp, source

    def _delay(self, sf: _SensorFault, t, index, value, stamp, source):
        if value is not None:
            sf.history[source] = (value, stamp)
            sf.order.append(source)
            if len(sf.order) > sf.depth:
                sf.history.pop(sf.order.popleft(), None)
        f = sf.fault
        if not f.active(t):
            if value is not None:
                sf.last_out = source
            return value, stamp, source
        lag = int(round(f.current_magnitude(t) / self.period))
        wanted = index - lag
        held = sf.history.get(wanted)
        if held is not None and wanted > sf.last_out:
            sf.last_out = wanted
            return held[0], held[1], wanted
        return None, stamp, source

    # -- labels -----------------------------------------------------------------------------
    def status(self, t: float) -> tuple:
        """Per fault at t [s]: (id, target, kind, active, current magnitude)."""
        return tuple(FaultStatus(f.id, f.target, f.kind, f.active(t), f.current_magnitude(t))
                     for f in self.faults)

    def labels_due(self, stamp_ns: int) -> bool:
        """Tell whether labels are due: first call, any level changed, or LABEL_PERIOD_NS on."""
        t = stamp_ns * 1e-9
        levels = tuple(f.active(t) for f in self.faults)
        due = levels != self._last_levels or stamp_ns >= self._next_label_ns
        if due:
            self._last_levels = levels
            self._next_label_ns = (stamp_ns // LABEL_PERIOD_NS + 1) * LABEL_PERIOD_NS
        return due


def label_statuses(statuses) -> tuple:
    """
    Build the ``ground_truth/faults`` DiagnosticArray content as plain data.

    One dict per fault: name (the fault id), level (OK inactive, WARN active), message,
    hardware_id and values ((key, value) strings: target, kind, magnitude).
    """
    return tuple({'name': s.id, 'level': WARN if s.active else OK,
                  'message': 'active' if s.active else 'inactive', 'hardware_id': HARDWARE_ID,
                  'values': (('target', s.target), ('kind', s.kind),
                             ('magnitude', repr(float(s.magnitude))))}
                 for s in statuses)
