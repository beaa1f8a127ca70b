"""
Command profiles: points (step/linear) and excitation segments played in sequence.

Every profile answers ``at(t)`` (t in s from the start of the run, a float) with ONE scalar
rule; ``profile(times)`` maps ``at`` over an array, so the node's tick-by-tick commands and
the batch path's sampled ones are identical to the bit.

Segments (each with ``start`` and ``duration`` [s], local time ``tau = t - start``):

* ``Sine``: ``offset + amplitude sin(2 pi frequency tau + phase)``.
* ``Chirp``: ``offset + amplitude sin(phi(tau) + phase)``, instantaneous frequency
  ``f(tau) = phi'(tau) / 2 pi`` from ``f0`` to ``f1`` over the duration, linear
  (``f0 + (f1 - f0) tau / T``) or logarithmic (``f0 (f1 / f0)^(tau / T)``), the swept sine
  of Pintelon & Schoukens, *System Identification* (2012), sec. 2.
* ``Multisine``: ``offset + sum_k a_k sin(2 pi f_k tau + phi_k)``, phases uniform in
  [0, 2 pi) from a seeded stream, or Schroeder's (1970) low-crest-factor phases
  ``phi_k = -2 pi sum_{l<k} (k - l) p_l`` with ``p_l = a_l^2 / sum a^2``.
* ``Prbs``: a maximum-length binary sequence (Fibonacci LFSR of ``register_length`` n bits,
  primitive feedback taps, period ``2^n - 1``; initial register from the seed) held for
  ``bit_period`` per bit, mapped to ``levels = (low, high)``.

``Segments`` plays segments in sequence: inside a segment its value, outside every segment
the ``base`` points profile if one is given, else the value of the last segment at its end
(before the first segment: its value at its start). Values are clamped to the input's range
``[low, high]``.

Finite by construction (what reader.py checks, so that a scenario that loads also runs):

* every segment's ``bounds()`` (offset +- the amplitudes' sum) is finite, so the sum the
  value is made of cannot overflow (rounding is monotonic: each partial sum is at most the
  rounded sum of the magnitudes);
* every segment's ``phase_bound()``, an upper bound of the sine's argument over the segment,
  is at most :data:`MAX_PHASE` = 2^52 rad: far from overflow, and the largest argument whose
  float spacing (1 rad at 2^52) still resolves a period.  The phases are computed in an order
  whose every intermediate is at most that bound (``2 pi (f tau)``, not ``(2 pi f) tau``;
  ``tau (f0 + (f1 - f0) tau / 2T)``, not ``tau^2``; a log sweep's ``log f1 - log f0`` and
  ``exp(log f0 + x) - f0`` where ``expm1`` would overflow);
* Schroeder's phases use power shares of the amplitudes scaled by the largest one, so
  amplitudes of 1e200 or 1e-200 do not square to inf or 0;
* on top of the analysis, reader.py evaluates each segment densely (``check_finite``).
"""
from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, field
import math

from hydro_rig_sim.random_streams import named_stream
import numpy as np

#: Documented limits of a scenario file (refused beyond them with a one-line error).
MAX_POINTS = 10_000          # points per profile
MAX_SEGMENTS = 100           # segments per profile
MAX_LINES = 100              # multisine frequencies per segment
MAX_PRBS_BITS = 1_000_000    # PRBS bits per segment (duration / bit_period) and per profile

#: Feedback taps (1-based register stages) of maximum-length Fibonacci LFSRs,
#: from Xilinx XAPP052 (Alfke, 1996), table 3 (XNOR form; the same taps give maximal length
#: with XOR).
LFSR_TAPS = {
    2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4),
    9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 6, 4, 1), 13: (13, 4, 3, 1),
    14: (14, 5, 3, 1), 15: (15, 14), 16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11),
    19: (19, 6, 2, 1), 20: (20, 17), 21: (21, 19), 22: (22, 21), 23: (23, 18),
    24: (24, 23, 22, 17), 25: (25, 22), 26: (26, 6, 2, 1), 27: (27, 5, 2, 1), 28: (28, 25),
    29: (29, 27), 30: (30, 6, 4, 1), 31: (31, 28),
}

_EPS = 1e-9   # tolerance of bit and segment boundaries against tick-time rounding [-]
#: Largest argument of a segment's sine [rad]: the float spacing is 1 rad at 2^52.
MAX_PHASE = 2.0 ** 52
_TWO_PI = 2.0 * math.pi


class _Vectorised:
    """``profile(t)``: ``at`` for a float, or ``at`` mapped over an array (same bits)."""

    def __call__(self, t):
        if np.ndim(t) == 0:
            return self.at(float(t))
        return np.array([self.at(float(x)) for x in np.ravel(t)]).reshape(np.shape(t))


@dataclass(frozen=True)
class Profile(_Vectorised):
    """Points ``(times, values)``: ``step`` holds each value until the next, ``linear`` ramps."""

    times: tuple
    values: tuple
    interpolation: str = 'step'

    def at(self, t: float) -> float:
        times, values = self.times, self.values
        i = bisect_right(times, t) - 1
        if i < 0:
            return values[0]
        if self.interpolation == 'step' or i == len(times) - 1:
            return values[i]
        fraction = (t - times[i]) / (times[i + 1] - times[i])
        return values[i] + fraction * (values[i + 1] - values[i])

    def __call__(self, t):
        """``at`` over an array with numpy (the same operations, the same bits)."""
        if np.ndim(t) == 0:
            return self.at(float(t))
        t = np.asarray(t, dtype=float)
        times = np.asarray(self.times, dtype=float)
        values = np.asarray(self.values, dtype=float)
        i = np.searchsorted(times, t, side='right') - 1          # bisect_right(times, t) - 1
        before = i < 0
        i = np.clip(i, 0, len(times) - 1)
        out = values[i]
        if self.interpolation != 'step' and len(times) > 1:
            inner = (i < len(times) - 1) & ~before
            j = np.minimum(i + 1, len(times) - 1)
            span = np.where(inner, times[j] - times[i], 1.0)
            fraction = (t - times[i]) / span
            out = np.where(inner, values[i] + fraction * (values[j] - values[i]), out)
        return np.where(before, values[0], out)

    def bounds(self) -> tuple:
        return min(self.values), max(self.values)


@dataclass(frozen=True)
class Sine:
    """``offset + amplitude sin(2 pi frequency tau + phase)`` [input unit], frequency in Hz."""

    start: float
    duration: float
    amplitude: float
    frequency: float
    offset: float = 0.0
    phase: float = 0.0
    kind = 'sine'

    def value(self, tau: float) -> float:
        return self.offset + self.amplitude * math.sin(
            _TWO_PI * (self.frequency * tau) + self.phase)

    def bounds(self) -> tuple:
        return self.offset - abs(self.amplitude), self.offset + abs(self.amplitude)

    def phase_bound(self) -> float:
        """Upper bound of |argument of sin| over the segment [rad] (inf if it overflows)."""
        return _TWO_PI * (self.frequency * self.duration) + abs(self.phase)


@dataclass(frozen=True)
class Chirp:
    """Swept sine from f0 to f1 [Hz] over the duration, ``sweep`` linear or logarithmic."""

    start: float
    duration: float
    amplitude: float
    f0: float
    f1: float
    offset: float = 0.0
    sweep: str = 'linear'
    phase: float = 0.0
    kind = 'chirp'

    def _log_ratio(self) -> float:
        """Return k = ln(f1 / f0) as a difference of logs (the ratio itself may overflow)."""
        return math.log(self.f1) - math.log(self.f0)

    def sweep_phase(self, tau: float) -> float:
        """
        Return phi(tau) [rad], r = tau / T.

        Linear ``2 pi tau (f0 + (f1 - f0) r / 2)``, logarithmic ``2 pi T f0 (e^(kr) - 1) / k``.
        """
        r = tau / self.duration
        if self.sweep == 'linear':
            return _TWO_PI * (tau * (self.f0 + 0.5 * (self.f1 - self.f0) * r))
        k = self._log_ratio()
        x = k * r
        if x < 700.0:                    # expm1 is exact near 0 and finite up to ~709.78
            growth = self.f0 * math.expm1(x)
        else:                            # f0 e^x = f(tau) <= f1: finite although e^x is not
            growth = math.exp(math.log(self.f0) + x) - self.f0
        return _TWO_PI * (self.duration * (growth / k))

    def value(self, tau: float) -> float:
        return self.offset + self.amplitude * math.sin(self.sweep_phase(tau) + self.phase)

    def bounds(self) -> tuple:
        return self.offset - abs(self.amplitude), self.offset + abs(self.amplitude)

    def phase_bound(self) -> float:
        """Upper bound of |argument of sin| over the segment [rad] (inf if it overflows)."""
        if self.sweep == 'linear':
            reach = self.duration * max(self.f0, self.f1)
        else:
            reach = self.duration * (abs(self.f1 - self.f0) / abs(self._log_ratio()))
        return _TWO_PI * reach + abs(self.phase)


def schroeder_phases(amplitudes) -> tuple:
    """
    Schroeder (1970) phases ``phi_k = -2 pi sum_{l<k} (k - l) p_l``, p = power shares.

    The amplitudes are scaled by the largest magnitude first, so that their squares neither
    overflow (1e200) nor underflow to 0 (1e-200): the shares are the same numbers.
    """
    a = np.abs(np.asarray(amplitudes, dtype=float))
    peak = a.max() if a.size else 0.0
    power = (a / peak) ** 2 if peak > 0 else np.ones_like(a)
    shares = power / power.sum()
    return tuple(float(-2.0 * math.pi * sum((k - j) * shares[j] for j in range(k)))
                 for k in range(len(shares)))


@dataclass(frozen=True)
class Multisine:
    """Sum of sines at ``frequencies`` [Hz] with ``amplitudes``; random or Schroeder phases."""

    start: float
    duration: float
    frequencies: tuple
    amplitudes: tuple
    offset: float = 0.0
    seed: int = 0
    phases: str = 'random'
    phase_values: tuple = field(init=False, repr=False)
    kind = 'multisine'

    def __post_init__(self):
        if self.phases == 'schroeder':
            values = schroeder_phases(self.amplitudes)
        else:
            rng = named_stream(int(self.seed), 'multisine')
            values = tuple(float(p) for p in rng.uniform(0.0, 2.0 * math.pi,
                                                         len(self.frequencies)))
        object.__setattr__(self, 'phase_values', values)

    def value(self, tau: float) -> float:
        total = self.offset
        for f, a, p in zip(self.frequencies, self.amplitudes, self.phase_values):
            total += a * math.sin(_TWO_PI * (f * tau) + p)
        return total

    def bounds(self) -> tuple:
        reach = sum(abs(a) for a in self.amplitudes)
        return self.offset - reach, self.offset + reach

    def phase_bound(self) -> float:
        """Upper bound of |argument of sin| over the segment [rad] (inf if it overflows)."""
        return (_TWO_PI * (max(self.frequencies) * self.duration)
                + max(abs(p) for p in self.phase_values))


def lfsr_bits(register_length: int, count: int, seed: int = 0) -> bytes:
    """``count`` output bits (0/1) of the maximum-length Fibonacci LFSR of n stages."""
    n = int(register_length)
    taps = LFSR_TAPS[n]
    period = (1 << n) - 1
    state = 1 + int(named_stream(int(seed), 'prbs').integers(0, period))   # never all zeros
    shifts = [n - t for t in taps]
    out = bytearray(count)
    for i in range(count):
        out[i] = state & 1
        feedback = 0
        for s in shifts:
            feedback ^= state >> s
        state = (state >> 1) | ((feedback & 1) << (n - 1))
    return bytes(out)


@dataclass(frozen=True)
class Prbs:
    """Maximum-length PRBS: bit b_k held over [k, k+1) bit periods, 0 -> low, 1 -> high."""

    start: float
    duration: float
    levels: tuple
    bit_period: float
    register_length: int
    seed: int = 0
    bits: bytes = field(init=False, repr=False)
    kind = 'prbs'

    def __post_init__(self):
        count = max(1, math.ceil(self.duration / self.bit_period - _EPS))
        count = min(count, (1 << int(self.register_length)) - 1)
        object.__setattr__(self, 'bits', lfsr_bits(self.register_length, count, self.seed))

    def value(self, tau: float) -> float:
        k = math.floor(tau / self.bit_period + _EPS) % ((1 << self.register_length) - 1)
        k = min(max(k, 0), len(self.bits) - 1)
        return self.levels[1] if self.bits[k] else self.levels[0]

    def bounds(self) -> tuple:
        return min(self.levels), max(self.levels)

    def phase_bound(self) -> float:
        """No sine: 0 (the bit index is bounded by the bit count, reader.py)."""
        return 0.0


#: Points at which check_finite evaluates a segment (its ends included).
CHECK_POINTS = 129


def check_finite(segment) -> str | None:
    """
    Evaluate ``segment.value`` at CHECK_POINTS points over [0, duration] (ends included).

    Return None if every value is finite, else why not (the first failing local time).
    This is the dense check on top of the bounds of the module docstring.
    """
    last = CHECK_POINTS - 1
    for i in range(CHECK_POINTS):
        tau = segment.duration * (i / last)
        try:
            v = segment.value(tau)
        except (ArithmeticError, ValueError) as exc:
            return f'evaluation fails at tau={tau:.6g} s ({type(exc).__name__}: {exc})'
        if not math.isfinite(v):
            return f'evaluates to {v!r} at tau={tau:.6g} s'
    return None


SEGMENT_TYPES = {cls.kind: cls for cls in (Sine, Chirp, Multisine, Prbs)}


@dataclass(frozen=True)
class Segments(_Vectorised):
    """Segments in sequence over an optional points ``base``, clamped to ``[low, high]``."""

    segments: tuple
    base: Profile | None = None
    low: float = -math.inf
    high: float = math.inf
    starts: tuple = field(init=False, repr=False)
    ends: tuple = field(init=False, repr=False)

    def __post_init__(self):
        starts = tuple(float(s.start) for s in self.segments)
        ends = tuple(float(s.start + s.duration) for s in self.segments)
        if not starts:
            raise ValueError('segments: at least one segment is needed')
        if any(b < a for a, b in zip(ends, starts[1:])):
            raise ValueError('segments: must be in sequence (each starts at or after the '
                             'previous one ends)')
        object.__setattr__(self, 'starts', starts)
        object.__setattr__(self, 'ends', ends)

    def at(self, t: float) -> float:
        i = bisect_right(self.starts, t) - 1
        if i >= 0 and t < self.ends[i]:
            value = self.segments[i].value(t - self.starts[i])
        elif self.base is not None:
            value = self.base.at(t)
        elif i < 0:
            value = self.segments[0].value(0.0)
        else:
            segment = self.segments[i]
            value = segment.value(segment.duration)
        return min(max(value, self.low), self.high)

    def bounds(self) -> tuple:
        parts = [s.bounds() for s in self.segments]
        if self.base is not None:
            parts.append(self.base.bounds())
        return (max(min(p[0] for p in parts), self.low),
                min(max(p[1] for p in parts), self.high))
