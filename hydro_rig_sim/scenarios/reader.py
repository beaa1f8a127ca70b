"""
Profiles from YAML mappings, validated with one-line errors.

A profile mapping has ``points`` (with ``interpolation``), ``segments``, or both (the points
are then the base that holds outside the segments). Each segment is a mapping with ``type``
(``sine``, ``chirp``, ``multisine``, ``prbs``), ``duration`` [s], an optional ``start`` [s]
(default: where the previous segment ends, 0 for the first) and its type's fields.
Values beyond the input's range are clamped with a warning (collected in ``warnings``);
a segment or point list entirely outside the range is refused.

A segment that loads evaluates finite over its whole span (profiles.py, "Finite by
construction"): its bounds must be finite, its sine's argument at most ``MAX_PHASE``, and a
dense evaluation (``check_finite``) must give finite values; otherwise the scenario is
refused in one line naming the field.
"""
from __future__ import annotations

import math

from hydro_rig_sim.errors import refuse_unknown, ScenarioError
from hydro_rig_sim.scenarios.profiles import (check_finite, LFSR_TAPS, MAX_LINES, MAX_PHASE,
                                              MAX_POINTS, MAX_PRBS_BITS, MAX_SEGMENTS, Profile,
                                              SEGMENT_TYPES, Segments)

_SEGMENT_FIELDS = {
    'sine': ({'amplitude', 'frequency'}, {'offset', 'phase'}),
    'chirp': ({'amplitude', 'f0', 'f1'}, {'offset', 'sweep', 'phase'}),
    'multisine': ({'frequencies', 'amplitudes'}, {'offset', 'seed', 'phases'}),
    'prbs': ({'levels', 'bit_period', 'register_length'}, {'seed'}),
}


def number(value, where) -> float:
    """Return value as a finite float, or raise ScenarioError naming ``where``."""
    if isinstance(value, bool):
        raise ScenarioError(f'{where}: must be a number (got {value!r})')
    try:
        result = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f'{where}: must be a number (got {value!r})') from None
    if not math.isfinite(result):
        raise ScenarioError(f'{where}: must be finite (got {value!r})')
    return result


def integer(value, where, low, high) -> int:
    """Return value as an int in [low, high], or raise ScenarioError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ScenarioError(f'{where}: must be an integer in [{low}, {high}] (got {value!r})')
    return int(value)


def choice(data: dict, key: str, choices: tuple, where: str) -> str:
    """Return ``data[key]`` (default: the first of ``choices``) if it is one of them."""
    value = data.get(key, choices[0])
    if value not in choices:
        raise ScenarioError(f'{where}.{key}: must be {" or ".join(map(repr, choices))} '
                            f'(got {value!r})')
    return value


def read_profile(data, where: str, low: float, high: float, warnings: list):
    """Read a Profile or Segments for one input of range [low, high]; append warnings."""
    if not isinstance(data, dict) or not ({'points', 'segments'} & set(data)):
        raise ScenarioError(f"{where}: must be a mapping with 'points: [[t, value], ...]' "
                            "and/or 'segments: [...]'")
    refuse_unknown(data, {'points', 'interpolation', 'segments'}, where, ScenarioError)
    base = _points(data, where, low, high) if 'points' in data else None
    if 'segments' not in data:
        return base
    segments = _sized_list(data['segments'], f'{where}.segments', 'segment mappings',
                           'segments', MAX_SEGMENTS)
    parsed, end, bits = [], 0.0, 0
    for i, item in enumerate(segments):
        segment = _segment(item, f'{where}.segments[{i}]', end)
        bits += len(getattr(segment, 'bits', b''))
        if bits > MAX_PRBS_BITS:
            raise ScenarioError(f'{where}.segments[{i}]: {bits} PRBS bits in the profile, more '
                                f'than the limit of {MAX_PRBS_BITS}')
        _check_range(segment.bounds(), f'{where}.segments[{i}] ({segment.kind})', low, high,
                     warnings)
        parsed.append(segment)
        end = segment.start + segment.duration
    return Segments(tuple(parsed), base, low, high)


def _sized_list(value, where: str, items: str, noun: str, limit: int) -> list:
    """Return ``value`` if it is a non-empty list of at most ``limit`` items; else refuse it."""
    if not isinstance(value, list) or not value:
        raise ScenarioError(f'{where}: must be a non-empty list of {items}')
    if len(value) > limit:
        raise ScenarioError(f'{where}: {len(value)} {noun}, more than the limit of {limit}')
    return value


def _points(data, where, low, high) -> Profile:
    interpolation = choice(data, 'interpolation', ('step', 'linear'), where)
    points = _sized_list(data['points'], f'{where}.points', '[t, value]', 'points',
                         MAX_POINTS)
    times, values = [], []
    for i, point in enumerate(points):
        if not isinstance(point, (list, tuple)) or len(point) != 2:
            raise ScenarioError(f'{where}.points[{i}]: must be [t, value]')
        t = number(point[0], f'{where}.points[{i}] time')
        value = number(point[1], f'{where}.points[{i}] value')
        if t < 0 or (times and t <= times[-1]):
            raise ScenarioError(f'{where}.points[{i}]: times must be >= 0 and increasing')
        if not low <= value <= high:
            raise ScenarioError(f'{where}.points[{i}]: value {value:g} outside '
                                f'[{low:g}, {high:g}]')
        times.append(t)
        values.append(value)
    return Profile(tuple(times), tuple(values), interpolation)


def _segment(data, where, default_start):
    if not isinstance(data, dict) or data.get('type') not in SEGMENT_TYPES:
        raise ScenarioError(f'{where}: must be a mapping with type one of '
                            f'{", ".join(SEGMENT_TYPES)}')
    kind = data['type']
    required, optional = _SEGMENT_FIELDS[kind]
    missing = required - set(data)
    if missing or 'duration' not in data:
        raise ScenarioError(f'{where}: {kind} needs '
                            f'{", ".join(sorted(missing | {"duration"} - set(data)))}')
    refuse_unknown(data, required | optional | {'type', 'start', 'duration'}, where,
                   ScenarioError)
    start = number(data.get('start', default_start), f'{where}.start')
    duration = number(data['duration'], f'{where}.duration')
    if start < default_start - 1e-12 or start < 0:
        raise ScenarioError(f'{where}.start: must be >= 0 and not before the previous '
                            f'segment ends ({default_start:g} s), got {start:g}')
    if not duration > 0:
        raise ScenarioError(f'{where}.duration: must be > 0 s (got {duration:g})')
    if not math.isfinite(start + duration):
        raise ScenarioError(f'{where}.duration: start + duration must be finite '
                            f'({start:g} + {duration:g} overflows)')
    fields = {k: data[k] for k in required | optional if k in data}
    segment = _BUILDERS[kind](start, duration, fields, where)
    _check_evaluates_finite(segment, where)
    return segment


#: Per kind: (the fields whose size sets the bounds, the fields that set the phase).
_SIZE_FIELDS = {'sine': 'amplitude, offset', 'chirp': 'amplitude, offset',
                'multisine': 'amplitudes, offset', 'prbs': 'levels'}
_PHASE_FIELDS = {'sine': 'frequency', 'chirp': 'f0, f1', 'multisine': 'frequencies'}


def _check_evaluates_finite(segment, where: str) -> None:
    """Refuse a segment whose values could overflow or whose sine argument is unresolvable."""
    kind = segment.kind
    lo, hi = segment.bounds()
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ScenarioError(f'{where}.{_SIZE_FIELDS[kind].split(",")[0]}: {kind} values can '
                            f'reach [{lo:g}, {hi:g}]: {_SIZE_FIELDS[kind]} too large for a '
                            'finite value')
    phase = abs(getattr(segment, 'phase', 0.0))
    if phase > MAX_PHASE:
        raise ScenarioError(f'{where}.phase: must be within +-2^52 rad (got {phase:g})')
    bound = segment.phase_bound()
    if not bound <= MAX_PHASE:
        field = _PHASE_FIELDS[kind]
        first = ('f1' if segment.f1 >= segment.f0 else 'f0') if kind == 'chirp' else field
        raise ScenarioError(f'{where}.{first}: the sine argument reaches '
                            f'{bound:.3g} rad over the {segment.duration:g} s segment, more than '
                            f'2^52 rad (where floats are 1 rad apart): lower {field} or '
                            'the duration')
    reason = check_finite(segment)
    if reason:
        raise ScenarioError(f'{where} ({kind}): {reason}')


def _sine(start, duration, f, where):
    frequency = number(f['frequency'], f'{where}.frequency')
    if not frequency >= 0:
        raise ScenarioError(f'{where}.frequency: must be >= 0 Hz (got {frequency:g})')
    return SEGMENT_TYPES['sine'](start, duration, number(f['amplitude'], f'{where}.amplitude'),
                                 frequency, number(f.get('offset', 0.0), f'{where}.offset'),
                                 number(f.get('phase', 0.0), f'{where}.phase'))


def _chirp(start, duration, f, where):
    f0, f1 = number(f['f0'], f'{where}.f0'), number(f['f1'], f'{where}.f1')
    sweep = choice(f, 'sweep', ('linear', 'logarithmic'), where)
    if f0 < 0 or f1 < 0 or (sweep == 'logarithmic' and (f0 <= 0 or f1 <= 0 or f0 == f1)):
        raise ScenarioError(f'{where}: f0, f1 must be >= 0 Hz (> 0 and different for a '
                            f'logarithmic sweep), got {f0:g}, {f1:g}')
    return SEGMENT_TYPES['chirp'](start, duration, number(f['amplitude'], f'{where}.amplitude'),
                                  f0, f1, number(f.get('offset', 0.0), f'{where}.offset'), sweep,
                                  number(f.get('phase', 0.0), f'{where}.phase'))


def _multisine(start, duration, f, where):
    freqs, amps = f['frequencies'], f['amplitudes']
    if not isinstance(freqs, list) or not isinstance(amps, list) or not freqs \
            or len(freqs) != len(amps):
        raise ScenarioError(f'{where}: frequencies and amplitudes must be non-empty lists of '
                            'the same length')
    if len(freqs) > MAX_LINES:
        raise ScenarioError(f'{where}.frequencies: {len(freqs)} lines, more than the limit of '
                            f'{MAX_LINES}')
    freqs = tuple(number(x, f'{where}.frequencies[{i}]') for i, x in enumerate(freqs))
    amps = tuple(number(x, f'{where}.amplitudes[{i}]') for i, x in enumerate(amps))
    if min(freqs) < 0 or not any(amps):
        raise ScenarioError(f'{where}: frequencies must be >= 0 Hz and some amplitude non-zero')
    phases = choice(f, 'phases', ('random', 'schroeder'), where)
    seed = integer(f.get('seed', 0), f'{where}.seed', 0, 2 ** 63 - 1)
    return SEGMENT_TYPES['multisine'](start, duration, freqs, amps,
                                      number(f.get('offset', 0.0), f'{where}.offset'), seed,
                                      phases)


def _prbs(start, duration, f, where):
    levels = f['levels']
    if not isinstance(levels, list) or len(levels) != 2:
        raise ScenarioError(f'{where}.levels: must be [low, high]')
    levels = tuple(number(x, f'{where}.levels[{i}]') for i, x in enumerate(levels))
    bit_period = number(f['bit_period'], f'{where}.bit_period')
    if not bit_period > 0:
        raise ScenarioError(f'{where}.bit_period: must be > 0 s (got {bit_period:g})')
    if duration / bit_period > MAX_PRBS_BITS:
        raise ScenarioError(f'{where}: duration / bit_period = {duration / bit_period:.4g} bits, '
                            f'more than the limit of {MAX_PRBS_BITS}')
    n = integer(f['register_length'], f'{where}.register_length', min(LFSR_TAPS),
                max(LFSR_TAPS))
    seed = integer(f.get('seed', 0), f'{where}.seed', 0, 2 ** 63 - 1)
    return SEGMENT_TYPES['prbs'](start, duration, levels, bit_period, n, seed)


_BUILDERS = {'sine': _sine, 'chirp': _chirp, 'multisine': _multisine, 'prbs': _prbs}


def _check_range(bounds, where, low, high, warnings):
    lo, hi = bounds
    if hi < low or lo > high:
        raise ScenarioError(f'{where}: every value in [{lo:g}, {hi:g}] is outside the input '
                            f'range [{low:g}, {high:g}]')
    if lo < low or hi > high:
        warnings.append(f'{where}: can reach [{lo:g}, {hi:g}], beyond the input range '
                        f'[{low:g}, {high:g}]: clamped')
