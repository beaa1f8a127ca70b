"""
Tight-tolerance stiff reference of the same hybrid equations (scipy Radau).

Same right-hand side (plant.rhs), same events and rules as integrator.py, but
integrated by scipy's Radau IIA with error control and exact event location. With
friction_model 1 the stuck mode's switches (friction.py) are events too: a free piston
sticks where max(|v| - v_stick, |F_h| - F_s) falls through 0, a stuck one breaks away where
|F_h| - F_s rises through 0.
Slow (well below real time): for the benchmark and the accuracy tests only.
"""
from __future__ import annotations

from hydro_rig_sim.model.friction import static_friction
from hydro_rig_sim.model.integrator import (break_away_mode, initial_contact, pushes_into_cap,
                                            STUCK)
from hydro_rig_sim.model.parameters import RigParameters
from hydro_rig_sim.model.plant import Coefficients, net_force, rhs_array
from hydro_rig_sim.model.state import Impact, N_STATES, PA, PB, QA, QB, RigState, S, V, X
import numpy as np
from scipy.integrate import solve_ivp

ATOL = np.array([1e-13, 1e-12, 1e-4, 1e-4, 1e-14, 1e-14, 1e-4, 1e-12, 1e-12, 1e-9])


def reference_run(params: RigParameters, initial: RigState, times: np.ndarray,
                  p_set: np.ndarray, u_cmd: np.ndarray, rtol: float = 1e-10):
    """
    Integrate with commands p_set[k], u_cmd[k] held on (times[k], times[k+1]].

    Returns (samples at ``times`` as an array of RigState rows, list of Impact).
    Pressures are the physical ones (cavity part clipped at P_v).
    """
    c = Coefficients.from_parameters(params)
    y = np.array(initial, dtype=float)
    contact = int(initial_contact(y, c))
    impacts: list[Impact] = []
    samples = np.empty((len(times), N_STATES))
    samples[0] = y
    # Merge sample intervals with identical commands into one integration segment.
    change = np.flatnonzero((np.diff(p_set) != 0) | (np.diff(u_cmd) != 0)) + 1
    bounds = np.concatenate(([0], change, [len(p_set)]))
    for k0, k1 in zip(bounds[:-1], bounds[1:]):
        t, t_end = times[k0], times[k1]
        first_step = None
        while t < t_end:
            sol = _segment(c, contact, y, t, t_end, p_set[k0], u_cmd[k0], rtol, first_step)
            inside = (times > t) & (times <= sol.t[-1])
            if inside.any():
                samples[inside] = sol.sol(times[inside]).T
            y = sol.y[:, -1].copy()
            t = sol.t[-1]
            first_step = 1e-8
            if sol.status != 1:
                continue
            which = [i for i, te in enumerate(sol.t_events) if len(te)][0]
            contact = _apply_event(which, y, contact, c, t, impacts)
    samples[:, PA] = np.maximum(samples[:, PA], params.P_v)
    samples[:, PB] = np.maximum(samples[:, PB], params.P_v)
    return samples, impacts


def _segment(c, contact, y, t0, t1, p_set, u_cmd, rtol, first_step):
    def fun(_t, yy):
        return rhs_array(yy, contact, p_set, u_cmd, c)

    events = []
    f_s = static_friction(c.c5, c.stiction_ratio)
    if contact == 0:
        hit_0 = lambda _t, yy: yy[X]                          # noqa: E731
        hit_l = lambda _t, yy: yy[X] - c.L                    # noqa: E731
        hit_0.terminal, hit_0.direction = True, -1
        hit_l.terminal, hit_l.direction = True, 1
        events += [hit_0, hit_l]
    elif contact == STUCK:
        away = lambda _t, yy: abs(net_force(yy, c)) - f_s     # noqa: E731
        away.terminal, away.direction = True, 1
        events.append(away)
    else:
        release = lambda _t, yy: net_force(yy, c)             # noqa: E731
        release.terminal, release.direction = True, (1 if contact == 1 else -1)
        events.append(release)
    closing = lambda _t, yy: abs(yy[S]) - c.spool_closed      # noqa: E731
    closing.terminal, closing.direction = True, -1
    events.append(closing)
    if contact == 0 and c.friction_model != 0.0:
        stick = lambda _t, yy: max(abs(yy[V]) - c.v_stick,    # noqa: E731
                                   abs(net_force(yy, c)) - f_s)
        stick.terminal, stick.direction = True, -1
        events.append(stick)
    return solve_ivp(fun, (t0, t1), y, method='Radau', rtol=rtol, atol=ATOL, events=events,
                     dense_output=True, first_step=first_step)


def _apply_event(which, y, contact, c, t, impacts):
    if which == (2 if contact == 0 else 1):                      # spool closed
        y[QA] = y[QB] = 0.0
        return contact
    if which == 3:                                               # stuck (friction.py (F2))
        y[V] = 0.0
        return STUCK
    if contact == STUCK:                                         # broke away (F3)
        return int(break_away_mode(y, net_force(y, c), c))
    if contact != 0:                                             # released from the cap
        return STUCK if c.friction_model != 0.0 else 0
    cap = 0.0 if which == 0 else c.L
    v_before = y[V]
    y[X] = cap
    y[V] = -c.beta * v_before
    if abs(v_before) >= c.v_rest:
        impacts.append(Impact(t, cap, v_before, y[V]))
    hold = 1 if cap == 0.0 else 2
    if abs(y[V]) < c.v_rest and pushes_into_cap(y, hold, c):
        y[V] = 0.0
        return hold
    return 0
