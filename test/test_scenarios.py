"""Scenario profiles, excitation segments, file limits and the built-in scenarios."""
import math

from hydro_rig_sim.emulator import RigEmulator
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.scenarios import (BUILT_IN, Chirp, load_scenario, Multisine, Prbs, Profile,
                                     scenario_from_mapping, ScenarioError, Segments, Sine)
from hydro_rig_sim.scenarios.profiles import lfsr_bits, LFSR_TAPS, MAX_POINTS, MAX_SEGMENTS
from hydro_rig_sim.simulation import simulate
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest


def _scenario(**profiles):
    data = {'name': 't', 'duration': 1.0,
            'prv_setpoint': {'points': [[0.0, 1.1e6]]}, 'bdcv_command': {'points': [[0.0, 1.0]]}}
    data.update(profiles)
    return scenario_from_mapping(data)


def test_step_profile_holds_each_value_until_the_next_point():
    p = Profile((0.5, 1.0), (2.0, 7.0), 'step')
    assert [p(t) for t in (0.0, 0.5, 0.99, 1.0, 5.0)] == [2.0, 2.0, 2.0, 7.0, 7.0]


def test_linear_profile_interpolates_and_holds_the_ends():
    p = Profile((1.0, 2.0, 4.0), (0.0, 10.0, 6.0), 'linear')
    times = np.array([0.0, 1.0, 1.25, 2.0, 3.0, 4.0, 9.0])
    expected = np.interp(times, p.times, p.values)
    assert np.allclose(p(times), expected, rtol=0, atol=1e-12)
    assert [p(float(t)) for t in times] == list(p(times))       # scalar and batch identical


def _crossing_frequencies(t, x):
    """Local frequency 1 / (2 dt) between successive zero crossings, at their midpoints."""
    i = np.nonzero(np.signbit(x[:-1]) != np.signbit(x[1:]))[0]
    tc = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])        # linear interpolation
    return 0.5 * (tc[1:] + tc[:-1]), 0.5 / np.diff(tc)


@pytest.mark.parametrize('sweep', ['linear', 'logarithmic'])
def test_chirp_instantaneous_frequency_from_zero_crossings(sweep):
    c = Chirp(start=1.0, duration=4.0, amplitude=1.0, f0=2.0, f1=30.0, sweep=sweep)
    profile = Segments((c,))
    t = np.arange(1.0, 5.0, 1e-5)
    mid, freq = _crossing_frequencies(t, profile(t))
    r = (mid - 1.0) / 4.0
    expected = 2.0 + 28.0 * r if sweep == 'linear' else 2.0 * 15.0 ** r
    assert np.max(np.abs(freq / expected - 1.0)) < 0.01
    assert len(freq) > 50


@pytest.mark.parametrize('n', sorted(k for k in LFSR_TAPS if k <= 16))
def test_prbs_is_maximal_length_and_balanced(n):
    period = 2 ** n - 1
    bits = np.frombuffer(lfsr_bits(n, 2 * period + 1, seed=n), dtype=np.uint8)
    assert np.array_equal(bits[:period], bits[period:2 * period])      # repeats after 2^n - 1
    for d in range(1, period):                                          # ... and not before
        if period % d == 0:
            assert not np.array_equal(bits[:period - d], bits[d:period])
    assert int(bits[:period].sum()) == 2 ** (n - 1)                     # ones = zeros + 1


def test_prbs_segment_holds_each_bit_for_the_bit_period_at_the_two_levels():
    seg = Prbs(start=0.5, duration=1.27, levels=(0.3, 0.7), bit_period=0.01, register_length=7)
    profile = Segments((seg,))
    ticks = 0.5 + np.arange(1270) * 1e-3                                # 1 kHz ticks
    values = profile(ticks).reshape(127, 10)
    assert np.all(values == values[:, :1])                              # constant over a bit
    expected = np.where(np.frombuffer(seg.bits, dtype=np.uint8) == 1, 0.7, 0.3)
    assert np.array_equal(values[:, 0], expected)
    assert set(np.unique(values)) == {0.3, 0.7}


def test_multisine_spectrum_has_lines_at_the_given_frequencies_only():
    freqs, amps = (1.0, 3.0, 7.5, 20.0), (0.5, 0.2, 0.1, 0.05)
    seg = Multisine(start=0.0, duration=10.0, frequencies=freqs, amplitudes=amps, seed=3)
    fs, n = 1000.0, 10_000                          # 10 s: every line is a whole number of bins
    x = Segments((seg,))(np.arange(n) / fs)
    spectrum = np.abs(np.fft.rfft(x)) * 2.0 / n
    bins = np.fft.rfftfreq(n, 1.0 / fs)
    for f, a in zip(freqs, amps):
        assert spectrum[np.argmin(np.abs(bins - f))] == pytest.approx(a, rel=1e-6)
    others = np.ones(len(bins), bool)
    others[[np.argmin(np.abs(bins - f)) for f in freqs]] = False
    assert spectrum[others].max() < 1e-9


def test_schroeder_phases_give_a_lower_crest_factor_than_random_phases():
    freqs = tuple(float(k) for k in range(1, 31))
    amps = (1.0,) * len(freqs)
    t = np.arange(0, 1.0, 1e-4)

    def crest(seg):
        x = Segments((seg,))(t)
        return np.max(np.abs(x)) / np.sqrt(np.mean(x * x))

    schroeder = crest(Multisine(0.0, 1.0, freqs, amps, phases='schroeder'))
    randoms = [crest(Multisine(0.0, 1.0, freqs, amps, seed=s)) for s in range(5)]
    assert schroeder < min(randoms)
    assert schroeder < 2.0                          # Schroeder's multisines: about 1.7


def test_segments_in_sequence_over_a_points_base_and_same_seed_same_phases():
    sine = Sine(start=1.0, duration=0.5, amplitude=0.2, frequency=4.0, offset=0.5)
    prbs = Prbs(start=2.0, duration=0.5, levels=(-0.5, 0.5), bit_period=0.05, register_length=5)
    profile = Segments((sine, prbs), base=Profile((0.0, 1.8), (1.0, 0.0)))
    assert profile(0.5) == 1.0 and profile(1.7) == 1.0 and profile(1.9) == 0.0
    assert profile(1.0625) == pytest.approx(0.7)                # sine peak, a quarter period in
    assert profile(2.25) in (-0.5, 0.5) and profile(3.0) == 0.0
    a = Multisine(0.0, 1.0, (1.0, 2.0), (1.0, 1.0), seed=7)
    assert a.phase_values == Multisine(0.0, 1.0, (1.0, 2.0), (1.0, 1.0), seed=7).phase_values
    assert a.phase_values != Multisine(0.0, 1.0, (1.0, 2.0), (1.0, 1.0), seed=8).phase_values


def test_values_beyond_the_range_are_clamped_with_a_warning():
    sc = _scenario(bdcv_command={'segments': [
        {'type': 'sine', 'duration': 1.0, 'amplitude': 1.5, 'frequency': 2.0}]})
    assert len(sc.warnings) == 1 and 'clamped' in sc.warnings[0]
    assert '\n' not in sc.warnings[0]
    t = np.arange(0, 1.0, 1e-3)
    values = sc.bdcv_command(t)
    assert values.max() == 1.0 and values.min() == -1.0
    free = 1.5 * np.sin(2 * np.pi * 2.0 * t)
    inside = np.abs(free) < 1.0
    assert np.allclose(values[inside], free[inside]) and inside.sum() < 0.6 * len(t)


@pytest.mark.parametrize('profile, field', [
    ({'bdcv_command': {'segments': [{'type': 'prbs', 'duration': 1, 'levels': [2, 3],
                                     'bit_period': 0.1, 'register_length': 4}]}}, 'outside'),
    ({'prv_setpoint': {'segments': [{'type': 'sine', 'duration': 1, 'amplitude': 1e5,
                                     'frequency': 1, 'offset': -1e6}]}}, 'outside'),
    ({'bdcv_command': {'segments': [{'type': 'chirp', 'duration': 1, 'amplitude': 0.5,
                                     'f0': 0, 'f1': 5, 'sweep': 'logarithmic'}]}}, 'f0'),
    ({'bdcv_command': {'segments': [{'type': 'prbs', 'duration': 1, 'levels': [0, 1],
                                     'bit_period': 0.1, 'register_length': 40}]}},
     'register_length'),
    ({'bdcv_command': {'segments': [{'type': 'sine', 'duration': 1, 'amplitude': 0.5,
                                     'frequency': 1}, {'type': 'sine', 'start': 0.5,
                                                       'duration': 1, 'amplitude': 0.5,
                                                       'frequency': 1}]}}, 'start'),
    ({'bdcv_command': {'segments': [{'type': 'square', 'duration': 1}]}}, 'type'),
    ({'bdcv_command': {'segments': [{'type': 'sine', 'duration': 1, 'amplitude': 0.5}]}},
     'frequency'),
])
def test_bad_segments_are_refused_with_one_line(profile, field):
    with pytest.raises(ScenarioError) as err:
        _scenario(**profile)
    assert field in str(err.value) and '\n' not in str(err.value)


def test_documented_limits_refuse_huge_profiles(tmp_path):
    points = [[i * 1e-3, 0.5] for i in range(MAX_POINTS + 1)]
    with pytest.raises(ScenarioError, match='limit of 10000'):
        _scenario(bdcv_command={'points': points})
    segs = [{'type': 'sine', 'duration': 0.01, 'amplitude': 0.1, 'frequency': 1}] * (
        MAX_SEGMENTS + 1)
    with pytest.raises(ScenarioError, match='limit of 100'):
        _scenario(bdcv_command={'segments': segs})
    with pytest.raises(ScenarioError, match='bits'):
        _scenario(bdcv_command={'segments': [{'type': 'prbs', 'duration': 100, 'levels': [0, 1],
                                              'bit_period': 1e-5, 'register_length': 20}]})
    long_prbs = {'type': 'prbs', 'duration': 524.287, 'levels': [0, 1], 'bit_period': 1e-3,
                 'register_length': 19}                      # one full period, 524287 bits
    with pytest.raises(ScenarioError, match='PRBS bits in the profile'):
        _scenario(bdcv_command={'segments': [long_prbs, long_prbs]})
    big = tmp_path / 'big.yaml'
    big.write_text('points: [' + ', '.join('[%d, 1]' % i for i in range(300_000)) + ']\n')
    with pytest.raises(ScenarioError, match='bytes, more than the limit'):
        load_scenario(str(big))
    deep = tmp_path / 'deep.yaml'
    deep.write_text('name: ' + '[' * 5000 + ']' * 5000 + '\n')
    with pytest.raises(ScenarioError) as err:
        load_scenario(str(deep))
    assert '\n' not in str(err.value)


_segment = st.fixed_dictionaries({
    'type': st.sampled_from(['sine', 'chirp', 'multisine', 'prbs', 'bogus']),
    'duration': st.one_of(st.floats(-1, 5), st.just(float('nan')), st.text(max_size=2)),
}, optional={
    'amplitude': st.floats(-3, 3), 'frequency': st.floats(-1, 100), 'offset': st.floats(-2, 2),
    'f0': st.floats(-1, 50), 'f1': st.floats(-1, 50),
    'sweep': st.sampled_from(['linear', 'logarithmic', 'x']),
    'frequencies': st.lists(st.floats(-1, 50), max_size=4),
    'amplitudes': st.lists(st.floats(-1, 1), max_size=4),
    'phases': st.sampled_from(['random', 'schroeder']),
    'levels': st.lists(st.floats(-2, 2), max_size=3),
    'bit_period': st.floats(-0.1, 0.5), 'register_length': st.integers(0, 40),
    'seed': st.integers(-1, 10), 'start': st.floats(-1, 3),
})


@settings(max_examples=150, deadline=None)
@given(st.lists(_segment, min_size=1, max_size=3))
def test_fuzzed_segments_give_a_profile_within_range_or_a_one_line_error(segments):
    try:
        sc = _scenario(bdcv_command={'segments': segments})
    except ScenarioError as exc:
        assert '\n' not in str(exc)
        return
    values = sc.bdcv_command(np.linspace(0, 6, 601))
    assert np.all(np.isfinite(values)) and np.all(np.abs(values) <= 1.0)


def test_emulator_ticks_and_batch_commands_are_identical_for_segments():
    sc = load_scenario('identification')
    n = 9500
    batch = simulate(sc, duration=n * 1e-3)
    emu = RigEmulator(scenario=sc)
    prv, bdcv = np.empty(n), np.empty(n)
    for k in range(n):
        emu.tick()
        prv[k], bdcv[k] = emu.prv_setpoint, emu.bdcv_command
    assert np.array_equal(prv, batch.commands['prv_setpoint'])
    assert np.array_equal(bdcv, batch.commands['bdcv_command'])


@pytest.mark.parametrize('name', BUILT_IN)
def test_built_in_scenarios_load_and_fit_the_default_rig(name):
    sc = load_scenario(name)
    params = RigParameters.defaults()
    state = sc.initial_state(params)
    assert 0.0 <= state.x <= params.L and sc.duration > 0 and not sc.warnings
    p_set, u = sc.commands(np.linspace(0, sc.duration, 500))
    assert np.all((p_set >= 0) & (p_set <= params.p_prv_max)) and np.all(np.abs(u) <= 1)


def test_paper_scenario_is_section_iv():
    sc = load_scenario('paper')
    params = RigParameters.defaults()
    assert sc.initial_state(params).x == params.L            # chamber A empty, at rest
    assert sc.prv_setpoint(0.0) == 1.1e6 and sc.bdcv_command(0.0) == 1.0


def test_identification_runs_offline_chirp_then_prbs():
    sc = load_scenario('identification')
    r = simulate(sc)
    t, c = r.t, r.columns
    assert all(np.all(np.isfinite(v)) for v in c.values())
    chirp = (t > 0.5) & (t < 6.0)
    assert np.all(c['x'][chirp] == 0.0) and np.all(c['u_bdcv'][chirp] == 1.0)   # held, open
    assert 9.5e5 < c['p_prv'][chirp].max() < 1.0e6 and 6.0e5 < c['p_prv'][chirp].min() < 6.5e5
    prbs = (t > 8.0) & (t < 9.27)
    commands = r.commands['bdcv_command'][prbs[:-1]]
    assert set(np.unique(commands)) == {0.3, 0.7}
    assert np.all(np.abs(np.diff(c['x'][prbs])) > 0) or c['x'][prbs][-1] < c['x'][prbs][0]


def test_reversal_cycles_hit_both_caps_repeatedly():
    r = simulate(load_scenario('reversal_cycles'))
    impacts = [i for i in r.impacts if abs(i.v_before) > 0.05]
    at_0 = [i for i in impacts if i.cap == 0.0]
    at_l = [i for i in impacts if i.cap == 0.2]
    assert len({math.floor(i.t / 3.0) for i in at_0}) == 3      # one stroke train per cycle
    assert len({math.floor(i.t / 3.0) for i in at_l}) == 3
    assert all(i.v_before < 0 for i in at_0) and all(i.v_before > 0 for i in at_l)


def test_prv_profile_is_checked_against_the_rigs_p_prv_max():
    from hydro_rig_sim.scenarios.scenario import prv_range_warnings

    sine = {'segments': [{'type': 'sine', 'duration': 1, 'amplitude': 1e6, 'frequency': 1,
                          'offset': 5.5e6}]}
    warnings = prv_range_warnings(_scenario(prv_setpoint=sine), 6e6)
    assert len(warnings) == 1 and 'clamped' in warnings[0]
    assert prv_range_warnings(_scenario(), 6e6) == []
    with pytest.raises(ScenarioError, match='above p_prv_max'):
        prv_range_warnings(_scenario(prv_setpoint={'points': [[0, 7e6]]}), 6e6)
    sc = _scenario(prv_setpoint=sine)
    emu = RigEmulator(scenario=sc)
    values = []
    for _ in range(1000):
        emu.tick()
        values.append(emu.prv_setpoint)
    assert max(values) == 6e6 and min(values) == pytest.approx(4.5e6, rel=1e-4)
