"""
Run the sensor chain of sensors.py over a whole run at once (numpy, numba).

The same numbers as ``SensorBank.sample`` tick by tick, to the bit: the same seeded
generator per sensor (a fresh ``SensorBank`` supplies them, so the seed derivation is the
bank's own), one standard normal draw per due sample taken as one array (numpy's
``Generator.standard_normal(n)`` yields the stream of n scalar draws), the same filter
recursion ``y += alpha * (u - y)`` evaluated in the same order, the same saturation and
round-half-even quantisation. test/test_sensor_batch.py compares both.
"""

from __future__ import annotations

from typing import Mapping

from numba import njit
import numpy as np

from .bank import saturate_quantize, SensorBank
from .parameters import SensorParameters


@njit(cache=True)
def _lowpass(u, alpha, out):
    """First-order filter of sensors.py: y_1 = u_1, y_k = y_k-1 + alpha (u_k - y_k-1)."""
    y = u[0]
    out[0] = y
    for k in range(1, u.shape[0]):
        if alpha == 1.0:
            y = u[k]
        else:
            y += alpha * (u[k] - y)
        out[k] = y


@njit(cache=True)
def _saturate_quantize_all(v, lo, hi, q):
    """``bank.saturate_quantize`` on every element (the same function, compiled)."""
    out = np.empty_like(v)
    for i in range(v.shape[0]):
        out[i] = saturate_quantize(v[i], lo, hi, q)
    return out


def sample_run(params_by_name: Mapping[str, SensorParameters], tick_rate_hz: float, seed: int,
               truth: Mapping[str, np.ndarray]) -> dict:
    """
    Compute the readings of every sensor for ticks 1..n of a run.

    ``truth[name]`` holds the sensor's input at ticks 1..n (index 0 = tick 1). Returns
    ``{name: (due, readings)}``: ``due`` the 0-based indices of the ticks whose sample is due
    (tick % decimation == 0), ``readings`` the values there. Raises ValueError on a non-finite
    input, as SensorBank.sample does.
    """
    bank = SensorBank(params_by_name, tick_rate_hz, seed)   # fresh generators, as at start
    out = {}
    for name in bank.names:
        ch = bank.channel(name)          # the bank's own generator and filter constant
        u = np.ascontiguousarray(truth[name], dtype=np.float64)
        if not np.all(np.isfinite(u)):
            k = int(np.flatnonzero(~np.isfinite(u))[0]) + 1
            raise ValueError(f'truth[{name!r}]: non-finite input at tick {k}')
        y = np.empty_like(u)
        if len(u):
            _lowpass(u, float(ch.alpha), y)
        p = ch.params
        ticks = np.arange(1, len(u) + 1)
        due = np.flatnonzero(ticks % p.decimation == 0)
        z = ch.rng.standard_normal(len(due))
        v = y[due] + p.bias + p.noise_sigma * z     # a new contiguous float64 array
        out[name] = (due, _saturate_quantize_all(v, p.range_min, p.range_max, p.quantization))
    return out
