"""
Sample-by-sample emulation of the rig's pressure and flow sensors (plain numpy, no ROS).

Signal chain (per sensor, per tick, tick period ``dt = 1 / tick_rate_hz``):

1. Low-pass filter (sensing element and transmitter electronics), first order with the -3 dB
   corner ``bandwidth_hz = f_c``, discretised exactly for an input held over the tick:
   ``y += (1 - exp(-2 pi f_c dt)) (u - y)``. It runs on every tick, also when the sample is not
   due, so decimation does not change the dynamics. The first tick after construction or
   :meth:`SensorBank.reset` sets the state to the input (no start-up transient).
2. Only when the sample is due (``tick_index % decimation == 0``): bias plus Gaussian noise
   ``v = y + bias + noise_sigma N(0, 1)`` (one draw per due sample, also at sigma 0, so a live
   sigma change only rescales the stream); saturation to ``[range_min, range_max]``
   (``bounds.saturate``: NaN-safe, a NaN reads ``range_max``);
   quantization to the nearest multiple of ``quantization`` (ties to even, 0 = off; the nearest
   in-range multiple if a range end is not one). Noise comes before the ADC, as in a
   transmitter feeding an ADC.
3. On ticks that are not due the sensor returns ``None``.

Parameters: :class:`hydro_rig_sim.sensors.parameters.SensorParameters`; the bank also checks the
range limits of each rig sensor's kind (pressure or flow, by name). Errors: bad parameters raise
:class:`hydro_rig_sim.errors.ParameterError` with a one-line message naming the field; a
non-finite truth input raises a plain ``ValueError`` (a bug to be seen, not a user error).

Reproducibility: every sensor owns the stream ``random_streams.named_stream(seed, name)``, which
depends only on the bank seed and its own name; :meth:`SensorBank.reset` recreates the streams.
"""

from __future__ import annotations

import math
import numbers
import operator
from typing import Any, Mapping

from hydro_rig_sim.bounds import saturate
from hydro_rig_sim.errors import ParameterError
from hydro_rig_sim.random_streams import named_stream
from hydro_rig_sim.sensors.parameters import sensor_kind, SensorParameters
from numba.extending import register_jitable


@register_jitable
def saturate_quantize(v: float, lo: float, hi: float, q: float) -> float:
    """
    Saturate to [lo, hi] (``bounds.saturate``), then quantise to a multiple of ``q`` (0: off).

    Round half to even, kept inside the range. The one rule: the bank calls it per sample,
    ``sensors.batch`` compiles this very function (numba) for whole arrays.
    """
    v = saturate(v, lo, hi)
    if q > 0.0:
        x = v / q
        if abs(x) < 2.0 ** 52:  # above that the step is below float resolution
            k = round(x) + 0    # + 0: an integer-valued float -0.0 (numba) becomes 0.0
            out = k * q
            tol = 1e-9 * q
            if out > hi:
                out = hi if out - hi <= tol else (k - 1) * q
            elif out < lo:
                out = lo if lo - out <= tol else (k + 1) * q
            v = out
    return v


class _Channel:
    __slots__ = ('name', 'params', 'alpha', 'y', 'rng')

    def __init__(self, name: str, params: SensorParameters):
        self.name = name
        self.params = params
        self.alpha = 1.0
        self.y = None
        self.rng = None


class SensorBank:
    """
    A set of named sensors sharing one tick rate and one seed.

    ``sample(tick_index, truth)`` must be called once per tick, in order
    (every call advances the filters by one tick period); ``tick_index``
    is used for the decimation phase only.
    """

    def __init__(self, params_by_name: Mapping[str, SensorParameters],
                 tick_rate_hz: float, seed: int):
        if isinstance(tick_rate_hz, bool) or not isinstance(tick_rate_hz, numbers.Real) \
                or not (math.isfinite(float(tick_rate_hz)) and float(tick_rate_hz) > 0.0):
            raise ParameterError(f'tick_rate_hz: must be > 0 and finite (got {tick_rate_hz!r})')
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or int(seed) < 0:
            raise ParameterError(f'seed: must be an integer >= 0 (got {seed!r})')
        if not isinstance(params_by_name, Mapping):
            raise ParameterError(
                f'params_by_name: expected a mapping name -> SensorParameters '
                f'(got {type(params_by_name).__name__})')
        self._tick_rate_hz = float(tick_rate_hz)
        self._dt = 1.0 / self._tick_rate_hz
        self._seed = int(seed)
        self._channels: dict[str, _Channel] = {}
        for name, params in params_by_name.items():
            if not isinstance(name, str) or not name:
                raise ParameterError(f'sensor name: must be a non-empty string (got {name!r})')
            self._check_params(name, params)
            ch = _Channel(name, params)
            ch.alpha = self._alpha(params)
            self._channels[name] = ch
        self.reset()

    # ------------------------------------------------------------ properties
    @property
    def tick_rate_hz(self) -> float:
        """Return the tick rate [Hz]."""
        return self._tick_rate_hz

    @property
    def seed(self) -> int:
        """Return the noise seed."""
        return self._seed

    @property
    def names(self) -> tuple[str, ...]:
        """Return the sensor names in order."""
        return tuple(self._channels)

    @property
    def parameters(self) -> dict[str, SensorParameters]:
        """Return a copy of the current parameters by name (the values are immutable)."""
        return {n: ch.params for n, ch in self._channels.items()}

    def variance(self, name: str) -> float:
        """Return the noise variance ``noise_sigma**2`` of ``name`` (signal unit squared)."""
        return self.channel(name).params.noise_sigma ** 2

    def filter_state(self, name: str) -> float | None:
        """Return the low-pass output of ``name`` before bias, noise, ADC (None before a tick)."""
        return self.channel(name).y

    # --------------------------------------------------------------- control
    def set_parameters(self, name: str, params: SensorParameters) -> None:
        """Replace the parameters of ``name`` live; filter state and noise stream continue."""
        ch = self.channel(name)
        self._check_params(name, params)
        ch.params = params
        ch.alpha = self._alpha(params)

    def reset(self) -> None:
        """
        Go back to the state after construction (filters unset, noise re-seeded).

        The current parameters are kept.
        """
        for ch in self._channels.values():
            ch.y = None
            ch.rng = named_stream(self._seed, ch.name)

    # -------------------------------------------------------------- sampling
    def sample(self, tick_index: int, truth: Mapping[str, float]) -> dict[str, float | None]:
        """
        Advance every sensor by one tick with input ``truth[name]``; return the readings.

        Returns ``{name: reading or None}`` (None = sample not due this tick).
        Extra keys in ``truth`` are ignored; a missing sensor raises KeyError,
        a non-finite value raises ValueError (checked on every tick).
        """
        try:
            k = operator.index(tick_index)
        except TypeError:
            raise ValueError(f'tick_index: must be an integer (got {tick_index!r})') from None
        # Validate all inputs before touching any state.
        inputs = []
        for name, ch in self._channels.items():
            try:
                raw = truth[name]
            except KeyError:
                raise KeyError(f'truth has no value for sensor {name!r}') from None
            try:
                u = float(raw)
            except (TypeError, ValueError):
                raise ValueError(
                    f'truth[{name!r}]: must be a real number (got {raw!r})') from None
            if not math.isfinite(u):
                raise ValueError(
                    f'truth[{name!r}]: non-finite input {u!r} at tick {k}')
            inputs.append((ch, u))
        out: dict[str, float | None] = {}
        for ch, u in inputs:
            if ch.y is None or ch.alpha == 1.0:
                ch.y = u  # first tick, or filter off / fully settled within a tick
            else:
                y = ch.y + ch.alpha * (u - ch.y)
                ch.y = y if math.isfinite(y) else u   # u - y overflowed: follow the input
            p = ch.params
            if k % p.decimation:
                out[ch.name] = None
                continue
            v = ch.y + p.bias + p.noise_sigma * float(ch.rng.standard_normal())
            out[ch.name] = saturate_quantize(v, p.range_min, p.range_max, p.quantization)
        return out

    # --------------------------------------------------------------- helpers
    def channel(self, name: str) -> _Channel:
        """Return sensor ``name``'s channel: params, filter constant alpha, generator rng."""
        try:
            return self._channels[name]
        except KeyError:
            known = ', '.join(self._channels) or 'none'
            raise KeyError(
                f'unknown sensor {name!r} (known: {known})') from None

    @staticmethod
    def _check_params(name: str, params: Any) -> None:
        if not isinstance(params, SensorParameters):
            raise TypeError(
                f'{name}: expected SensorParameters (got {type(params).__name__})')
        try:
            params.validate(sensor_kind(name))
        except ParameterError as exc:
            raise ParameterError(f'{name}.{exc}') from None

    def _alpha(self, params: SensorParameters) -> float:
        # 1 - exp(-2 pi f dt), accurate for small arguments; inf -> 1 (off).
        return -math.expm1(-2.0 * math.pi * params.bandwidth_hz * self._dt)
