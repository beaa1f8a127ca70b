"""
Drive the compiled model with a recording: the supply and the BDCV as recorded.

Two ways to give the model its supply pressure P_s of eq. (1) (``--supply``):

``recorded`` (the paper's way, Section V: the measured P_PRV as the supply). The recorded
P_PRV is the sensor's low-pass output of P_s plus white noise. It is treated as a *noisy
input*: P_s is estimated by a Whittaker smoother (penalised least squares, Eilers, "A perfect
smoother", Anal. Chem. 75, 2003, 3631) that models the sensor's first-order lag exactly,
    minimise |y - z|^2 + lam |D3 U y|^2,   P_s = U y,
z the recorded samples, y the sensor's noise-free output, U the inverse of the sensor filter
(a bidiagonal matrix) and D3 third differences; lam by generalised cross-validation (Craven &
Wahba, Numer. Math. 31, 1979, 377): the lam on a grid of log10(lam) that minimises
n |y - z|^2 / (n - gamma tr S)^2, S = (I + lam (D3 U)^T D3 U)^-1, with tr S estimated from
seeded random +-1 probes (Hutchinson, Commun. Stat. Simul. 18, 1989, 1059) and gamma = 1.4
against GCV's tendency to undersmooth (Kim & Gu, J. R. Stat. Soc. B 66, 2004, 337). Over
the fitted window (and WINDOW_MARGIN samples each side) a second smoother, with first
differences (a constant where the data show no change) and its own lam, replaces the first
(blended in over the first half of the margin): one lam for the whole recording is set by
the supply's fast rise at the start (doc/calibration.md, Methods). P_s is then prescribed
as a ramp between the grid points: the replay runs the lag
model with its time constant set to RAMP_TAU and, over (t_k, t_k+1], the setpoint that takes
the lag from P_s[k] exactly to P_s[k+1] (an exponential segment that is within 1.3 % of the
straight line), so no hold adds a half-sample delay. The smoother is linear for a fixed lam,
so the effect of the input's noise on the fit can be propagated (problem.py).

``command``: the model runs the PRV itself (its ``prv_model``, lag or dynamic, with its
parameters) from the recorded setpoint command ``prv/command``, so the PRV's parameters
enter the fit; the recorded P_PRV is then fitted like P_A and P_B.

``replay`` is a Python loop that calls the model's compiled ``integrator.advance_ws`` once per
grid interval: the call that the batch bag writer's compiled loop (``integrator.run_samples``)
makes per tick. Each call integrates a whole sample period (all its substeps and events) in
compiled code, so what the loop adds per interval is a few Python statements: the call and the
copy of one output row. ``hydro_rig calibrate`` prints its fit's time and number of model
runs. Compiling the loop would no longer risk a stale integrator (numba_cache.py keys numba's
on-disk cache on every source file of the package, so no code compiled before a change is
loaded after it); what it would save has not been measured. The simulated signals then pass
through the emulated sensors' first-order low-pass (the bag does not carry the bandwidth;
the default transmitters' is used), so that model and recording are compared behind the same
sensor dynamics.

Fine steps over the fitted window (``fine_from``): the integrator's discrete decisions (the
substeps near a cap and after an impact, the hold at the cap and its release) make the replay
jump, as a function of the parameters, by amounts of the order of its truncation error. At
the model's step the fitted cost is rough at the scale of the least-squares difference step
(in the tested case, second differences of the chi-square of about 80 over 0.5 um of piston
shift), which stalled the fit along the valley where the piston shift and lambda_A trade the
impact instant. At a quarter of the step that roughness is 20 times smaller, and the replay
differs from a noise-free recording made at the model's step by at most 0.21 of the sensor
noise (RMS over the window) at the true parameters.
"""

from __future__ import annotations

import math

from hydro_rig_sim.errors import ModelDivergedError, ParameterError
from hydro_rig_sim.model import RigParameters, RigState
from hydro_rig_sim.model.integrator import advance_ws, initial_contact, new_workspace, OK
from hydro_rig_sim.model.parameters import PRV_LAG
from hydro_rig_sim.model.plant import Coefficients
from hydro_rig_sim.model.rig import check_state, default_initial_state
from hydro_rig_sim.model.state import EVENT_COLUMNS, PA, PB, PS, QA, QB, X
from hydro_rig_sim.sensors import default_sensor_parameters
import numpy as np
from scipy import sparse
from scipy.signal import lfilter
from scipy.sparse.linalg import splu

#: Columns of the replay output, in this order.
OUTPUTS = ('p_a', 'p_b', 'q_a', 'q_b', 'p_prv', 'x')
SUPPLY_MODES = ('recorded', 'command')
#: The samples the initial pressures are taken from (Replayer.initial_offset), in this order.
INITIAL_SIGNALS = ('p_a', 'p_b', 'p_prv')
#: Time constant of the lag that ramps the prescribed supply, in sample periods.
RAMP_TAU = 4.0
#: Order of the smoother's differences (the window's own smoother: LOCAL_ORDER); the range
#: and grid step of log10(lam) that GCV searches; the seeded random probes of the trace
#: estimate; GCV's gamma.
SMOOTH_ORDER = 3
LOG_LAM_RANGE = (-3.0, 12.0)
LOG_LAM_STEP = 0.25
TRACE_PROBES = 32
TRACE_SEED = 20261224
GCV_GAMMA = 1.4
#: Samples by which the window's own smoother reaches beyond the fitted window.
WINDOW_MARGIN = 100
LOCAL_ORDER = 1
#: Steps per model step over a fitted window (``fine_from``, see Replayer.simulate).
FINE_STEPS = 4


def replay(y, contact, period, targets, u_cmd, c, dt_max, n_out, out, events, reset,
           shift=(-1, 0.0), fine_from=None):
    """
    Advance y over n_out - 1 grid intervals; out[k] = (P_A, P_B, Q_A, Q_B, P_s, x) at t_k.

    targets[k] (PRV setpoint) and u_cmd[k] act on (t_k, t_k+1]; with ``reset`` (a prescribed
    supply) P_s is set to reset[k] at t_k; shift = (k, x) puts a free piston at x at t_k
    (kept within [0, L]); from grid index ``fine_from`` on the step is dt_max / FINE_STEPS.
    Returns (status, rows_written).
    """
    n_events = 0
    ws = new_workspace()
    out[0] = (y[PA], y[PB], y[QA], y[QB], y[PS], y[X])
    step = dt_max
    for k in range(n_out - 1):
        if reset is not None:
            y[PS] = reset[k]
        if k == shift[0] and contact == 0:
            y[X] = min(max(shift[1], 0.0), c.L)
        if fine_from is not None and k == max(fine_from, 0):
            step = dt_max / FINE_STEPS
        contact, n_events, status = advance_ws(y, contact, k * period, period, targets[k],
                                               u_cmd[k], c, step, events, n_events, ws)
        if status != OK:
            return status, k + 1
        out[k + 1] = (y[PA], y[PB], y[QA], y[QB], y[PS], y[X])
    # chamber.physical_pressure: the pressure states below the cavitation floor read as it.
    np.maximum(out[:n_out, :2], c.P_v, out=out[:n_out, :2])
    np.maximum(out[:n_out, 4], c.P_v, out=out[:n_out, 4])
    return OK, n_out


def initial_state(recording, params: RigParameters) -> tuple[RigState, str]:
    """
    Return the model state at the replay's start from the samples there, and where x came from.

    P_A, P_B, P_PRV (and Q_A, Q_B when recorded, else 0) from the first samples; pressures
    below the cavitation floor are raised to it. x, v from ``ground_truth/piston`` if the bag
    has it, else the scenarios' start: at rest at x = L. The spool is taken as settled at the
    first BDCV command.
    """
    sig = recording.signals

    def first(name, default=0.0):
        value = sig[name][recording.start] if name in sig else default
        return float(value) if np.isfinite(value) else default

    p = [max(first(name), params.P_v) for name in ('p_a', 'p_b', 'p_prv')]
    if recording.piston is not None:
        x = min(max(recording.piston[0], 0.0), params.L)
        v, where = recording.piston[1], 'x, v from ground_truth/piston'
    else:
        x, v, where = params.L, 0.0, 'x = L, v = 0 assumed (no ground truth in the bag)'
    state = default_initial_state(params)._replace(
        x=x, v=v, p_a=p[0], p_b=p[1], p_prv=p[2], q_a=first('q_a'), q_b=first('q_b'),
        spool=float(recording.bdcv[recording.start]))
    check_state(state, params)
    return state, where


def sensor_filter(u: np.ndarray, gain: float) -> np.ndarray:
    """Apply the sensors' first-order low-pass y_k = y_k-1 + gain (u_k - y_k-1), y_0 = u_0."""
    return lfilter([gain], [1.0, gain - 1.0], u, zi=[(1.0 - gain) * u[0]])[0]


def unfilter_matrix(n: int, gain: float):
    """U, the inverse of sensor_filter as a sparse matrix: u = U y."""
    return sparse.diags([np.r_[1.0, np.full(n - 1, 1.0 / gain)],
                         np.full(n - 1, -(1.0 - gain) / gain)], [0, -1], format='csc')


def difference_noise(z: np.ndarray) -> float:
    """
    Robust white-noise sigma of a sampled signal from its third differences.

    For white noise e, var(D3 e) = 20 sigma^2; the median absolute deviation (x 1.4826) makes
    it robust to the few samples where the signal itself changes fast (an impact). The third
    difference removes a signal's local quadratic trend (a difference-based variance
    estimator, e.g. Hall, Kay & Titterington, Biometrika 77, 1990, 521).
    """
    d = np.diff(z[np.isfinite(z)], 3)
    if len(d) < 3:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(20.0))


def whittaker(z: np.ndarray, gain: float, sigma: float, order: int = SMOOTH_ORDER) -> tuple:
    """
    Return (U, solver of I + lam P, lam): the smoother of the module docstring for samples z.

    lam is chosen by GCV from z; ``sigma`` (the P_PRV noise estimated from the recording) only
    says whether there is noise to smooth (0: lam stays at its lowest).
    """
    n = len(z)
    unfilter = unfilter_matrix(n, gain)
    diff = sparse.eye(n, format='csc')
    for _ in range(order):
        diff = diff[1:] - diff[:-1]
    m = diff @ unfilter
    penalty, eye = (m.T @ m).tocsc(), sparse.eye(n, format='csc')
    lo, hi = LOG_LAM_RANGE
    lam, solver = 10.0 ** lo, splu((eye + 10.0 ** lo * penalty).tocsc())
    if sigma > 0 and n > order + 2:
        probes = np.random.default_rng(TRACE_SEED).choice([-1.0, 1.0], (n, TRACE_PROBES))
        best = math.inf
        for log_lam in np.arange(lo, hi + 1e-9, LOG_LAM_STEP):
            trial = splu((eye + 10.0 ** log_lam * penalty).tocsc())
            residual = trial.solve(z) - z
            # Hutchinson's estimate of tr(S), S = (I + lam P)^-1 (the fit's degrees).
            trace = float(np.mean(np.sum(probes * trial.solve(probes), axis=0)))
            score = n * float(residual @ residual) / max(n - GCV_GAMMA * trace, 1.0) ** 2
            if score < best:
                best, lam, solver = score, 10.0 ** log_lam, trial
    return unfilter, solver, lam


class SupplySmoother:
    """
    The linear smoother from recorded P_PRV samples to the supply P_s (module docstring).

    With ``window`` = (i0, i1), indices into z of the fitted samples: over that span (widened
    by WINDOW_MARGIN each side) a second smoother (LOCAL_ORDER, its own lam) replaces the
    first with the weight ``weight`` (0 before the span, rising to 1 over half the margin).
    """

    def __init__(self, z: np.ndarray, gain: float, sigma: float, window=None):
        self.unfilter, self.solver, _ = whittaker(z, gain, sigma)
        lo, hi = window or (0, len(z))
        lo, hi = max(0, lo - WINDOW_MARGIN), min(len(z), hi + WINDOW_MARGIN)
        self.local, self.weight = None, np.ones(len(z))
        if (lo, hi) != (0, len(z)) and hi - lo > SMOOTH_ORDER + 2:
            self.weight[:lo] = 0.0
            if lo:
                self.weight[lo:] = np.clip(np.arange(1, len(z) - lo + 1) / (0.5 * WINDOW_MARGIN),
                                           0.0, 1.0)
            self.local = lo, hi, whittaker(z[lo:hi], gain, sigma, LOCAL_ORDER)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """Return the supply estimate from samples z (linear in z)."""
        z = np.asarray(z, dtype=float)
        out = self.unfilter @ self.solver.solve(z)
        if self.local is not None:
            lo, hi, (unfilter, solver, _) = self.local
            out[lo:hi] += self.weight[lo:hi] * (unfilter @ solver.solve(z[lo:hi]) - out[lo:hi])
        return out


class Replayer:
    """The recording's inputs prepared once; ``simulate(params)`` runs the replay."""

    def __init__(self, recording, supply: str = 'recorded', window=None):
        if supply not in SUPPLY_MODES:
            raise ParameterError(f'--supply {supply}: must be recorded or command')
        self.recording, self.mode = recording, supply
        bandwidth = {name: s.bandwidth_hz for name, s in default_sensor_parameters().items()}
        self.gain = {name: (1.0 if math.isinf(bandwidth[name]) else
                            1.0 - math.exp(-2.0 * math.pi * bandwidth[name] * recording.period))
                     for name in bandwidth}
        self.start = recording.start
        self.u_cmd = np.ascontiguousarray(recording.bdcv[self.start:-1], dtype=np.float64)
        raw = recording.supply()[self.start:]
        self.supply_noise = difference_noise(recording.signals['p_prv'])
        if supply == 'recorded':
            self.smoother = SupplySmoother(raw, self.gain['p_prv'], self.supply_noise, None if
                                           window is None else (window[0] - self.start,
                                                                window[1] + 1 - self.start))
            self.set_supply(self.smoother(raw))
        else:
            if recording.prv_command is None:
                raise ParameterError(
                    '--supply command: the bag has no prv/command (the PRV setpoint); record '
                    'it, or use --supply recorded')
            self.smoother = None
            self.targets = np.ascontiguousarray(recording.prv_command[self.start:-1])
        # Added to the initial P_A, P_B, P_PRV taken from the first samples (problem.py draws
        # their noise here in ``command`` mode).
        self.initial_offset = np.zeros(len(INITIAL_SIGNALS))
        self.out = np.zeros((recording.n, len(OUTPUTS)))
        self.events = np.zeros((256, EVENT_COLUMNS))

    def set_supply(self, supply: np.ndarray) -> None:
        """Prescribe the supply P_s at the grid points (``recorded`` mode): ramps between them."""
        a = math.exp(-1.0 / RAMP_TAU)
        self.supply = np.ascontiguousarray(supply, dtype=np.float64)
        self.targets = np.ascontiguousarray((supply[1:] - a * supply[:-1]) / (1.0 - a))

    def coefficients(self, params: RigParameters) -> Coefficients:
        """Return the compiled model's coefficients for this replay."""
        coeffs = Coefficients.from_parameters(params)
        if self.mode == 'recorded':      # the lag model ramps P_s (see the module docstring)
            coeffs = coeffs._replace(prv_model=float(PRV_LAG),
                                     tau_prv=RAMP_TAU * self.recording.period)
        return coeffs

    def simulate(self, params: RigParameters, end: int | None = None, shift=(-1, 0.0),
                 fine_from: int | None = None) -> dict:
        """
        {signal: array over grid points 0..end} as the sensors read it (NaN before start).

        'x' is the piston position (no sensor); shift = (grid index, x): see ``replay``.
        From grid index ``fine_from`` on (the fitted window) the model steps at params.dt /
        FINE_STEPS (see the module docstring).
        """
        end = self.recording.n - 1 if end is None else int(end)
        n_out = end + 1 - self.start
        state, _ = initial_state(self.recording, params)
        coeffs = self.coefficients(params)
        y = np.array(state, dtype=np.float64)
        for i, offset in zip((PA, PB, PS), self.initial_offset):
            y[i] = max(y[i] + offset, params.P_v)
        reset = None
        if self.mode == 'recorded':
            y[PS] = self.supply[0]
            reset = self.supply
            targets = self.targets
        else:
            targets = np.minimum(self.targets, params.p_prv_max)
        contact = initial_contact(y, coeffs)
        status, rows = replay(y, contact, self.recording.period, targets, self.u_cmd,
                              coeffs, params.dt, n_out, self.out, self.events, reset,
                              (shift[0] - self.start, float(shift[1])),
                              None if fine_from is None else int(fine_from) - self.start)
        if status != OK:
            t_fail = (self.start + rows) * self.recording.period
            raise ModelDivergedError(f'model state became non-finite near t = {t_fail:.4f} s '
                                     'of the replay')
        result = {}
        for i, name in enumerate(OUTPUTS):
            result[name] = np.full(end + 1, np.nan)
            result[name][self.start:] = (self.out[:n_out, i] if name == 'x' else
                                         sensor_filter(self.out[:n_out, i], self.gain[name]))
        return result
