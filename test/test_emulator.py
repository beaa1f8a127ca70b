"""The ROS-free tick loop: command handling, scenario takeover, determinism."""
import math

from hydro_rig_sim.emulator import RigEmulator
from hydro_rig_sim.model import Contact, RigParameters
from hydro_rig_sim.scenarios import load_scenario
from hydro_rig_sim.simulation import simulate
import pytest


def test_ticks_are_periodic_and_match_the_batch_simulation():
    emu = RigEmulator(scenario=load_scenario('paper'), seed=1)
    samples = [emu.tick() for _ in range(1000)]
    assert [s.index for s in samples] == list(range(1, 1001))
    assert [s.stamp_ns for s in samples] == [k * 1_000_000 for k in range(1, 1001)]
    batch = simulate(load_scenario('paper'), duration=1.0)
    for name in ('p_a', 'p_b', 'q_a', 'q_b', 'p_prv', 'x', 'v'):
        assert samples[-1].truth[name] == batch.columns[name][-1]   # same integrator, same inputs


def test_command_takes_effect_at_next_tick_and_overrides_scenario():
    emu = RigEmulator(scenario=load_scenario('paper'))
    for _ in range(200):
        emu.tick()
    assert emu.prv_setpoint == pytest.approx(1.1e6)
    assert emu.command_prv(3e5) is None
    assert emu.prv_setpoint == 3e5
    p_before = emu.rig.state.p_prv
    s = emu.tick()
    assert s.truth['p_prv'] < p_before                      # PRV lag heads for the new setpoint
    for _ in range(300):
        s = emu.tick()
    assert s.truth['p_prv'] == pytest.approx(3e5, rel=1e-3)  # scenario no longer drives it


@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
def test_non_finite_commands_are_rejected(value):
    emu = RigEmulator()
    emu.command_bdcv(0.5)
    reason = emu.command_bdcv(value)
    assert 'rejected' in reason and emu.bdcv_command == 0.5
    reason = emu.command_prv(value)
    assert 'rejected' in reason and emu.prv_setpoint == 0.0
    s = emu.tick()
    assert all(math.isfinite(s.truth[k]) for k in ('p_a', 'p_b', 'x', 'v'))


def test_out_of_range_commands_are_clamped():
    emu = RigEmulator()
    assert 'clamped' in emu.command_bdcv(3.0) and emu.bdcv_command == 1.0
    assert 'clamped' in emu.command_prv(-5.0) and emu.prv_setpoint == 0.0
    p_max = RigParameters.defaults().p_prv_max
    assert 'clamped' in emu.command_prv(1e9) and emu.prv_setpoint == p_max


def test_reset_restores_initial_state_commands_and_noise():
    emu = RigEmulator(scenario=load_scenario('paper'), seed=7)
    first = [emu.tick() for _ in range(50)]
    emu.command_bdcv(0.0)
    for _ in range(50):
        emu.tick()
    emu.reset()
    assert emu.index == 0 and emu.last_command_time_s == {'prv': None, 'bdcv': None}
    again = [emu.tick() for _ in range(50)]
    assert [s.sensors for s in again] == [s.sensors for s in first]
    assert [s.truth for s in again] == [s.truth for s in first]


def test_seed_makes_sensor_noise_reproducible():
    a = [RigEmulator(seed=3).tick().sensors for _ in range(1)]
    b = [RigEmulator(seed=3).tick().sensors for _ in range(1)]
    c = [RigEmulator(seed=4).tick().sensors for _ in range(1)]
    assert a == b and a != c


def test_sensors_follow_truth_within_their_noise():
    emu = RigEmulator(scenario=load_scenario('paper'), seed=0)
    samples = [emu.tick() for _ in range(800)]
    errors = [s.sensors['p_a'] - s.truth['p_a'] for s in samples[300:]]   # steady stroke
    sigma = math.sqrt(samples[0].variances['p_a'])
    assert abs(sum(errors) / len(errors)) < 4 * sigma / math.sqrt(len(errors)) + 200
    assert max(abs(e) for e in errors) < 6 * sigma


def test_closed_valve_stops_the_piston_and_reverse_moves_it_back():
    emu = RigEmulator(scenario=load_scenario('paper'))
    for _ in range(400):
        emu.tick()
    emu.command_bdcv(0.0)
    for _ in range(300):
        s = emu.tick()
    assert abs(s.truth['v']) < 1e-4 and s.truth['contact'] == Contact.FREE
    emu.command_bdcv(-1.0)
    for _ in range(500):
        s = emu.tick()
    assert s.truth['v'] > 0.01


def test_warm_up_leaves_the_emulator_as_it_was_and_compiles_what_ticks_use():
    """RigEmulator.warm_up() (the node calls it before 'ready'): same samples as without it."""
    from hydro_rig_sim.model import integrator
    scenario = load_scenario('lab')    # scenario commands; noisy sensors, seeded
    warmed = RigEmulator(scenario=scenario, seed=7)
    plain = RigEmulator(scenario=scenario, seed=7)
    warmed.tick()
    plain.tick()
    warmed.warm_up()
    compiled = set(integrator.advance.signatures)
    assert compiled                     # the integrator is compiled after warm_up()
    for _ in range(50):
        a, b = warmed.tick(), plain.tick()
        assert (a.index, a.stamp_ns, a.truth, a.sensors) == (
            b.index, b.stamp_ns, b.truth, b.sensors)
    # warm_up() compiled the specialisation the ticks use: ticking compiled nothing new.
    assert set(integrator.advance.signatures) == compiled
