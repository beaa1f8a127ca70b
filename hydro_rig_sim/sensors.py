"""Sample-by-sample emulation of the rig's pressure and flow sensors.

Plain numpy, no ROS.  SI units throughout: pressures in Pa *gauge* (the ROS
edge adds the ambient pressure), flows in m^3/s, times in s, frequencies in Hz.

Signal chain (per sensor, per tick, tick period ``dt = 1 / tick_rate_hz``)
--------------------------------------------------------------------------
1. **Low-pass filter** (sensing element + transmitter electronics), first
   order with the -3 dB corner ``bandwidth_hz = f_c``, discretised exactly for
   an input held constant over the tick that ends at the current sample::

       y += (1 - exp(-2*pi*f_c*dt)) * (u - y)

   It runs on EVERY tick, also on ticks whose sample is not due, so decimation
   does not change the dynamics.  On the first tick after construction or
   :meth:`SensorBank.reset` the state is set to the input (no start-up
   transient).  ``bandwidth_hz = math.inf`` switches the filter off
   (``y = u``); 0 is rejected because it would freeze the output forever.
2. Only when the sample is due (``tick_index % decimation == 0``):

   a. **bias + Gaussian noise**: ``v = y + bias + noise_sigma * N(0, 1)``.
      The standard normal draw happens only on due ticks, one draw per sample,
      also when ``noise_sigma == 0`` (so the stream position does not depend
      on the sigma value and a live sigma change only rescales the noise);
   b. **saturation** to ``[range_min, range_max]`` (the transmitter's output /
      ADC input range; infinite limits = off);
   c. **quantization** to the nearest multiple of ``quantization`` (the ADC
      step, ties to even; 0 = off).  Multiples are referenced to 0 so that a
      zero reading is exact.  If the nearest multiple falls outside the range
      (a range end that is not itself a multiple), the nearest in-range
      multiple is returned instead, so the output always lies in the range.

   Noise comes before saturation and quantization, as in a real transmitter
   feeding an ADC: the noise is part of the analogue signal, the ADC clips
   and digitises whatever arrives.  Consequently a sensor driven well beyond
   its range reads the limit code with no noise on it, and the noise is
   quantised together with the signal.
3. On ticks that are not due the sensor returns ``None``.

Errors: invalid parameters raise :class:`hydro_rig_sim.errors.ParameterError`
(a ``ValueError``) with a one-line message that starts with the field name,
e.g. ``"noise_sigma: must be >= 0 and finite (got nan)"``.  A non-finite truth
input raises a plain ``ValueError``: the model must never produce one, so it
is a bug to be seen, not a user error.

Reproducibility: every sensor owns a ``numpy.random.Generator`` (PCG64)
seeded from ``numpy.random.SeedSequence(seed, spawn_key=<sha256 of the sensor
name>)``.  A sensor's noise stream therefore depends only on the bank seed
and its own name: adding, removing, reordering or re-parameterising other
sensors does not change it.  :meth:`SensorBank.reset` recreates the
generators, so the same seed gives the same sequence again.

Default sensors (:func:`default_sensor_parameters`)
---------------------------------------------------
Pressure sensors ``p_a``, ``p_b``, ``p_prv`` (identical industrial
piezo-resistive pressure transmitters, compound range):

=================  =====================  ====================================
field              value                  reasoning
=================  =====================  ====================================
range_min          -1.0e5 Pa (-1 bar g)   cavitation floor (absolute vacuum)
                                          stays on scale
range_max          6.0e6 Pa (60 bar g)    supply ~11 bar, post-impact peaks
                                          up to ~40 bar: headroom x1.5
noise_sigma        15 250 Pa (0.1525 bar) 0.25 % of the 61 bar span, the
                                          typical total accuracy, used as
                                          1-sigma random error (conservative)
bias               0 Pa                   accuracy is taken as random; set a
                                          bias to emulate one unit's offset
quantization       93.08 Pa               16-bit ADC over the span:
                                          61 bar / 2**16
bandwidth_hz       233.1 Hz               1.5 ms 10-90 % rise time, first
                                          order: tau = t_r / ln 9 = 0.683 ms,
                                          f_c = 1 / (2 pi tau)
decimation         1                      one sample per tick
=================  =====================  ====================================

Flow sensors ``q_a``, ``q_b`` (gear / positive-displacement flow meter with
direction detection and analogue output, 0..60 l/min each way):

=================  =====================  ====================================
field              value                  reasoning
=================  =====================  ====================================
range_min          -1.0e-3 m^3/s          flows reverse after the impact:
                   (-60 l/min)            bidirectional meter
range_max          1.0e-3 m^3/s           piston motion needs ~17 l/min
                   (+60 l/min)            (B_A * ~0.22 m/s), transients more
noise_sigma        5.0e-6 m^3/s           0.5 % of the 60 l/min upper limit
                   (0.3 l/min)            (gear meters 0.3 %, turbines ~1 %
                                          of reading), as 1-sigma
bias               0 m^3/s                as for pressure
quantization       3.052e-8 m^3/s         16-bit ADC over the 120 l/min span:
                                          2e-3 / 2**16
bandwidth_hz       50 Hz                  the pulse-to-analogue conversion
                                          (~1 cm^3/pulse, 1 kHz at 60 l/min)
                                          limits the response: tau 3.2 ms,
                                          10-90 % rise ~7 ms
decimation         1                      one sample per tick
=================  =====================  ====================================
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import numbers
import operator
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .errors import ParameterError

__all__ = [
    "SensorParameters",
    "SensorBank",
    "default_sensor_parameters",
    "PRESSURE_RISE_TIME_S",
    "PRESSURE_BANDWIDTH_HZ",
    "FLOW_BANDWIDTH_HZ",
    "SENSOR_NAMES",
]

#: Names of the rig's sensors, in the contract's order.
SENSOR_NAMES = ("p_a", "p_b", "p_prv", "q_a", "q_b")

#: 10-90 % rise time of the default pressure transmitter, s.
PRESSURE_RISE_TIME_S = 1.5e-3
#: -3 dB corner of a first-order lag with that rise time, Hz (about 233.1).
PRESSURE_BANDWIDTH_HZ = math.log(9.0) / (2.0 * math.pi * PRESSURE_RISE_TIME_S)
#: -3 dB corner of the default flow meter, Hz.
FLOW_BANDWIDTH_HZ = 50.0

_ADC_BITS = 16
_SIGNAL_UNIT = "signal unit (Pa gauge for pressure, m^3/s for flow)"


def _meta(unit: str, description: str) -> dict[str, str]:
    return {"unit": unit, "description": description}


def _fmt(value: Any) -> str:
    return repr(value)


@dataclass(frozen=True)
class SensorParameters:
    """Parameters of one emulated sensor (SI units, see the module docstring).

    All fields default to an ideal sensor: every tick, no noise, no bias, no
    quantization, no saturation, no filter.  Construction validates (an
    invalid instance cannot exist); :meth:`validate` is also public.
    """

    decimation: int = field(
        default=1,
        metadata=_meta("ticks", "a sample is output when tick_index % decimation == 0; "
                                "integer >= 1"))
    noise_sigma: float = field(
        default=0.0,
        metadata=_meta(_SIGNAL_UNIT, "standard deviation of the additive white Gaussian "
                                     "noise; >= 0"))
    bias: float = field(
        default=0.0,
        metadata=_meta(_SIGNAL_UNIT, "constant offset added to every sample"))
    quantization: float = field(
        default=0.0,
        metadata=_meta(_SIGNAL_UNIT, "ADC step; output is rounded to the nearest multiple "
                                     "(0 = off); >= 0"))
    range_min: float = field(
        default=-math.inf,
        metadata=_meta(_SIGNAL_UNIT, "lower saturation limit (-inf = none)"))
    range_max: float = field(
        default=math.inf,
        metadata=_meta(_SIGNAL_UNIT, "upper saturation limit (inf = none); > range_min"))
    bandwidth_hz: float = field(
        default=math.inf,
        metadata=_meta("Hz", "-3 dB corner of the first-order low-pass (inf = no filter); "
                             "> 0"))

    def __post_init__(self) -> None:
        # Coerce real numbers to the declared types first, so that stored
        # values are plain int / float whatever the caller passed.
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "decimation":
                if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                    if isinstance(value, numbers.Real) and not isinstance(value, bool) \
                            and math.isfinite(float(value)) and float(value).is_integer():
                        value = int(value)
                    else:
                        raise ParameterError(
                            f"decimation: must be an integer >= 1 (got {value!r})")
                object.__setattr__(self, f.name, int(value))
            else:
                if isinstance(value, bool) or not isinstance(value, numbers.Real):
                    raise ParameterError(f"{f.name}: must be a real number (got {value!r})")
                object.__setattr__(self, f.name, float(value))
        self.validate()

    def validate(self) -> SensorParameters:
        """Check all fields; raise ``ParameterError("<field>: ...")`` (a ValueError) on the first bad one.

        Returns ``self`` so that it can be chained.
        """
        if self.decimation < 1:
            raise ParameterError(f"decimation: must be an integer >= 1 (got {self.decimation!r})")
        if not (math.isfinite(self.noise_sigma) and self.noise_sigma >= 0.0):
            raise ParameterError(
                f"noise_sigma: must be >= 0 and finite (got {_fmt(self.noise_sigma)})")
        if not math.isfinite(self.bias):
            raise ParameterError(f"bias: must be finite (got {_fmt(self.bias)})")
        if not (math.isfinite(self.quantization) and self.quantization >= 0.0):
            raise ParameterError(
                f"quantization: must be >= 0 and finite, 0 = off (got {_fmt(self.quantization)})")
        if math.isnan(self.range_min) or self.range_min == math.inf:
            raise ParameterError(
                f"range_min: must be finite or -inf (got {_fmt(self.range_min)})")
        if math.isnan(self.range_max) or self.range_max == -math.inf:
            raise ParameterError(
                f"range_max: must be finite or inf (got {_fmt(self.range_max)})")
        if not self.range_max > self.range_min:
            raise ParameterError(
                f"range_max: must be > range_min={_fmt(self.range_min)} "
                f"(got {_fmt(self.range_max)})")
        if math.isnan(self.bandwidth_hz) or not self.bandwidth_hz > 0.0:
            raise ParameterError(
                f"bandwidth_hz: must be > 0, inf = no filter (got {_fmt(self.bandwidth_hz)})")
        q = self.quantization
        if q > 0.0 and math.isfinite(self.range_min) and math.isfinite(self.range_max):
            top = math.floor(self.range_max / q) * q
            if top < self.range_min - 1e-9 * q:
                raise ParameterError(
                    f"quantization: no multiple of the step {_fmt(q)} lies within "
                    f"[range_min, range_max] = [{_fmt(self.range_min)}, {_fmt(self.range_max)}]")
        return self

    # ----------------------------------------------------------- conveniences
    def replace(self, **changes: Any) -> SensorParameters:
        """Return a validated copy with ``changes`` applied (unknown keys / bad values: ParameterError)."""
        _check_keys(changes)
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any],
                     base: SensorParameters | None = None) -> SensorParameters:
        """Build from a ``{field: value}`` mapping (e.g. parsed YAML / ROS parameters).

        Unknown keys raise ``ParameterError`` (a ValueError) naming them and listing the valid
        ones.  Missing keys are taken from ``base`` or, without a base, from
        the field defaults (ideal sensor).
        """
        if not isinstance(mapping, Mapping):
            raise ParameterError(f"sensor parameters: expected a mapping (got {type(mapping).__name__})")
        _check_keys(mapping)
        start = base if base is not None else cls()
        return dataclasses.replace(start, **dict(mapping))

    def as_dict(self) -> dict[str, float | int]:
        """``{field: value}`` in declaration order."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def describe(cls) -> list[tuple[str, str, str]]:
        """``[(field, unit, description), ...]`` in declaration order."""
        return [(f.name, f.metadata["unit"], f.metadata["description"])
                for f in dataclasses.fields(cls)]

    @property
    def tau_s(self) -> float:
        """Time constant of the low-pass, s (0 when the filter is off)."""
        return 1.0 / (2.0 * math.pi * self.bandwidth_hz)


_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(SensorParameters))


def _check_keys(keys: Mapping[str, Any]) -> None:
    unknown = [k for k in keys if k not in _FIELD_NAMES]
    if unknown:
        raise ParameterError(
            f"{unknown[0]}: unknown sensor parameter (valid: {', '.join(_FIELD_NAMES)})")


def _adc_step(lo: float, hi: float, bits: int = _ADC_BITS) -> float:
    return (hi - lo) / float(2 ** bits)


def default_sensor_parameters() -> dict[str, SensorParameters]:
    """The rig's five sensors with the defaults tabulated in the module docstring."""
    p_lo, p_hi = -1.0e5, 60.0e5
    pressure = SensorParameters(
        decimation=1,
        noise_sigma=0.0025 * (p_hi - p_lo),
        bias=0.0,
        quantization=_adc_step(p_lo, p_hi),
        range_min=p_lo,
        range_max=p_hi,
        bandwidth_hz=PRESSURE_BANDWIDTH_HZ,
    )
    q_lo, q_hi = -1.0e-3, 1.0e-3
    flow = SensorParameters(
        decimation=1,
        noise_sigma=0.005 * q_hi,
        bias=0.0,
        quantization=_adc_step(q_lo, q_hi),
        range_min=q_lo,
        range_max=q_hi,
        bandwidth_hz=FLOW_BANDWIDTH_HZ,
    )
    return {"p_a": pressure, "p_b": pressure, "p_prv": pressure, "q_a": flow, "q_b": flow}


def _name_spawn_key(name: str) -> tuple[int, ...]:
    digest = hashlib.sha256(name.encode("utf-8")).digest()
    return tuple(int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4))


def _saturate_quantize(v: float, p: SensorParameters) -> float:
    lo, hi = p.range_min, p.range_max
    if v < lo:
        v = lo
    elif v > hi:
        v = hi
    q = p.quantization
    if q > 0.0:
        x = v / q
        if abs(x) < 2.0 ** 52:  # above that the step is below float resolution
            k = round(x)
            out = k * q
            tol = 1e-9 * q
            if out > hi:
                out = hi if out - hi <= tol else (k - 1) * q
            elif out < lo:
                out = lo if lo - out <= tol else (k + 1) * q
            v = out
    return v


class _Channel:
    __slots__ = ("name", "params", "alpha", "y", "rng", "spawn_key")

    def __init__(self, name: str, params: SensorParameters, spawn_key: tuple[int, ...]):
        self.name = name
        self.params = params
        self.alpha = 1.0
        self.y = None
        self.rng = None
        self.spawn_key = spawn_key


class SensorBank:
    """A set of named sensors sharing one tick rate and one seed.

    ``sample(tick_index, truth)`` must be called once per tick, in order
    (every call advances the filters by one tick period); ``tick_index``
    is used for the decimation phase only.
    """

    def __init__(self, params_by_name: Mapping[str, SensorParameters],
                 tick_rate_hz: float, seed: int):
        if isinstance(tick_rate_hz, bool) or not isinstance(tick_rate_hz, numbers.Real) \
                or not (math.isfinite(float(tick_rate_hz)) and float(tick_rate_hz) > 0.0):
            raise ParameterError(f"tick_rate_hz: must be > 0 and finite (got {tick_rate_hz!r})")
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or int(seed) < 0:
            raise ParameterError(f"seed: must be an integer >= 0 (got {seed!r})")
        if not isinstance(params_by_name, Mapping):
            raise ParameterError(
                f"params_by_name: expected a mapping name -> SensorParameters "
                f"(got {type(params_by_name).__name__})")
        self._tick_rate_hz = float(tick_rate_hz)
        self._dt = 1.0 / self._tick_rate_hz
        self._seed = int(seed)
        self._channels: dict[str, _Channel] = {}
        for name, params in params_by_name.items():
            if not isinstance(name, str) or not name:
                raise ParameterError(f"sensor name: must be a non-empty string (got {name!r})")
            self._check_params(name, params)
            ch = _Channel(name, params, _name_spawn_key(name))
            ch.alpha = self._alpha(params)
            self._channels[name] = ch
        self.reset()

    # ------------------------------------------------------------ properties
    @property
    def tick_rate_hz(self) -> float:
        return self._tick_rate_hz

    @property
    def seed(self) -> int:
        return self._seed

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._channels)

    @property
    def parameters(self) -> dict[str, SensorParameters]:
        """Current parameters (a copy of the mapping; the values are immutable)."""
        return {n: ch.params for n, ch in self._channels.items()}

    def variance(self, name: str) -> float:
        """Noise variance ``noise_sigma**2`` of sensor ``name`` (signal unit squared)."""
        return self._channel(name).params.noise_sigma ** 2

    def filter_state(self, name: str) -> float | None:
        """Current low-pass output of ``name`` before bias/noise/ADC (None before the first tick)."""
        return self._channel(name).y

    # --------------------------------------------------------------- control
    def set_parameters(self, name: str, params: SensorParameters) -> None:
        """Replace the parameters of ``name`` live; filter state and noise stream continue."""
        ch = self._channel(name)
        self._check_params(name, params)
        ch.params = params
        ch.alpha = self._alpha(params)

    def reset(self) -> None:
        """Back to the state right after construction: filters uninitialised,
        noise generators re-seeded.  The current parameters are kept."""
        for ch in self._channels.values():
            ch.y = None
            ch.rng = np.random.Generator(
                np.random.PCG64(np.random.SeedSequence(self._seed, spawn_key=ch.spawn_key)))

    # -------------------------------------------------------------- sampling
    def sample(self, tick_index: int, truth: Mapping[str, float]) -> dict[str, float | None]:
        """Advance every sensor by one tick with input ``truth[name]``.

        Returns ``{name: reading or None}`` (None = sample not due this tick).
        Extra keys in ``truth`` are ignored; a missing sensor raises KeyError,
        a non-finite value raises ValueError (checked on every tick).
        """
        try:
            k = operator.index(tick_index)
        except TypeError:
            raise ValueError(f"tick_index: must be an integer (got {tick_index!r})") from None
        # Validate all inputs before touching any state.
        inputs = []
        for name, ch in self._channels.items():
            try:
                raw = truth[name]
            except KeyError:
                raise KeyError(f"truth has no value for sensor {name!r}") from None
            try:
                u = float(raw)
            except (TypeError, ValueError):
                raise ValueError(
                    f"truth[{name!r}]: must be a real number (got {raw!r})") from None
            if not math.isfinite(u):
                raise ValueError(
                    f"truth[{name!r}]: non-finite input {u!r} at tick {k}")
            inputs.append((ch, u))
        out: dict[str, float | None] = {}
        for ch, u in inputs:
            if ch.y is None or ch.alpha == 1.0:
                ch.y = u  # first tick, or filter off / fully settled within a tick
            else:
                ch.y += ch.alpha * (u - ch.y)
            p = ch.params
            if k % p.decimation:
                out[ch.name] = None
                continue
            v = ch.y + p.bias + p.noise_sigma * float(ch.rng.standard_normal())
            out[ch.name] = _saturate_quantize(v, p)
        return out

    # --------------------------------------------------------------- helpers
    def _channel(self, name: str) -> _Channel:
        try:
            return self._channels[name]
        except KeyError:
            raise KeyError(
                f"unknown sensor {name!r} (known: {', '.join(self._channels) or 'none'})") from None

    @staticmethod
    def _check_params(name: str, params: Any) -> None:
        if not isinstance(params, SensorParameters):
            raise TypeError(
                f"{name}: expected SensorParameters (got {type(params).__name__})")

    def _alpha(self, params: SensorParameters) -> float:
        # 1 - exp(-2 pi f dt), accurate for small arguments; inf -> 1 (off).
        return -math.expm1(-2.0 * math.pi * params.bandwidth_hz * self._dt)
