"""Fixed-step integrator for the hybrid plant: a W-method with impact events.

Step: ROS2, the two-stage Rosenbrock-W method of Verwer et al. (1999),
    W k1 = f(y_n),  W k2 = f(y_n + h k1) - 2 k1,  y_n+1 = y_n + h (3/2 k1 + 1/2 k2),
    W = I - gamma h J,  gamma = 1 + 1/sqrt(2).
It is second order for ANY matrix J (a W-method) and L-stable for the part of
the dynamics J captures. J is the diagonal of the true Jacobian restricted to the
stiff terms (plant.stiff_diagonal): the tanh Coulomb friction near v = 0
(about -4e6 1/s), the throttled Darcy losses, the valve lags. So W is diagonal,
costs two right-hand sides per step, and the oil-spring modes (< 3e3 rad/s) are
integrated explicitly (omega*dt <= 0.1 is enforced by RigParameters.validate).

Events (eq. 7): a step that would take x out of [0, L] is located on the cubic
Hermite interpolant of (x, v) by bisection, redone up to the impact instant,
x is set to the cap, v+ = -beta v- is applied and the rest of the step is
integrated. Arrivals slower than v_rest are landings, not reported as impacts.
Once the rebound speed is below v_rest while the hydraulic force pushes into the
cap, the piston is held there (x fixed, v = 0); it is released at the first step
end where that force no longer pushes into the cap.
"""
import math

import numpy as np
from numba import njit

from hydro_rig_sim.model.piston import rebound_velocity
from hydro_rig_sim.model.plant import (N_STATES, PA, PB, PS, QA, QB, S, V, X, net_force,
                                       ports_open, rhs, stiff_diagonal, supply_pressure)
from hydro_rig_sim.model.chamber import physical_pressure

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
MAX_EVENTS_PER_STEP = 64
STICTION_ZONE = 50.0       # |c6 v| below which eq. (6)'s tanh is far from saturated
STICTION_SUBSTEPS = 8
EVENT_COLUMNS = 4   # t [s], cap position [m], v before [m/s], v after [m/s]
OK, DIVERGED = 0, 1
SAMPLE_COLUMNS = 10  # t, x, v, p_a, p_b, q_a, q_b, p_prv, spool, contact


@njit(cache=True)
def w_step(y, contact, p_set, u_cmd, c, h, out, f, d, k1):
    """One ROS2 W-method step of size h from y into out."""
    rhs(y, contact, p_set, u_cmd, c, f)
    stiff_diagonal(y, contact, c, d)
    for i in range(N_STATES):
        d[i] = 1.0 / (1.0 - GAMMA * h * d[i])  # inverse of W's diagonal
        k1[i] = f[i] * d[i]
        out[i] = y[i] + h * k1[i]
    rhs(out, contact, p_set, u_cmd, c, f)
    for i in range(N_STATES):
        k2 = (f[i] - 2.0 * k1[i]) * d[i]
        out[i] = y[i] + h * (1.5 * k1[i] + 0.5 * k2)


@njit(cache=True)
def _hermite(theta, x0, v0, x1, v1, h):
    t2 = theta * theta
    t3 = t2 * theta
    return ((2 * t3 - 3 * t2 + 1) * x0 + (t3 - 2 * t2 + theta) * h * v0
            + (-2 * t3 + 3 * t2) * x1 + (t3 - t2) * h * v1)


@njit(cache=True)
def locate_crossing(x0, v0, x1, v1, h, target):
    """Fraction theta in (0, 1] of the step at which x crosses target (bisection)."""
    inside = 1.0 if x0 - target >= 0.0 else -1.0
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if (_hermite(mid, x0, v0, x1, v1, h) - target) * inside >= 0.0:
            lo = mid
        else:
            hi = mid
    return hi


@njit(cache=True)
def _finite(y):
    for i in range(N_STATES):
        if not math.isfinite(y[i]):
            return False
    return True


@njit(cache=True)
def pushes_into_cap(y, contact, c):
    f = net_force(y, c)
    return f < 0.0 if contact == 1 else f > 0.0


@njit(cache=True)
def advance(y, contact, t, duration, p_set, u_cmd, c, dt_max, events, n_events):
    """Integrate y (in place) over duration with constant commands.

    Steps are dt_max or shorter so that they divide duration; while the piston
    slides through the tanh zone of eq. (6) (|c6 v| < STICTION_ZONE: break-away,
    reversal) a step is split into STICTION_SUBSTEPS, which keeps the method's
    second order there. Returns (contact, n_events, status); impacts are appended
    to events (rows beyond its length are counted but not stored). On DIVERGED,
    y holds the last finite state.
    """
    n_steps = max(1, int(math.ceil(duration / dt_max - 1e-9)))
    h_step = duration / n_steps
    out = np.empty(N_STATES)
    f = np.empty(N_STATES)
    d = np.empty(N_STATES)
    k1 = np.empty(N_STATES)
    t_step = t
    for _step in range(n_steps):
        n_sub = STICTION_SUBSTEPS if (contact == 0 and abs(c.c6 * y[V]) < STICTION_ZONE) else 1
        h = h_step / n_sub
        for _sub in range(n_sub):
            remaining = h
            for _ in range(MAX_EVENTS_PER_STEP):
                w_step(y, contact, p_set, u_cmd, c, remaining, out, f, d, k1)
                if not _finite(out):
                    return contact, n_events, DIVERGED
                if contact != 0 or (0.0 <= out[X] <= c.L):
                    y[:] = out
                    break
                cap = 0.0 if out[X] < 0.0 else c.L
                theta = locate_crossing(y[X], y[V], out[X], out[V], remaining, cap)
                h_e = theta * remaining
                w_step(y, contact, p_set, u_cmd, c, h_e, out, f, d, k1)
                if not _finite(out):
                    return contact, n_events, DIVERGED
                v_before = out[V]
                v_after = rebound_velocity(v_before, c.beta)
                out[X] = cap
                out[V] = v_after
                remaining -= h_e
                if abs(v_before) >= c.v_rest:          # slower arrivals are landings, not impacts
                    if n_events < events.shape[0]:
                        events[n_events, 0] = t_step + h - remaining
                        events[n_events, 1] = cap
                        events[n_events, 2] = v_before
                        events[n_events, 3] = v_after
                    n_events += 1
                y[:] = out
                hold = 1 if cap == 0.0 else 2
                if abs(v_after) < c.v_rest and pushes_into_cap(y, hold, c):
                    contact = hold
                    y[V] = 0.0
                if remaining <= 0.0:
                    break
            else:
                # Zeno guard: more impacts in one step than any physical bounce makes.
                contact = 1 if y[X] < 0.5 * c.L else 2
                y[V] = 0.0
            t_step += h
            if contact != 0 and not pushes_into_cap(y, contact, c):
                contact = 0
            if not ports_open(y[S], c):
                y[QA] = 0.0
                y[QB] = 0.0
    return contact, n_events, OK


@njit(cache=True)
def initial_contact(y, c):
    """Contact mode of a state at rest: held where the force pushes into a cap."""
    if y[X] <= 0.0 and y[V] <= 0.0 and net_force(y, c) < 0.0:
        return 1
    if y[X] >= c.L and y[V] >= 0.0 and net_force(y, c) > 0.0:
        return 2
    return 0


@njit(cache=True)
def write_sample(row, t, y, contact, c):
    row[0] = t
    row[1] = y[X]
    row[2] = y[V]
    row[3] = physical_pressure(y[PA], c.P_v)
    row[4] = physical_pressure(y[PB], c.P_v)
    row[5] = y[QA]
    row[6] = y[QB]
    row[7] = supply_pressure(y, c)
    row[8] = y[S]
    row[9] = contact


@njit(cache=True)
def run_samples(y, contact, period, p_set, u_cmd, c, dt_max, samples, events):
    """Batch loop: sample k holds the state at t = k*period; commands k act on (k, k+1].

    samples has len(p_set) + 1 rows of SAMPLE_COLUMNS. Returns (contact, n_events,
    status, rows_written).
    """
    n_events = 0
    write_sample(samples[0], 0.0, y, contact, c)
    for k in range(p_set.shape[0]):
        contact, n_events, status = advance(y, contact, k * period, period, p_set[k], u_cmd[k],
                                            c, dt_max, events, n_events)
        if status != OK:
            return contact, n_events, status, k + 1
        write_sample(samples[k + 1], (k + 1) * period, y, contact, c)
    return contact, n_events, OK, p_set.shape[0] + 1
