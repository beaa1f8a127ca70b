"""Physics of the plant model against what eqs. (1)-(7) imply, not against stored output."""
from hydro_rig_sim.analysis import oscillation_peaks
from hydro_rig_sim.model import Contact, RigParameters
from hydro_rig_sim.scenarios import load_scenario, scenario_from_mapping
from hydro_rig_sim.simulation import simulate
import numpy as np
import pytest
from scipy.optimize import brentq

P = RigParameters.defaults()
SUPPLY = 1.1e6  # Pa, the paper scenario's PRV setpoint


def scenario(prv_points, bdcv_points, duration, **initial):
    return scenario_from_mapping({
        'name': 'test', 'duration': duration, 'initial_state': initial,
        'prv_setpoint': {'points': prv_points}, 'bdcv_command': {'points': bdcv_points}})


@pytest.fixture(scope='module')
def paper():
    return simulate(load_scenario('paper'), P, duration=6.0)


def steady_speed(p_s, p, reverse=False):
    """
    Steady stroke speed |v| from (1)-(6) with all derivatives zero (P_t = 0).

    Forward (toward x = 0): (1),(4) P_A = P_s - rho g lambda_A Q_A^2, P_B = rho g lambda_B Q_B^2,
    (2) Q_A = B_A |v|, Q_B = B_B |v|, (5),(6) P_A B_A = P_B B_B + c4 |v| + c5 tanh(c6 |v|).
    Reverse (BDCV swapped): the supplied chamber is B, the drained one A.
    """
    rg = p.rho * p.g
    (b_in, lam_in), (b_out, lam_out) = (p.B_A, p.lambda_A), (p.B_B, p.lambda_B)
    if reverse:
        (b_in, lam_in), (b_out, lam_out) = (b_out, lam_out), (b_in, lam_in)

    def balance(s):
        p_in = p_s - rg * lam_in * (b_in * s) ** 2
        p_out = rg * lam_out * (b_out * s) ** 2
        return p_in * b_in - p_out * b_out - p.c4 * s - p.c5 * np.tanh(p.c6 * s)

    return brentq(balance, 1e-6, 5.0, xtol=1e-14)


def test_steady_stroke_speed_matches_force_balance(paper):
    t, col = paper.t, paper.columns
    window = (t > 0.5) & (t < 0.85)
    s = steady_speed(SUPPLY, P)
    assert np.allclose(col['v'][window], -s, rtol=1e-4)
    assert np.allclose(col['q_a'][window], P.B_A * s, rtol=1e-4)      # (2) in steady state
    assert np.allclose(col['q_b'][window], P.B_B * s, rtol=1e-4)
    p_b = P.rho * P.g * P.lambda_B * (P.B_B * s) ** 2
    assert np.allclose(col['p_b'][window], p_b, rtol=1e-4)


def test_first_impact_near_paper_time(paper):
    first = paper.impacts[0]
    assert first.cap == 0.0 and first.v_before < 0
    assert abs(first.t - 0.92) < 0.005                     # Section IV: "around 0.92 sec"


def test_restitution_and_shrinking_impact_speeds(paper):
    train = [i for i in paper.impacts if i.t < paper.impacts[0].t + 0.01]
    assert len(train) >= 4
    for impact in paper.impacts:                            # eq. (7) at every impact
        assert impact.v_after == pytest.approx(-P.beta * impact.v_before, rel=1e-12)
    speeds = np.abs([i.v_before for i in train])
    # Each flight starts at beta*|v|, pressure and friction decelerate it: next <= beta*|v|.
    assert np.all(speeds[1:] <= P.beta * speeds[:-1] * (1 + 1e-9))
    assert np.all(speeds[1:] >= 0.5 * P.beta * speeds[:-1])  # but not absorbed by something else


def test_bouncing_ends_and_piston_rests_at_cap(paper):
    t, col = paper.t, paper.columns
    assert len(paper.impacts) < 100                         # no Zeno: finitely many events
    last = paper.impacts[-1].t
    assert last < 2.0
    # After the last impact, P_A's swings may lift the piston by nanometres at most
    # (arrivals slower than v_rest are landings, not impacts) ...
    assert col['x'][t > last + 1e-3].max() < 1e-8
    # ... and within half a second it rests on the cap for good.
    rest = t > last + 0.5
    assert np.all(col['contact'][rest] == Contact.CAP_0)
    assert np.all(col['x'][rest] == 0.0) and np.all(col['v'][rest] == 0.0)
    assert np.all((col['x'] >= 0.0) & (col['x'] <= P.L))
    assert col['x'][t > paper.impacts[0].t].max() < 1e-4   # the displacement oscillation dies out


def test_pressure_oscillation_after_impact_decays_slowly(paper):
    t_i = paper.impacts[0].t
    tp, amp = oscillation_peaks(paper.t, paper.columns['p_a'], t_i + 0.05)
    assert amp[0] > 5e5                                     # large excitation (> 5 bar)
    rates = []
    for lo in (0.1, 1.1, 2.6, 4.0):
        m = (tp >= t_i + lo) & (tp < t_i + lo + 0.5)
        rates.append(-np.polyfit(tp[m], np.log(amp[m]), 1)[0])
    # Quadratic (Darcy) damping vanishes with the flow amplitude: the decay rate keeps
    # falling, unlike an exponential decay whose rate is constant.
    assert all(r1 < 0.8 * r0 for r0, r1 in zip(rates, rates[1:]))
    assert rates[-1] > 0                                    # still decaying
    m = tp > t_i + 4.5
    assert amp[m][0] > 0.05 * amp[0]                        # still > 5 % after 4.5 s


def test_post_impact_frequency_is_the_line_chamber_resonance(paper):
    """
    Check P_A oscillates at about sqrt(E A_i / (rho l_A V_A)) / 2 pi.

    The oil column of line A against the compliance of chamber A (piston at x = 0).
    """
    from hydro_rig_sim.analysis import dominant_frequency
    t_i = paper.impacts[0].t
    f = dominant_frequency(paper.t, paper.columns['p_a'], t_i + 2.0, t_i + 4.0)
    e = P.bulk_modulus(SUPPLY)
    f_lc = np.sqrt(e * P.A_i / (P.rho * P.l_A * (P.L + P.alpha) * P.B_A)) / (2 * np.pi)
    assert f == pytest.approx(f_lc, rel=0.1)


def test_pressures_never_below_cavitation_floor(paper):
    for name in ('p_a', 'p_b'):
        assert paper.columns[name].min() >= P.P_v
    assert paper.columns['p_b'].min() == P.P_v              # chamber B does cavitate after impact


def test_closed_bdcv_freezes_piston_and_traps_pressures():
    r = simulate(scenario([[0, SUPPLY]], [[0, 1.0], [0.4, 0.0]], 1.5), P)
    t, col = r.t, r.columns
    moving = (t > 0.3) & (t < 0.4)
    assert np.all(col['v'][moving] < -0.2)
    shut = t >= 0.45
    assert np.all(col['q_a'][shut] == 0.0) and np.all(col['q_b'][shut] == 0.0)
    assert np.abs(col['v'][t >= 0.6]).max() < 1e-4
    assert np.ptp(col['x'][t >= 0.6]) < 2e-4               # tanh-friction creep only
    assert not r.impacts
    # Trapped: pressures hold (A stays pressurised) instead of draining to the tank.
    assert col['p_a'][-1] > 3e5 and np.ptp(col['p_a'][t >= 1.0]) < 0.2 * col['p_a'][-1]


def test_negative_command_drives_piston_toward_L():
    r = simulate(scenario([[0, SUPPLY]], [[0, -1.0]], 6.0, x=0.0), P)
    v = r.columns['v']
    # Slower than forward: line B's loss (lambda_B, 20x lambda_A) now limits the supply flow.
    window = (r.t > 1.0) & (r.t < 1.5)
    assert np.allclose(v[window], steady_speed(SUPPLY, P, reverse=True), rtol=1e-3)
    assert r.impacts and r.impacts[0].cap == P.L and r.impacts[0].v_before > 0
    assert r.columns['contact'][-1] == Contact.CAP_L and r.columns['x'][-1] == P.L
    # Supply now feeds B (Q_B < 0: into B), A drains to the tank (Q_A < 0: out of A).
    mid = (r.t > 0.3) & (r.t < 0.5)
    assert np.all(r.columns['q_b'][mid] < 0) and np.all(r.columns['q_a'][mid] < 0)


def test_throttling_slows_the_stroke():
    speeds = []
    for u in (1.0, 0.5, 0.25):
        r = simulate(scenario([[0, SUPPLY]], [[0, u]], 0.6), P)
        speeds.append(-r.columns['v'][-1])
    assert speeds[0] > speeds[1] > speeds[2] > 0


@pytest.mark.parametrize('seed', range(12))
def test_random_command_sequences_stay_physical(seed):
    rng = np.random.default_rng(seed)
    n = 30
    times = np.round(np.sort(rng.uniform(0, 1.5, n)), 4)
    times[0] = 0.0
    times = np.unique(times)
    prv = [[float(t), float(v)] for t, v in zip(times, rng.uniform(0, P.p_prv_max, len(times)))]
    u = rng.choice([-1.0, -0.3, 0.0, 0.02, 0.6, 1.0], len(times)) * rng.uniform(0.5, 1, len(times))
    bdcv = [[float(t), float(v)] for t, v in zip(times, u)]
    r = simulate(scenario(prv, bdcv, 1.5, x=float(rng.uniform(0, P.L))), P)
    data = np.column_stack(list(r.columns.values()))
    assert np.all(np.isfinite(data))
    assert np.all((r.columns['x'] >= 0) & (r.columns['x'] <= P.L))
    assert r.columns['p_a'].min() >= P.P_v and r.columns['p_b'].min() >= P.P_v
