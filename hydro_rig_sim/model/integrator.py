"""
Fixed-step integrator for the hybrid plant: a W-method with impact events.

Step: ROS2, the two-stage Rosenbrock-W method of Verwer et al. (1999),
    W k1 = f(y_n),  W k2 = f(y_n + h k1) - 2 k1,  y_n+1 = y_n + h (3/2 k1 + 1/2 k2),
    W = I - gamma h J,  gamma = 1 +- 1/sqrt(2).
It is second order for ANY matrix J (a W-method) and L-stable for the part of the
dynamics J captures. J (jacobian.py) is the stiff diagonal of plant.stiff_diagonal (the
tanh Coulomb friction near v = 0, about -4e6 1/s, the throttled Darcy losses, the valve
lags) plus the oil-spring oscillator blocks (line/chamber and chamber/piston couplings of
eqs. (1), (2), (5)). With those blocks implicit the step is no longer limited by the
stability of the oil-spring modes (< 3e3 rad/s) but by accuracy: RigParameters.validate
keeps omega_max*dt <= 0.3; benchmarks/bench_model.py measures the error against Radau.

gamma: 1 + 1/sqrt(2) on stiff steps (h * |a stiff diagonal entry| > STIFF_LIMIT), where it
tolerates a J that is off by a factor up to about 3; 1 - 1/sqrt(2) on the others, whose
stability function damps a lightly damped oscillation about 1000x less (|R(iy)|^2 = 1 -
0.007 y^4 instead of 1 - 8.5 y^4), which keeps the decaying post-impact P_A oscillation.

W is frozen: built and LU-factorised (Gaussian elimination without pivoting that skips zero
entries; W's structure, a dissipative diagonal and a tree of sign-skew couplings, keeps
every pivot >= 1) at the start of every advance() call and again whenever the step size,
gamma, the sparsity pattern (contact, cavitation, ports) or, by more than REFRESH_DRIFT / h,
a stiff diagonal entry changes. A step then costs two right-hand sides and two sparse
triangular solves.

Substeps: while the piston slides through the tanh zone of eq. (6) (STICTION_SUBSTEPS),
while it is free within BOUNCE_ZONE of a cap (the bounce train, BOUNCE_SUBSTEPS) and for
the rest of a step in which an impact happened (IMPACT_SUBSTEPS).

Events (eq. 7): a step that would take x out of [0, L] is located on the cubic
Hermite interpolant of (x, v) by bisection, redone up to the impact instant,
x is set to the cap, v+ = -beta v- is applied and the rest of the step is
integrated. Arrivals slower than v_rest are landings, not reported as impacts.
Once the rebound speed is below v_rest while the hydraulic force pushes into the
cap, the piston is held there (x fixed, v = 0); it is released at the first step
end where that force no longer pushes into the cap.

Stick-slip (friction_model 1, friction.py): one more held mode, STUCK (x fixed, v = 0
anywhere in the stroke), entered and left at (sub)step ends by stick_slip_mode: a free
piston inside Karnopp's velocity window (or whose velocity changed sign within the
sub-step's flight) sticks if the static friction can hold it, and a stuck one breaks away
once the net force exceeds it. Like the cap hold, STUCK drops the x and v couplings from J.
"""
import math

from numba import njit
import numpy as np

from .friction import breaks_away, static_friction, sticks
from .jacobian import couplings, structure_key
from .piston import rebound_velocity
from .plant import net_force, physical_value, ports_open, rhs, stiff_diagonal
from .state import N_COLUMNS, N_STATES, QA, QB, S, SAMPLED_INDEX, V, X

STUCK = 3   # plant.Contact.STUCK (an int constant for the compiled code)
GAMMA_ROBUST = 1.0 + 1.0 / math.sqrt(2.0)     # stiff steps: stable for a J off by up to ~3x
GAMMA_ACCURATE = 1.0 - 1.0 / math.sqrt(2.0)   # other steps: ~1000x less damping of oscillations
STIFF_LIMIT = 0.5   # a step is stiff when h * |stiff diagonal entry| exceeds this
MAX_EVENTS_PER_STEP = 64   # impacts plus post-impact substeps within one step
BOUNCE_SUBSTEPS = 16
IMPACT_SUBSTEPS = 8   # for the rest of a step in which an impact happened
BOUNCE_ZONE = 5e-4   # m from a cap within which a free piston is integrated in substeps
STICTION_ZONE = 50.0       # |c6 v| below which eq. (6)'s tanh is far from saturated
STICTION_SUBSTEPS = 8
REFRESH_DRIFT = 0.25    # rebuild W once h * |change of a stiff diagonal entry| exceeds this
OK, DIVERGED = 0, 1


# Rows of the integration workspace (new_workspace): one 2D array, so that compiled calls
# pass one array (a tuple of arrays costs reference counting on every call).
OUT, F, D, K1, D_USED, DINV, META, LV, UV, W, LP, LJ, UP, UJ = range(14)
_META_VALID, _META_H, _META_KEY, _META_GAMMA = 0, 1, 2, 3


@njit(cache=True)
def new_workspace():
    """
    Scratch of one integration: state-sized vectors and the frozen, factorised W.

    W (row W as N x N, after the LU also in CSR form: rows LP/LJ/LV and UP/UJ/UV, DINV)
    is reused while the step size, the sparsity pattern (contact, cavitation, ports) and,
    to within REFRESH_DRIFT / h, the stiff diagonal stay as they were when it was built;
    advance() rebuilds it at the start of every call.
    """
    return np.zeros((14, N_STATES * N_STATES + 1))


@njit(cache=True)
def _factorise(ws, y, contact, c, h, key, gamma):
    """Build W = I - gamma h J, LU-factorise it in place (no pivoting) and store it as CSR."""
    n = N_STATES
    w = ws[W, :n * n].reshape((n, n))
    couplings(y, contact, c, w)
    gh = -gamma * h
    for i in range(n):
        for j in range(n):
            if w[i, j] != 0.0:
                w[i, j] *= gh
        w[i, i] = 1.0 + gh * ws[D, i]
        ws[D_USED, i] = ws[D, i]
    for k in range(n - 1):
        inv = 1.0 / w[k, k]
        for i in range(k + 1, n):
            if w[i, k] != 0.0:
                m = w[i, k] * inv
                w[i, k] = m
                for j in range(k + 1, n):
                    if w[k, j] != 0.0:
                        w[i, j] -= m * w[k, j]
    nl = 0
    nu = 0
    for i in range(n):
        ws[LP, i] = nl
        for j in range(i):
            if w[i, j] != 0.0:
                ws[LJ, nl] = j
                ws[LV, nl] = w[i, j]
                nl += 1
        ws[UP, i] = nu
        for j in range(i + 1, n):
            if w[i, j] != 0.0:
                ws[UJ, nu] = j
                ws[UV, nu] = w[i, j]
                nu += 1
        ws[DINV, i] = 1.0 / w[i, i]
    ws[LP, n] = nl
    ws[UP, n] = nu
    ws[META, _META_VALID] = 1.0
    ws[META, _META_H] = h
    ws[META, _META_KEY] = key
    ws[META, _META_GAMMA] = gamma


@njit(cache=True, inline='always')
def _stale(ws, h, key, gamma):
    if (ws[META, _META_VALID] == 0.0 or ws[META, _META_H] != h or ws[META, _META_KEY] != key
            or ws[META, _META_GAMMA] != gamma):
        return True
    for i in range(N_STATES):
        if h * abs(ws[D, i] - ws[D_USED, i]) > REFRESH_DRIFT:
            return True
    return False


@njit(cache=True, inline='always')
def _solve(ws, row):
    """Solve W x = ws[row] in place with the stored LU factors."""
    n = N_STATES
    for i in range(1, n):
        acc = ws[row, i]
        for q in range(int(ws[LP, i]), int(ws[LP, i + 1])):
            acc -= ws[LV, q] * ws[row, int(ws[LJ, q])]
        ws[row, i] = acc
    for i in range(n - 1, -1, -1):
        acc = ws[row, i]
        for q in range(int(ws[UP, i]), int(ws[UP, i + 1])):
            acc -= ws[UV, q] * ws[row, int(ws[UJ, q])]
        ws[row, i] = acc * ws[DINV, i]


@njit(cache=True, inline='always')
def w_step(y, contact, p_set, u_cmd, c, h, ws):
    """One ROS2 W-method step of size h from y into ws[OUT]."""
    f = ws[F, :N_STATES]
    rhs(y, contact, p_set, u_cmd, c, f)
    stiff_diagonal(y, contact, c, ws[D, :N_STATES])
    key = structure_key(y, contact, c)
    stiffness = 0.0
    for i in range(N_STATES):
        stiffness = max(stiffness, h * abs(ws[D, i]))
    gamma = GAMMA_ROBUST if stiffness > STIFF_LIMIT else GAMMA_ACCURATE
    if _stale(ws, h, key, gamma):
        _factorise(ws, y, contact, c, h, key, gamma)
    for i in range(N_STATES):
        ws[K1, i] = f[i]
    _solve(ws, K1)
    out = ws[OUT, :N_STATES]
    for i in range(N_STATES):
        out[i] = y[i] + h * ws[K1, i]
    rhs(out, contact, p_set, u_cmd, c, f)
    for i in range(N_STATES):
        f[i] -= 2.0 * ws[K1, i]
    _solve(ws, F)
    for i in range(N_STATES):
        out[i] = y[i] + h * (1.5 * ws[K1, i] + 0.5 * f[i])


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
    """
    Integrate y (in place) over duration with constant commands.

    Steps are dt_max or shorter so that they divide duration, split into substeps in the
    tanh zone of eq. (6) (break-away, reversal) and in the bounce train near a cap (see the
    module docstring). Returns (contact, n_events, status); impacts are appended
    to events (rows beyond its length are counted but not stored). On DIVERGED,
    y holds the last finite state.
    """
    return advance_ws(y, contact, t, duration, p_set, u_cmd, c, dt_max, events, n_events,
                      new_workspace())


@njit(cache=True)
def advance_ws(y, contact, t, duration, p_set, u_cmd, c, dt_max, events, n_events, ws):
    """advance() with a caller's workspace (new_workspace()); W is rebuilt at the start."""
    n_steps = max(1, int(math.ceil(duration / dt_max - 1e-9)))
    h_step = duration / n_steps
    out = ws[OUT, :N_STATES]
    ws[META, _META_VALID] = 0.0
    t_step = t
    for _step in range(n_steps):
        n_sub = 1
        if contact == 0:
            if abs(c.c6 * y[V]) < STICTION_ZONE:
                n_sub = STICTION_SUBSTEPS
            elif y[X] < BOUNCE_ZONE or y[X] > c.L - BOUNCE_ZONE:
                n_sub = BOUNCE_SUBSTEPS
        h = h_step / n_sub
        for _sub in range(n_sub):
            v_flight = y[V]     # velocity at the start of the sub-step or of the flight
            remaining = h
            h_max = h
            for _ in range(MAX_EVENTS_PER_STEP):
                h_try = min(remaining, h_max)
                w_step(y, contact, p_set, u_cmd, c, h_try, ws)
                if not _finite(out):
                    return contact, n_events, DIVERGED
                if contact != 0 or (0.0 <= out[X] <= c.L):
                    y[:] = out
                    remaining -= h_try
                    if remaining <= 1e-9 * h:
                        break
                    continue
                cap = 0.0 if out[X] < 0.0 else c.L
                theta = locate_crossing(y[X], y[V], out[X], out[V], h_try, cap)
                h_e = theta * h_try
                w_step(y, contact, p_set, u_cmd, c, h_e, ws)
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
                v_flight = v_after
                hold = 1 if cap == 0.0 else 2
                if abs(v_after) < c.v_rest and pushes_into_cap(y, hold, c):
                    contact = hold
                    y[V] = 0.0
                # The next flight may be shorter than a step: resolve it in finer steps.
                h_max = h / IMPACT_SUBSTEPS
                if remaining <= 1e-9 * h:
                    break
            else:
                # Zeno guard: more impacts in one step than any physical bounce makes.
                contact = 1 if y[X] < 0.5 * c.L else 2
                y[V] = 0.0
            t_step += h
            if c.friction_model == 0.0:
                if contact != 0 and not pushes_into_cap(y, contact, c):
                    contact = 0
            else:
                contact = stick_slip_mode(y, contact, v_flight, c)
            if not ports_open(y[S], c):
                y[QA] = 0.0
                y[QB] = 0.0
    return contact, n_events, OK


@njit(cache=True)
def stick_slip_mode(y, contact, v_flight, c):
    """
    Mode at a (sub)step end with friction_model 1 (friction.py (F2), (F3)); may zero y[V].

    STUCK breaks away when |F_h| > F_s, onto the cap's hold if F_h pushes into the cap it
    sits on; a cap hold released below F_s sticks; a free piston inside Karnopp's window
    (or whose velocity changed sign since v_flight) sticks if |F_h| <= F_s.
    """
    f_h = net_force(y, c)
    f_s = static_friction(c.c5, c.stiction_ratio)
    if contact == STUCK:
        return break_away_mode(y, f_h, c) if breaks_away(f_h, f_s) else STUCK
    if contact != 0:
        if pushes_into_cap(y, contact, c):
            return contact
        return 0 if breaks_away(f_h, f_s) else STUCK
    if sticks(y[V], v_flight, f_h, f_s, c.v_stick):
        y[V] = 0.0
        return STUCK
    return 0


@njit(cache=True)
def break_away_mode(y, f_h, c):
    """Mode after breaking away from STUCK (F3): the hold of a cap F_h pushes into, else FREE."""
    if y[X] <= 0.0 and f_h < 0.0:
        return 1
    if y[X] >= c.L and f_h > 0.0:
        return 2
    return 0


@njit(cache=True)
def initial_contact(y, c):
    """
    Contact mode of a state at rest: held where the force pushes into a cap.

    With friction_model 1 also STUCK where the static friction holds it (friction.py).
    """
    if y[X] <= 0.0 and y[V] <= 0.0 and net_force(y, c) < 0.0:
        return 1
    if y[X] >= c.L and y[V] >= 0.0 and net_force(y, c) > 0.0:
        return 2
    if c.friction_model != 0.0 and sticks(y[V], y[V], net_force(y, c),
                                          static_friction(c.c5, c.stiction_ratio), c.v_stick):
        y[V] = 0.0
        return STUCK
    return 0


@njit(cache=True)
def write_sample(row, t, y, contact, c):
    """Fill row (state.SAMPLE_COLUMNS): t, the SAMPLED variables as reported, contact."""
    row[0] = t
    for j in range(len(SAMPLED_INDEX)):
        row[1 + j] = physical_value(y, SAMPLED_INDEX[j], c)
    row[N_COLUMNS - 1] = contact


@njit(cache=True)
def run_samples(y, contact, period, p_set, u_cmd, c, dt_max, samples, events):
    """
    Batch loop: sample k holds the state at t = k*period; commands k act on (k, k+1].

    samples has len(p_set) + 1 rows of state.N_COLUMNS. Returns (contact, n_events,
    status, rows_written).
    """
    n_events = 0
    ws = new_workspace()
    write_sample(samples[0], 0.0, y, contact, c)
    for k in range(p_set.shape[0]):
        contact, n_events, status = advance_ws(y, contact, k * period, period, p_set[k],
                                               u_cmd[k], c, dt_max, events, n_events, ws)
        if status != OK:
            return contact, n_events, status, k + 1
        write_sample(samples[k + 1], (k + 1) * period, y, contact, c)
    return contact, n_events, OK, p_set.shape[0] + 1
