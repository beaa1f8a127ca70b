"""
Fault definitions: schema, validation (one-line errors) and the activation schedule.

A fault is ``{id, target, kind, start, duration (omitted = open-ended), profile, magnitude}``
plus ``ramp_time`` (profile incipient), ``period`` and ``duty`` (profile intermittent),
``probability`` (kind spikes) and ``chamber`` (kind external_leakage). Kinds, targets and the
unit of ``magnitude`` are tabulated in ``KINDS``; README "Faults" has the same table.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import re

from hydro_rig_sim.constants import SENSOR_NAMES
from hydro_rig_sim.errors import refuse_unknown, ScenarioError

#: Documented limit of the number of faults in one scenario.
MAX_FAULTS = 64
#: Largest sensor delay [s] (the delay line keeps this much history).
MAX_DELAY_S = 10.0
#: Largest leakage coefficient [m^3/(s Pa)]: 1e-9 passes 66 l/min at 11 bar, more than the
#: rig's supply can give.
MAX_LEAKAGE = 1e-9

PLANT = 'plant'
PROFILES = ('abrupt', 'incipient', 'intermittent')

#: kind -> (targets, magnitude unit or None if the kind has no magnitude, (low, high), effect).
KINDS = {
    'dropout': (SENSOR_NAMES, None, None, 'no sample while active'),
    'stuck': (SENSOR_NAMES, None, None, 'the last reading before onset repeated'),
    'bias': (SENSOR_NAMES, 'sensor unit (Pa, m^3/s)', (-math.inf, math.inf),
             'reading + magnitude'),
    'drift': (SENSOR_NAMES, 'sensor unit per s', (-math.inf, math.inf),
              'reading + magnitude * time active'),
    'spikes': (SENSOR_NAMES, 'sensor unit', (-math.inf, math.inf),
               'reading +/- magnitude (random sign) with `probability` per sample'),
    'noise': (SENSOR_NAMES, 'sensor unit (sigma)', (0.0, math.inf),
              'reading + magnitude * N(0, 1)'),
    'scale': (SENSOR_NAMES, 'factor', (-math.inf, math.inf), 'reading * magnitude'),
    'delay': (SENSOR_NAMES, 's', (0.0, MAX_DELAY_S),
              'samples published magnitude later, keeping their measurement stamp'),
    'internal_leakage': ((PLANT,), 'm^3/(s Pa)', (0.0, MAX_LEAKAGE),
                         'laminar leak A -> B, Q = magnitude (P_A - P_B)'),
    'external_leakage': ((PLANT,), 'm^3/(s Pa)', (0.0, MAX_LEAKAGE),
                         'laminar leak chamber -> tank, Q = magnitude (P_i - P_t)'),
    'friction': ((PLANT,), 'factor', (0.0, 100.0), 'c4 and c5 multiplied by magnitude'),
    'supply_drop': ((PLANT,), 'fraction', (0.0, 1.0),
                    'PRV outlet limited to magnitude * setpoint'),
    'bdcv_stuck': ((PLANT,), None, None, 'BDCV spool frozen where it is at onset'),
}
SENSOR_KINDS = tuple(k for k, v in KINDS.items() if v[0] == SENSOR_NAMES)
PLANT_KINDS = tuple(k for k, v in KINDS.items() if v[0] == (PLANT,))
#: Kinds whose magnitude is a factor (1 = healthy); an incipient ramp goes from 1.
FACTOR_KINDS = ('scale', 'friction', 'supply_drop')

_ID = re.compile(r'[A-Za-z][A-Za-z0-9_]{0,63}$')
_FIELDS = {'id', 'target', 'kind', 'start', 'duration', 'profile', 'ramp_time', 'period',
           'duty', 'magnitude', 'probability', 'chamber'}
_EPS = 1e-9


@dataclass(frozen=True)
class Fault:
    """One scheduled fault (SI); see the module docstring and ``KINDS``."""

    id: str  # noqa: A003 (the schema's field name)
    target: str
    kind: str
    start: float
    duration: float | None = None      # None: open-ended
    profile: str = 'abrupt'
    magnitude: float | None = None
    ramp_time: float | None = None
    period: float | None = None
    duty: float | None = None
    probability: float | None = None
    chamber: str = 'a'

    def __post_init__(self):
        validate(self)

    @property
    def end(self) -> float:
        return math.inf if self.duration is None else self.start + self.duration

    def active(self, t: float) -> bool:
        """Tell whether the fault acts at time t [s] (intermittent: in its on-phases only)."""
        if not self.start <= t + _EPS * max(1.0, abs(t)) < self.end:
            return False
        if self.profile == 'intermittent':
            phase = (t - self.start) % self.period
            return phase < self.duty * self.period - _EPS or phase > self.period - _EPS
        return True

    def envelope(self, t: float) -> float:
        """Share [0, 1] of the magnitude in force at t (incipient: linear ramp)."""
        if not self.active(t):
            return 0.0
        if self.profile == 'incipient':
            return min(1.0, max(0.0, (t - self.start) / self.ramp_time))
        return 1.0

    def exposure(self, t: float) -> float:
        """Integral of the envelope from start to t [s] (the time a drift has acted)."""
        tau = min(t, self.end) - self.start
        if tau <= 0.0:
            return 0.0
        if self.profile == 'incipient':
            r = self.ramp_time
            return tau * tau / (2.0 * r) if tau < r else tau - 0.5 * r
        if self.profile == 'intermittent':
            on = self.duty * self.period
            cycles, phase = divmod(tau, self.period)
            return cycles * on + min(phase, on)
        return tau

    def current_magnitude(self, t: float) -> float:
        """Return the kind's magnitude in force at t: 0 (1 for factors) while inactive."""
        if self.magnitude is None:
            return 1.0 if self.active(t) else 0.0
        share = self.envelope(t)
        if self.kind in FACTOR_KINDS:
            return 1.0 + (self.magnitude - 1.0) * share
        return self.magnitude * share


def validate(f: Fault) -> None:
    """Raise ScenarioError('faults[<id>].<field>: ...') on the first bad field."""
    where = f'faults[{f.id}]'
    if f.kind not in KINDS:
        raise ScenarioError(f'{where}.kind: must be one of {", ".join(KINDS)} (got {f.kind!r})')
    targets, unit, bounds, _ = KINDS[f.kind]
    if f.target not in targets:
        raise ScenarioError(f'{where}.target: {f.kind} needs one of {", ".join(targets)} '
                            f'(got {f.target!r})')
    if not (math.isfinite(f.start) and f.start >= 0):
        raise ScenarioError(f'{where}.start: must be >= 0 s (got {f.start!r})')
    if f.duration is not None and not (math.isfinite(f.duration) and f.duration > 0):
        raise ScenarioError(f'{where}.duration: must be > 0 s or omitted (got {f.duration!r})')
    if f.profile not in PROFILES:
        raise ScenarioError(f'{where}.profile: must be one of {", ".join(PROFILES)} '
                            f'(got {f.profile!r})')
    _needs(where, 'ramp_time', f.ramp_time, f.profile == 'incipient', (0.0, math.inf))
    _needs(where, 'period', f.period, f.profile == 'intermittent', (0.0, math.inf))
    _needs(where, 'duty', f.duty, f.profile == 'intermittent', (0.0, 1.0))
    if f.profile == 'incipient' and unit is None:
        raise ScenarioError(f'{where}.profile: {f.kind} has no magnitude to ramp; use abrupt '
                            'or intermittent')
    if unit is None:
        if f.magnitude is not None:
            raise ScenarioError(f'{where}.magnitude: {f.kind} takes no magnitude')
    else:
        if f.magnitude is None:
            raise ScenarioError(f'{where}.magnitude: {f.kind} needs a magnitude [{unit}]')
        low, high = bounds
        if not (math.isfinite(f.magnitude) and low <= f.magnitude <= high):
            raise ScenarioError(f'{where}.magnitude: must be finite and within [{low:g}, '
                                f'{high:g}] {unit} (got {f.magnitude!r})')
        if f.kind == 'delay' and not f.magnitude > 0:
            raise ScenarioError(f'{where}.magnitude: a delay must be > 0 s')
    _needs(where, 'probability', f.probability, f.kind == 'spikes', (0.0, 1.0))
    if f.chamber not in ('a', 'b') or (f.chamber != 'a' and f.kind != 'external_leakage'):
        raise ScenarioError(f"{where}.chamber: 'a' or 'b', for external_leakage only "
                            f'(got {f.chamber!r})')


def _needs(where, name, value, wanted, bounds):
    if not wanted:
        if value is not None:
            raise ScenarioError(f'{where}.{name}: not used with this profile/kind')
        return
    low, high = bounds
    if value is None or not (math.isfinite(value) and low < value <= high):
        raise ScenarioError(f'{where}.{name}: must be in ({low:g}, {high:g}] (got {value!r})')


def read_faults(data, where: str = 'faults') -> tuple:
    """Faults from a YAML list of mappings (the scenario's ``faults``), validated."""
    if data is None:
        return ()
    if not isinstance(data, list):
        raise ScenarioError(f'{where}: must be a list of fault mappings')
    if len(data) > MAX_FAULTS:
        raise ScenarioError(f'{where}: {len(data)} faults, more than the limit of {MAX_FAULTS}')
    faults, seen = [], set()
    for i, item in enumerate(data):
        if not isinstance(item, dict):
            raise ScenarioError(f'{where}[{i}]: must be a mapping with id, target, kind, start')
        fid = item.get('id')
        if not isinstance(fid, str) or not _ID.match(fid):
            raise ScenarioError(f'{where}[{i}].id: must be a name of letters, digits and _ '
                                f'starting with a letter, at most 64 long (got {fid!r})')
        if fid in seen:
            raise ScenarioError(f'{where}[{i}].id: {fid!r} is used twice')
        seen.add(fid)
        refuse_unknown(item, _FIELDS, f'faults[{fid}]', ScenarioError)
        for name in ('target', 'kind', 'start'):
            if name not in item:
                raise ScenarioError(f'faults[{fid}].{name}: missing')
        numbers = {k: _number(item[k], f'faults[{fid}].{k}')
                   for k in ('start', 'duration', 'magnitude', 'ramp_time', 'period', 'duty',
                             'probability') if item.get(k) is not None}
        faults.append(Fault(id=fid, target=str(item['target']), kind=str(item['kind']),
                            profile=str(item.get('profile', 'abrupt')),
                            chamber=str(item.get('chamber', 'a')), **numbers))
    return tuple(faults)


def _number(value, where) -> float:
    # PyYAML (YAML 1.1) reads 2.0e5 as the string '2.0e5': numeric strings are numbers here.
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ScenarioError(f'{where}: must be a number (got {value!r})')
    try:
        return float(value)
    except ValueError:
        raise ScenarioError(f'{where}: must be a number (got {value!r})') from None
