"""
Plant faults against steady states derived by hand from eqs. (1), (2), (4)-(6).

Steady line flow, eq. (1) with dQ/dt = 0: dP = rho g lambda |Q| Q. Steady chamber, eq. (2)
with dP/dt = 0: the net inflow is zero, leaks included (model/leakage.py).
"""
import dataclasses
import math

from hydro_rig_sim.emulator import RigEmulator
from hydro_rig_sim.faults import read_faults
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.scenarios import load_scenario, scenario_from_mapping
from hydro_rig_sim.simulation import simulate
import numpy as np
import pytest
from scipy.optimize import brentq

P = RigParameters.defaults()
P_S = 1.1e6
RG = P.rho * P.g


def _held_at_cap(*faults, duration=1.5):
    """Piston at rest on the cap x = 0, chamber A at supply pressure, BDCV open."""
    return scenario_from_mapping({
        'name': 'held', 'duration': duration,
        'initial_state': {'x': 0.0, 'p_a': P_S, 'p_prv': P_S},
        'prv_setpoint': {'points': [[0.0, P_S]]}, 'bdcv_command': {'points': [[0.0, 1.0]]},
        'faults': list(faults)})


def _at(result, t):
    return {k: v[int(round(t * 1000))] for k, v in result.columns.items()}


def test_internal_leakage_gives_the_steady_pressures_of_the_continuity_equation():
    c = 1e-10
    r = simulate(_held_at_cap({'id': 'leak', 'target': 'plant', 'kind': 'internal_leakage',
                               'start': 0.5, 'magnitude': c}))
    before, after = _at(r, 0.45), _at(r, 1.5)
    assert before['p_a'] == pytest.approx(P_S, rel=1e-9) and abs(before['q_a']) < 1e-12
    # Q through line A = leak A -> B = Q through line B:
    # P_S - rho g lA Q^2 - rho g lB Q^2 = Q / C  (a quadratic in Q).
    a = RG * (P.lambda_A + P.lambda_B)
    q = (-1.0 / c + math.sqrt(1.0 / c ** 2 + 4.0 * a * P_S)) / (2.0 * a)
    assert after['x'] == 0.0 and after['contact'] == 1                   # still held
    assert after['q_a'] == pytest.approx(q, rel=1e-3)
    assert after['q_b'] == pytest.approx(q, rel=1e-3)
    assert after['p_a'] == pytest.approx(P_S - RG * P.lambda_A * q * q, rel=1e-4)
    assert after['p_b'] == pytest.approx(RG * P.lambda_B * q * q, rel=1e-3)
    assert after['p_a'] - after['p_b'] == pytest.approx(q / c, rel=1e-3)


@pytest.mark.parametrize('chamber', ['a', 'b'])
def test_external_leakage_gives_the_steady_pressures_of_the_continuity_equation(chamber):
    c = 2e-11
    r = simulate(_held_at_cap({'id': 'ext', 'target': 'plant', 'kind': 'external_leakage',
                               'chamber': chamber, 'start': 0.2, 'magnitude': c}))
    after = _at(r, 1.5)
    if chamber == 'a':
        # line A feeds the leak: P_S - rho g lA Q^2 = P_A = Q / C
        a = RG * P.lambda_A
        q = (-1.0 / c + math.sqrt(1.0 / c ** 2 + 4.0 * a * P_S)) / (2.0 * a)
        assert after['q_a'] == pytest.approx(q, rel=1e-3)
        assert after['p_a'] == pytest.approx(q / c, rel=1e-4)
        assert abs(after['q_b']) < 1e-9
    else:
        # chamber B has nothing to feed it: it drains to the tank pressure
        assert abs(after['p_b']) < 1.0 and after['p_a'] == pytest.approx(P_S, rel=1e-9)


def _steady_stroke_speed(c4, c5):
    """Speed toward x = 0 of eq. (5) = 0 with Q_A = -B_A v, Q_B = -B_B v (eq. (2) steady)."""
    def force(v):
        p_a = P_S - RG * P.lambda_A * (P.B_A * v) ** 2
        p_b = RG * P.lambda_B * (P.B_B * v) ** 2
        return -p_a * P.B_A + p_b * P.B_B - c4 * v - c5 * math.tanh(P.c6 * v)
    return brentq(force, -1.0, -1e-6, xtol=1e-12)


def test_friction_fault_changes_the_steady_speed_per_the_force_balance():
    healthy = simulate(load_scenario('paper'), duration=0.7)
    k = 1.3
    sc = dataclasses.replace(load_scenario('paper'), faults=read_faults(
        [{'id': 'fr', 'target': 'plant', 'kind': 'friction', 'start': 0.0, 'magnitude': k}]))
    faulty = simulate(sc, duration=0.7)
    v_h = _steady_stroke_speed(P.c4, P.c5)
    v_f = _steady_stroke_speed(k * P.c4, k * P.c5)
    assert _at(healthy, 0.6)['v'] == pytest.approx(v_h, rel=5e-3)
    assert _at(faulty, 0.6)['v'] == pytest.approx(v_f, rel=5e-3)
    assert abs(v_f) < 0.9 * abs(v_h)


def test_supply_drop_limits_the_prv_outlet_to_the_fraction():
    sc = dataclasses.replace(load_scenario('paper'), faults=read_faults(
        [{'id': 'sd', 'target': 'plant', 'kind': 'supply_drop', 'start': 1.5, 'duration': 1.0,
          'magnitude': 0.6}]))
    r = simulate(sc, duration=3.0)
    assert _at(r, 1.49)['p_prv'] == pytest.approx(P_S, rel=1e-9)
    assert _at(r, 2.49)['p_prv'] == pytest.approx(0.6 * P_S, rel=1e-9)   # 50 tau later
    assert _at(r, 1.5 + 0.02)['p_prv'] == pytest.approx(
        P_S * (0.6 + 0.4 * math.exp(-1.0)), rel=1e-3)                      # first-order lag
    assert _at(r, 3.0)['p_prv'] == pytest.approx(P_S, rel=1e-6)           # recovered
    assert np.all(r.commands['prv_setpoint'] == P_S)                      # command unchanged


def test_bdcv_stuck_freezes_the_spool_where_it_is():
    # reversal: u = 0 at 0.5 s; stuck at 0.502 s while the spool is on its way to 0
    sc = dataclasses.replace(load_scenario('reversal'), faults=read_faults(
        [{'id': 'st', 'target': 'plant', 'kind': 'bdcv_stuck', 'start': 0.502,
          'duration': 1.0}]))
    emu = RigEmulator(scenario=sc)
    healthy = RigEmulator(scenario=load_scenario('reversal'))
    spool, spool_h, labels = [], [], []
    for _ in range(2000):
        emu.tick()
        healthy.tick()
        spool.append(emu.rig.state.spool)
        spool_h.append(healthy.rig.state.spool)
        labels.append(emu.fault_status()[0].active)
    spool, spool_h = np.array(spool), np.array(spool_h)
    frozen = spool[502:1502]                                  # ticks 503 .. 1502 (0.503 s ..)
    assert np.all(frozen == spool[501]) and 0.5 < spool[501] < 0.8
    assert np.array_equal(spool[:502], spool_h[:502])
    assert spool[1999] == pytest.approx(-1.0, abs=1e-6)      # released: follows u = -1 again
    k = np.arange(1, 2001)
    assert np.array_equal(labels, (k >= 502) & (k < 1502))
