"""Sensor faults, their schedule and ground-truth labels, played by the ROS-free emulator."""
import csv
import dataclasses
import math

from hydro_rig_sim.emulator import RigEmulator
from hydro_rig_sim.errors import ScenarioError
from hydro_rig_sim.faults import read_faults
from hydro_rig_sim.scenarios import load_scenario
from hydro_rig_sim.simulation import simulate, write_csv
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

RATE = 1000.0
T = 1e-3


def _scenario(*faults, name='paper'):
    return dataclasses.replace(load_scenario(name), faults=read_faults(list(faults)))


def _run(scenario, n, seed=0):
    """Run n ticks: readings (NaN = no sample), stamps [ns] and label activity per tick."""
    emu = RigEmulator(scenario=scenario, seed=seed, sample_rate_hz=RATE)
    names = ('p_a', 'p_b', 'p_prv', 'q_a', 'q_b')
    out = {k: np.full(n, np.nan) for k in names}
    stamps = {k: np.zeros(n, dtype=np.int64) for k in names}
    active = {f.id: np.zeros(n, bool) for f in scenario.faults}
    for k in range(n):
        s = emu.tick()
        for name in names:
            if s.sensors[name] is not None:
                out[name][k] = s.sensors[name]
                stamps[name][k] = s.stamp_of(name)
        for status in emu.fault_status():
            active[status.id][k] = status.active
    return out, stamps, active


def _window(start, duration, n):
    """Ticks k (1-based, sample instant k T) with start <= k T < start + duration."""
    k = np.arange(1, n + 1)
    return (k >= round(start / T)) & (k < round((start + duration) / T))


N = 2500
HEALTHY, HEALTHY_STAMPS, _ = _run(_scenario(), N)


def test_dropout_leaves_a_gap_of_the_fault_duration():
    out, _, active = _run(_scenario({'id': 'd', 'target': 'p_a', 'kind': 'dropout',
                                     'start': 1.0, 'duration': 0.2}), N)
    gap = np.isnan(out['p_a'])
    assert gap.sum() == 200 and np.array_equal(gap, _window(1.0, 0.2, N))
    assert np.array_equal(active['d'], gap)                            # labels = the schedule
    assert np.array_equal(out['p_a'][~gap], HEALTHY['p_a'][~gap])     # the rest untouched
    assert np.array_equal(out['p_b'], HEALTHY['p_b'])


def test_stuck_repeats_the_last_reading_before_onset():
    out, _, _ = _run(_scenario({'id': 's', 'target': 'q_a', 'kind': 'stuck', 'start': 1.5,
                                'duration': 0.5}), N)
    w = _window(1.5, 0.5, N)
    first = np.argmax(w)
    assert np.all(out['q_a'][w] == HEALTHY['q_a'][first - 1])
    assert np.array_equal(out['q_a'][~w], HEALTHY['q_a'][~w])
    assert np.ptp(HEALTHY['q_a'][w]) > 0                                # healthy one moves


@pytest.mark.parametrize('fault, expected', [
    ({'kind': 'bias', 'magnitude': 2.0e5}, lambda h, t: h + 2.0e5),
    ({'kind': 'scale', 'magnitude': 0.8}, lambda h, t: 0.8 * h),
    ({'kind': 'drift', 'magnitude': 1.0e5}, lambda h, t: h + 1.0e5 * (t - 0.5)),
    ({'kind': 'bias', 'magnitude': 2.0e5, 'profile': 'incipient', 'ramp_time': 0.4},
     lambda h, t: h + 2.0e5 * np.minimum(1.0, (t - 0.5) / 0.4)),
])
def test_bias_scale_drift_shift_the_reading_as_specified(fault, expected):
    spec = {'id': 'f', 'target': 'p_b', 'start': 0.5, 'duration': 1.5, **fault}
    out, _, _ = _run(_scenario(spec), N)
    w = _window(0.5, 1.5, N)
    t = np.arange(1, N + 1) * T
    assert np.allclose(out['p_b'][w], expected(HEALTHY['p_b'][w], t[w]), rtol=1e-12, atol=1e-6)
    assert np.array_equal(out['p_b'][~w], HEALTHY['p_b'][~w])


def test_intermittent_fault_acts_in_its_on_phases_only():
    out, _, active = _run(_scenario({'id': 'i', 'target': 'p_a', 'kind': 'bias', 'start': 0.5,
                                     'duration': 1.0, 'magnitude': 1e5,
                                     'profile': 'intermittent', 'period': 0.1, 'duty': 0.3}), N)
    k = np.arange(1, N + 1)
    on = (k >= 500) & (k < 1500) & ((k - 500) % 100 < 30)
    assert np.array_equal(active['i'], on)
    assert np.allclose(out['p_a'][on] - HEALTHY['p_a'][on], 1e5)
    assert np.array_equal(out['p_a'][~on], HEALTHY['p_a'][~on])


def test_spikes_occur_at_the_given_probability_with_the_given_size():
    p, n = 0.05, 6000
    sc = _scenario({'id': 'sp', 'target': 'p_prv', 'kind': 'spikes', 'start': 0.2,
                    'magnitude': 5e4, 'probability': p})            # P_PRV > 1 bar: no clipping
    out, _, _ = _run(sc, n + 200, seed=3)
    healthy, _, _ = _run(_scenario(), n + 200, seed=3)
    diff = (out['p_prv'] - healthy['p_prv'])[199:]
    assert np.all(out['p_prv'][:199] == healthy['p_prv'][:199])
    spikes = np.abs(diff) > 1.0
    count = spikes.sum()
    assert abs(count - p * n) < 4 * math.sqrt(n * p * (1 - p))         # binomial, 4 sigma
    assert np.allclose(np.abs(diff[spikes]), 5e4, rtol=0, atol=1e-6)
    ups = (diff[spikes] > 0).sum()
    assert abs(ups - count / 2) < 4 * math.sqrt(count / 4)              # signs balanced


def test_noise_adds_the_given_sigma():
    sc = _scenario({'id': 'nz', 'target': 'q_b', 'kind': 'noise', 'start': 0.0,
                    'magnitude': 2e-5})
    out, _, _ = _run(sc, 4000)
    healthy, _, _ = _run(_scenario(), 4000)
    diff = out['q_b'] - healthy['q_b']
    assert np.std(diff) == pytest.approx(2e-5, rel=4 / math.sqrt(2 * 4000))
    assert abs(np.mean(diff)) < 4 * 2e-5 / math.sqrt(4000)


def test_delay_publishes_samples_late_with_their_measurement_stamps():
    out, stamps, _ = _run(_scenario({'id': 'dl', 'target': 'p_prv', 'kind': 'delay',
                                     'start': 0.5, 'duration': 1.0, 'magnitude': 0.025}), N)
    d = 25
    w = _window(0.5, 1.0, N)
    idx = np.nonzero(w)[0]
    assert np.all(np.isnan(out['p_prv'][idx[:d]]))                      # nothing new for d ticks
    late = idx[d:]
    assert np.array_equal(out['p_prv'][late], HEALTHY['p_prv'][late - d])
    assert np.array_equal(stamps['p_prv'][late], HEALTHY_STAMPS['p_prv'][late - d])
    assert np.all(stamps['p_prv'][late] == (late + 1 - d) * 1_000_000)
    after = ~w & ~np.isnan(out['p_prv'])
    assert np.array_equal(stamps['p_prv'][after], HEALTHY_STAMPS['p_prv'][after])


def test_same_seed_same_faults_different_seed_different(tmp_path):
    faults = ({'id': 'sp', 'target': 'p_a', 'kind': 'spikes', 'start': 0.1, 'magnitude': 1e5,
               'probability': 0.2},
              {'id': 'nz', 'target': 'q_a', 'kind': 'noise', 'start': 0.1, 'magnitude': 1e-5})
    a, _, _ = _run(_scenario(*faults), 500, seed=5)
    b, _, _ = _run(_scenario(*faults), 500, seed=5)
    c, _, _ = _run(_scenario(*faults), 500, seed=6)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    assert not np.array_equal(a['p_a'], c['p_a'], equal_nan=True)
    # A fault's draws depend on its own stream only: adding another fault leaves them as they are.
    alone, _, _ = _run(_scenario(faults[0]), 500, seed=5)
    assert np.array_equal(alone['p_a'], a['p_a'])


def test_bags_with_faults_are_byte_identical_and_carry_the_labels(tmp_path):
    from rosbags.highlevel import AnyReader

    from hydro_rig_sim.bags import write_offline_bag

    sc = _scenario({'id': 'pa_dropout', 'target': 'p_a', 'kind': 'dropout', 'start': 0.3,
                    'duration': 0.2},
                   {'id': 'sp', 'target': 'p_b', 'kind': 'spikes', 'start': 0.0,
                    'magnitude': 1e5, 'probability': 0.1},
                   {'id': 'dl', 'target': 'p_prv', 'kind': 'delay', 'start': 0.6,
                    'magnitude': 0.01})
    paths = []
    for name in ('a', 'b'):
        write_offline_bag(tmp_path / name / 'bag', sc, duration=2.5, seed=4)
        paths.append(next((tmp_path / name / 'bag').glob('*.mcap')))
    assert paths[0].read_bytes() == paths[1].read_bytes()
    labels, prv = [], []
    with AnyReader([tmp_path / 'a' / 'bag']) as reader:
        conns = {c.topic: c for c in reader.connections}
        fq = conns['/ground_truth/faults']
        assert fq.ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
        for conn, t, raw in reader.messages(connections=[fq, conns['/sensors/p_prv']]):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn is fq:
                labels.append((t, {s.name: s.level for s in msg.status}))
            else:
                prv.append((t, msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec))
    times = [t for t, _ in labels]
    # first tick, the changes (0.3 on, 0.5 off, 0.6 on) and every second of simulation time
    assert times == [1_000_000, 300_000_000, 500_000_000, 600_000_000, 1_000_000_000,
                     2_000_000_000]
    assert labels[1][1] == {'pa_dropout': 1, 'sp': 1, 'dl': 0}
    assert labels[2][1] == {'pa_dropout': 0, 'sp': 1, 'dl': 0}
    assert labels[3][1]['dl'] == 1
    late = [(t, s) for t, s in prv if t > 700_000_000]
    assert late and all(t - s == 10_000_000 for t, s in late)          # bag time = publish time


def test_csv_has_one_label_column_per_fault_after_the_standard_columns(tmp_path):
    sc = _scenario({'id': 'pb_bias', 'target': 'p_b', 'kind': 'bias', 'start': 0.5,
                    'magnitude': 2e5, 'duration': 0.25},
                   {'id': 'leak', 'target': 'plant', 'kind': 'internal_leakage', 'start': 1.0,
                    'magnitude': 1e-12})
    result = simulate(sc, duration=1.5)
    write_csv(result, tmp_path / 'r.csv')
    with open(tmp_path / 'r.csv') as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ['t', 'x', 'v', 'p_a', 'p_b', 'q_a', 'q_b', 'p_prv', 'u_bdcv',
                       'fault_pb_bias', 'fault_leak']
    k = np.arange(len(rows) - 1)
    bias = np.array([int(r[9]) for r in rows[1:]])
    leak = np.array([int(r[10]) for r in rows[1:]])
    assert np.array_equal(bias, ((k >= 500) & (k < 750)).astype(int))
    assert np.array_equal(leak, (k >= 1000).astype(int))


@pytest.mark.parametrize('fault, field', [
    ({'target': 'p_a', 'kind': 'bias', 'start': 0}, 'magnitude'),
    ({'target': 'p_a', 'kind': 'melt', 'start': 0}, 'kind'),
    ({'target': 'plant', 'kind': 'bias', 'start': 0, 'magnitude': 1}, 'target'),
    ({'target': 'p_x', 'kind': 'dropout', 'start': 0}, 'target'),
    ({'target': 'p_a', 'kind': 'dropout', 'start': -1}, 'start'),
    ({'target': 'p_a', 'kind': 'dropout', 'start': 0, 'duration': 0}, 'duration'),
    ({'target': 'p_a', 'kind': 'dropout', 'start': 0, 'magnitude': 3}, 'magnitude'),
    ({'target': 'p_a', 'kind': 'spikes', 'start': 0, 'magnitude': 3}, 'probability'),
    ({'target': 'p_a', 'kind': 'bias', 'start': 0, 'magnitude': 1, 'profile': 'incipient'},
     'ramp_time'),
    ({'target': 'p_a', 'kind': 'bias', 'start': 0, 'magnitude': 1, 'profile': 'intermittent',
      'period': 1, 'duty': 1.5}, 'duty'),
    ({'target': 'p_a', 'kind': 'stuck', 'start': 0, 'profile': 'incipient', 'ramp_time': 1},
     'profile'),
    ({'target': 'p_a', 'kind': 'delay', 'start': 0, 'magnitude': 60}, 'magnitude'),
    ({'target': 'plant', 'kind': 'internal_leakage', 'start': 0, 'magnitude': -1e-12},
     'magnitude'),
    ({'target': 'plant', 'kind': 'supply_drop', 'start': 0, 'magnitude': 1.5}, 'magnitude'),
    ({'target': 'plant', 'kind': 'friction', 'start': 0, 'magnitude': 2, 'chamber': 'b'},
     'chamber'),
    ({'target': 'p_a', 'kind': 'bias', 'start': 0, 'magnitude': float('nan')}, 'magnitude'),
    ({'target': 'p_a', 'kind': 'bias', 'start': 'soon', 'magnitude': 1}, 'start'),
    ({'target': 'p_a', 'kind': 'bias', 'start': [1], 'magnitude': 1}, 'start'),
    ({'target': 'p_a', 'kind': 'bias', 'start': 0, 'magnitude': 1, 'size': 2}, 'size'),
])
def test_bad_faults_are_refused_with_one_line_naming_the_field(fault, field):
    with pytest.raises(ScenarioError) as err:
        read_faults([{'id': 'f1', **fault}])
    assert field in str(err.value) and '\n' not in str(err.value)


def test_fault_ids_must_be_unique_names_and_the_count_is_limited():
    good = {'target': 'p_a', 'kind': 'dropout', 'start': 0}
    with pytest.raises(ScenarioError, match='used twice'):
        read_faults([{'id': 'a', **good}, {'id': 'a', **good}])
    with pytest.raises(ScenarioError, match='id'):
        read_faults([{'id': 'a b', **good}])
    with pytest.raises(ScenarioError, match='limit of 64'):
        read_faults([{'id': f'f{i}', **good} for i in range(65)])


_fault = st.fixed_dictionaries({
    'id': st.sampled_from(['a', 'b', 'x_1', '', '1a']),
    'target': st.sampled_from(['p_a', 'q_b', 'plant', 'nope']),
    'kind': st.sampled_from(['dropout', 'stuck', 'bias', 'drift', 'spikes', 'noise', 'scale',
                             'delay', 'internal_leakage', 'external_leakage', 'friction',
                             'supply_drop', 'bdcv_stuck', 'x']),
    'start': st.one_of(st.floats(-1, 2), st.just('s')),
}, optional={
    'duration': st.one_of(st.none(), st.floats(-1, 2)),
    'profile': st.sampled_from(['abrupt', 'incipient', 'intermittent', 'y']),
    'ramp_time': st.floats(-1, 1), 'period': st.floats(-1, 1), 'duty': st.floats(-1, 2),
    'magnitude': st.one_of(st.floats(allow_nan=True), st.floats(-2, 2),
                           st.sampled_from([1e-12, 1e-10, 0.01])),
    'probability': st.floats(-1, 2), 'chamber': st.sampled_from(['a', 'b', 'c']),
})


@settings(max_examples=60, deadline=None)
@given(st.lists(_fault, min_size=1, max_size=3))
def test_fuzzed_faults_run_finite_or_give_a_one_line_error(faults):
    try:
        sc = _scenario(*faults)
    except ScenarioError as exc:
        assert '\n' not in str(exc)
        return
    emu = RigEmulator(scenario=sc, seed=1)
    for _ in range(300):
        s = emu.tick()
        assert all(math.isfinite(v) for v in s.truth.values() if isinstance(v, float))
        assert all(v is None or math.isfinite(v) for v in s.sensors.values())
    assert len(emu.fault_labels()) == len(sc.faults)


ISSUE_EXAMPLE = """
name: issue_example
duration: 0.5
prv_setpoint: {points: [[0, 1.1e6]]}
bdcv_command: {points: [[0, 1.0]]}
faults:
  - {id: pa_dropout, target: p_a, kind: dropout, start: 1.0, duration: 0.2}
  - {id: qa_stuck, target: q_a, kind: stuck, start: 1.5, duration: 0.5}
  - {id: pb_bias, target: p_b, kind: bias, start: 0.5, magnitude: 2.0e5}
  - {id: leak, target: plant, kind: internal_leakage, start: 2.0, magnitude: 1.0e-12,
     profile: incipient, ramp_time: 0.5}
"""


def test_the_issue_example_runs_from_the_cli_and_bad_faults_exit_2(tmp_path, capsys):
    from hydro_rig_sim.cli import main

    (tmp_path / 'ok.yaml').write_text(ISSUE_EXAMPLE)           # 2.0e5: a string in YAML 1.1
    assert main(['simulate', '--scenario', str(tmp_path / 'ok.yaml'), '--csv',
                 str(tmp_path / 'ok.csv')]) == 0
    header = (tmp_path / 'ok.csv').read_text().splitlines()[0]
    assert header.endswith(',fault_pa_dropout,fault_qa_stuck,fault_pb_bias,fault_leak')
    (tmp_path / 'bad.yaml').write_text(ISSUE_EXAMPLE.replace('magnitude: 2.0e5', 'size: 2'))
    capsys.readouterr()
    assert main(['simulate', '--scenario', str(tmp_path / 'bad.yaml')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'faults[pb_bias]' in err
