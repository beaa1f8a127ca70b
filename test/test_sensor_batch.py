"""
Vectorised sensors (sensors.batch.sample_run) against SensorBank.sample tick by tick, bitwise.

Also the vectorised command profiles of the batch path against Profile.at.
"""

import math

from hydro_rig_sim.scenarios.profiles import Profile
from hydro_rig_sim.sensors import default_sensor_parameters, SensorBank, SensorParameters
from hydro_rig_sim.sensors.batch import sample_run
from hypothesis import assume, given, settings, strategies as st
import numpy as np
import pytest


def _tick_by_tick(params, rate, seed, truth):
    bank = SensorBank(params, rate, seed)
    n = len(next(iter(truth.values())))
    out = {name: [] for name in params}
    for k in range(n):
        readings = bank.sample(k + 1, {name: truth[name][k] for name in params})
        for name, value in readings.items():
            if value is not None:
                out[name].append((k, value))
    return out


def _assert_same(params, rate, seed, truth):
    batch = sample_run(params, rate, seed, truth)
    ticks = _tick_by_tick(params, rate, seed, truth)
    for name in params:
        due, values = batch[name]
        ref_due = np.array([k for k, _ in ticks[name]], dtype=np.int64)
        ref = np.array([v for _, v in ticks[name]], dtype=np.float64)
        assert np.array_equal(due, ref_due), name
        assert values.tobytes() == ref.tobytes(), name       # bit for bit, incl. the sign of 0


def test_default_sensors_on_a_pressure_and_flow_trace():
    rng = np.random.default_rng(1)
    n = 3000
    t = np.arange(n) * 1e-3
    truth = {'p_a': 1e6 + 3e5 * np.sin(2 * np.pi * 52 * t) + rng.normal(0, 1e3, n),
             'p_b': np.where(t > 1.0, -1e5, 4.5e5),          # floor of the range
             'p_prv': np.full(n, 7e6),                       # saturated high
             'q_a': 1e-6 * np.sin(2 * np.pi * 5 * t),        # around zero: -0.0 after rounding
             'q_b': np.linspace(-2e-3, 2e-3, n)}
    _assert_same(default_sensor_parameters(), 1000.0, 42, truth)


finite = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(decimation=st.integers(1, 5), sigma=st.floats(0, 0.1), bias=st.floats(-1, 1),
       quantization=st.sampled_from([0.0, 2.0 ** -32, 1.5e-5, 0.01, 0.25]),
       bandwidth=st.sampled_from([1e-3, 50.0, 233.13, 1e6]),
       low=st.floats(-101325.0, 1e6), span=st.floats(1e3, 1e6), seed=st.integers(0, 2**32),
       values=st.lists(finite, min_size=1, max_size=60))
def test_random_parameters_and_inputs(decimation, sigma, bias, quantization, bandwidth, low,
                                      span, seed, values):
    # noise, bias and ADC step are drawn as fractions of the span and the range within a
    # pressure sensor's limits, so that (nearly) every draw is a sensor the declared ranges
    # accept; drawing them absolutely made hypothesis reject most draws (filter_too_much)
    try:
        p = SensorParameters(decimation=decimation, noise_sigma=sigma * span, bias=bias * span,
                             quantization=quantization * span, range_min=low,
                             range_max=low + span, bandwidth_hz=bandwidth)
        p.validate('pressure')           # 'p_a' is a pressure sensor: its kind's limits too
    except ValueError:
        assume(False)                    # outside the declared ranges: refused, not sampled
    _assert_same({'s': p, 'p_a': p}, 1000.0, seed, {'s': np.array(values),
                                                    'p_a': np.array(values[::-1])})


def test_non_finite_input_is_refused():
    p = default_sensor_parameters()
    truth = {name: np.zeros(5) for name in p}
    truth['q_b'][3] = math.nan
    with pytest.raises(ValueError, match=r"truth\['q_b'\]: non-finite input at tick 4"):
        sample_run(p, 1000.0, 0, truth)


@settings(max_examples=60, deadline=None)
@given(points=st.lists(st.tuples(st.floats(0, 5), st.floats(-1, 1)), min_size=1, max_size=6),
       linear=st.booleans())
def test_vectorised_profile_equals_scalar_rule(points, linear):
    times = sorted({round(t, 6) for t, _ in points})
    values = [v for _, v in points][:len(times)]
    prof = Profile(tuple(times), tuple(values), 'linear' if linear else 'step')
    t = np.arange(6000, dtype=np.int64) * 1_000_000 * 1e-9
    expected = np.array([prof.at(float(x)) for x in t])
    assert prof(t).tobytes() == expected.tobytes()
