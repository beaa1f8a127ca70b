"""
Least-squares fit of named RigParameters to a recording (scipy.optimize.least_squares).

Unknowns are scaled, theta_j = value_j / scale_j with scale_j = the starting value (or, for a
start at 0, a thousandth of the parameter's finite range, else 1), and bounded by the
parameter's declared bounds. Residuals: simulated minus recorded sensor reading on the grid
points of the window, per signal divided by that signal's standard deviation over the window
(so P_A, P_B, Q_A, Q_B count alike whatever their units). A trial point that the parameters
refuse (ParameterError) or on which the model diverges gets a flat penalty residual, which the
trust region treats as a failed step.

Because the post-impact oscillation makes the cost multimodal in the parameters that set its
frequency, the window is grown in stages from its start (FIRST_STAGE samples, then GROWTH
times longer each stage, lengths weighted by how fast P_A moves, each stage starting from the
previous optimum; see ``stage_ends``): a stage adds at most a few periods to what the previous
one fitted, so the phase error it meets stays below half a period even when the start is tens
of per cent off. The model runs to each stage's end only.

Uncertainty (1 sigma) from the Jacobian at the optimum: cov = s^2 (J^T J)^-1 with
s^2 = sum(r^2) / (m - n), the textbook estimate for independent residuals of equal variance
(e.g. Seber & Wild, *Nonlinear Regression*, 1989, sec. 2.1), inflated by (1 + rho)/(1 - rho)
for the residuals' lag-1 autocorrelation rho (the AR(1) effective sample size, e.g.
Bretherton et al., J. Climate 12, 1999, eq. 31): the residuals left by a model fitted to an
oscillation are far from independent from sample to sample. It misses the noise of the
*input*: the prescribed supply carries the P_PRV sensor's noise, which moves the stroke, the
impact instant and the phase of the oscillation; a line loss such as lambda_A is as sensitive
to a supply offset as to its own value (0.6 bar across line A: 1 kPa moves lambda_A by 1.6 %).
That part is propagated by a linearised Monte Carlo: NOISE_DRAWS seeded draws of white noise of
the recorded P_PRV's noise level (robust estimate from successive samples) are added to the
recorded supply, each gives d theta = -(J^T J)^-1 J^T dr (one model run each), and their
standard deviation is reported beside the Jacobian's term; the total is the root sum of squares.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math

from hydro_rig_sim.errors import ModelDivergedError, ParameterError
from hydro_rig_sim.model import RigParameters
import numpy as np
from scipy.optimize import least_squares

from .recording import FITTED_SIGNALS
from .replay import Replayer

#: Continuation over the window length: the first stage fits FIRST_STAGE samples, each next
#: one GROWTH times as many, the last the whole window.
FIRST_STAGE = 20
GROWTH = 1.3
#: Relative finite-difference step on the scaled unknowns (the impact location and the
#: integrator's step-splitting rules make the residual piecewise smooth at finer scales).
DIFF_STEP = 1e-4
#: Tolerances (scipy's xtol = ftol = gtol) of the intermediate stages and of the last one.
STAGE_TOL = 1e-3
FINAL_TOL = 1e-8
#: Draws and seed of the supply-noise propagation (see the module docstring).
NOISE_DRAWS = 16
NOISE_SEED = 20261214
#: Weight (per sqrt(residual)) that holds the unknowns near the start in the intermediate
#: stages: a direction the stage's data barely determine (the steady stroke fixes only a
#: combination of the line losses and the friction) does not drift; the last stage is free.
ANCHOR = 0.1
PENALTY = 1e3
MIN_POINTS = 10


@dataclass
class FitResult:
    """Fitted values, 1-sigma uncertainties and the residuals before and after."""

    names: tuple
    start: dict
    values: dict
    sigma: dict                # total 1 sigma: fit and supply-noise terms combined
    sigma_fit: dict            # s^2 (J^T J)^-1 part
    sigma_supply: dict         # propagated supply-noise part
    supply_noise: float        # P_PRV noise sigma estimated from the recording [Pa]
    correlation: np.ndarray
    rms_before: dict           # signal -> RMS of (simulated - recorded), SI
    rms_after: dict
    cost_before: float         # normalised RMS over all signals
    cost_after: float
    params: RigParameters
    points: int
    evaluations: int
    message: str


def check_names(names) -> tuple:
    """Return the names as a tuple; ParameterError for an unknown or repeated one."""
    known = {f.name for f in dataclasses.fields(RigParameters)}
    out = []
    for name in names:
        if name not in known:
            name = name if name.isprintable() else repr(name)
            raise ParameterError(f'--fit {name}: unknown parameter '
                                 f'(known: {", ".join(sorted(known))})')
        if name in out:
            raise ParameterError(f'--fit {name}: given twice')
        out.append(name)
    if not out:
        raise ParameterError('--fit: name at least one parameter')
    return tuple(out)


def _scale_and_bounds(name: str, value: float) -> tuple[float, float, float]:
    low, high = RigParameters.ranges().get(name, (-math.inf, math.inf))
    if value != 0.0:
        scale = abs(value)
    elif math.isfinite(low) and math.isfinite(high):
        scale = 1e-3 * (high - low)
    else:
        scale = 1.0
    return scale, low / scale, high / scale


class Problem:
    """The residual function of one recording, window and set of unknowns."""

    def __init__(self, recording, base: RigParameters, names, k0: int, k1: int):
        self.base, self.names = base, tuple(names)
        self.replayer = Replayer(recording)
        self.k0, self.k1 = k0, k1
        self.signals = [s for s in FITTED_SIGNALS if s in recording.signals]
        self.data, self.norm = {}, {}
        for s in self.signals:
            seg = recording.signals[s][k0:k1 + 1]
            ok = np.isfinite(seg)
            std = float(np.std(seg[ok])) if ok.sum() > 1 else 0.0
            self.data[s] = seg
            self.norm[s] = std if std > 0 else 1.0
        self.size = int(sum(np.isfinite(self.data[s]).sum() for s in self.signals))
        if self.size < MIN_POINTS:
            raise ParameterError(f'--window: only {self.size} samples to fit in the window')
        scales = [_scale_and_bounds(n, getattr(base, n)) for n in self.names]
        self.scale = np.array([s[0] for s in scales])
        self.lower = np.array([s[1] for s in scales])
        self.upper = np.array([s[2] for s in scales])
        self.theta0 = np.array([getattr(base, n) for n in self.names]) / self.scale
        self.evaluations = 0

    def params(self, theta) -> RigParameters:
        return self.base.replace(**dict(zip(self.names, map(float, theta * self.scale))))

    def errors(self, params: RigParameters, end: int | None = None) -> dict:
        """{signal: simulated - recorded over [k0, end]} (NaN where nothing was recorded)."""
        stop = self.k1 if end is None else end
        sim = self.replayer.simulate(params, stop)
        return {s: sim[s][self.k0:stop + 1] - self.data[s][:stop + 1 - self.k0]
                for s in self.signals}

    def residuals(self, theta, end: int, anchor=None, weight: float = 0.0) -> np.ndarray:
        if weight > 0.0:
            return np.concatenate([self.residuals(theta, end), weight * (theta - anchor)])
        self.evaluations += 1
        length = sum(int(np.isfinite(self.data[s][:end + 1 - self.k0]).sum())
                     for s in self.signals)
        try:
            err = self.errors(self.params(theta), end)
        except (ParameterError, ModelDivergedError):
            return np.full(length, PENALTY)
        parts = [(e[np.isfinite(e)]) / self.norm[s] for s, e in err.items()]
        return np.concatenate(parts)

    def autocorrelation_factor(self, fun) -> float:
        """(1 + rho) / (1 - rho) of the pooled lag-1 autocorrelation of each signal's residuals."""
        num = den = 0.0
        start = 0
        for s in self.signals:
            count = int(np.isfinite(self.data[s]).sum())
            r = fun[start:start + count]
            start += count
            num += float(r[1:] @ r[:-1])
            den += float(r @ r)
        rho = min(max(num / den if den > 0 else 0.0, 0.0), 0.99)
        return (1.0 + rho) / (1.0 - rho)

    def supply_spread(self, theta, fun, jac, noise: float) -> np.ndarray:
        """Return the spread (std) of d theta over NOISE_DRAWS supply-noise draws, scaled."""
        if not noise > 0:
            return np.zeros(len(theta))
        rng = np.random.default_rng(NOISE_SEED)
        saved = self.replayer.supply.copy()
        steps = []
        try:
            for _ in range(NOISE_DRAWS):
                draw = noise * rng.standard_normal(len(saved) + 1)
                self.replayer.supply[:] = saved + self.replayer.held_supply(draw)
                dr = self.residuals(theta, self.k1) - fun
                steps.append(-np.linalg.lstsq(jac, dr, rcond=None)[0])
        finally:
            self.replayer.supply[:] = saved
        return np.std(np.array(steps), axis=0, ddof=1)

    def rms(self, params: RigParameters) -> tuple[dict, float]:
        err = self.errors(params)
        per = {s: float(np.sqrt(np.nanmean(e ** 2))) for s, e in err.items()}
        total = math.sqrt(sum((per[s] / self.norm[s]) ** 2 for s in per) / len(per))
        return per, total


def fit(recording, base: RigParameters, names, k0: int, k1: int,
        progress=None) -> FitResult:
    """Fit ``names`` over grid points [k0, k1] starting from ``base``."""
    names = check_names(names)
    prob = Problem(recording, base, names, k0, k1)
    rms_before, cost_before = prob.rms(base)
    theta = np.clip(prob.theta0, prob.lower, prob.upper)
    res = None
    ends = stage_ends(k0, k1, recording.signals['p_a'])
    anchor = theta.copy()
    for end in ends:
        final = end == ends[-1]
        tol = FINAL_TOL if final else STAGE_TOL
        weight = 0.0 if final else ANCHOR * math.sqrt(end + 1 - k0)
        res = least_squares(prob.residuals, theta, bounds=(prob.lower, prob.upper),
                            x_scale=1.0, diff_step=DIFF_STEP, method='trf',
                            args=(end, anchor, weight), xtol=tol, ftol=tol, gtol=tol)
        theta = res.x
        if progress is not None:
            progress(end, prob.params(theta), res)
    params = prob.params(theta)
    rms_after, cost_after = prob.rms(params)
    sigma_fit, corr = _uncertainty(res.jac, res.fun, prob.scale)
    sigma_fit = sigma_fit * math.sqrt(prob.autocorrelation_factor(res.fun))
    noise = supply_noise(recording.signals['p_prv'])
    sigma_supply = prob.supply_spread(theta, res.fun, res.jac, noise) * prob.scale
    sigma = np.hypot(sigma_fit, sigma_supply)
    return FitResult(names, {n: getattr(base, n) for n in names},
                     {n: getattr(params, n) for n in names},
                     dict(zip(names, sigma)), dict(zip(names, sigma_fit)),
                     dict(zip(names, sigma_supply)), noise, corr, rms_before, rms_after,
                     cost_before, cost_after, params, prob.size, prob.evaluations, res.message)


def supply_noise(p_prv: np.ndarray) -> float:
    """
    Robust estimate of the P_PRV sensor's white noise sigma [Pa] from successive samples.

    1.4826 MAD(diff) / sqrt(2): the signal itself contributes little to the differences at the
    sample rate, so this is the noise (an upper estimate where the supply moves fast).
    """
    d = np.diff(p_prv[np.isfinite(p_prv)])
    if len(d) < 2:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(2.0))


def stage_ends(k0: int, k1: int, p_a: np.ndarray | None = None) -> list:
    """
    Return the last grid index of each stage: FIRST_STAGE samples, then GROWTH times more.

    "More" is counted in samples weighted by how fast the recorded P_A moves (1 + its
    5-sample-mean change over the window's median change): a stage reaches only a little way
    past a sudden event (the impact) however long the quiet stroke before it was.
    """
    weight = np.ones(k1 + 1 - k0)
    if p_a is not None and k1 - k0 > 10:
        seg = p_a[k0:k1 + 1]
        seg = np.where(np.isfinite(seg), seg, np.nanmean(seg))
        change = np.abs(np.diff(np.convolve(seg, np.ones(5) / 5, mode='same'), prepend=seg[0]))
        typical = np.median(change)
        if typical > 0:
            weight = 1.0 + change / typical
    progress = np.cumsum(weight)
    ends = []
    end = min(k0 + FIRST_STAGE, k1)
    while end < k1:
        ends.append(end)
        target = GROWTH * progress[end - k0]
        end = max(end + 1, k0 + int(np.searchsorted(progress, target)))
    return ends + [k1]


def _uncertainty(jac, fun, scale) -> tuple[np.ndarray, np.ndarray]:
    """1-sigma of the unscaled parameters and their correlation matrix (NaN: not determined)."""
    m, n = jac.shape
    s2 = float(fun @ fun) / max(1, m - n)
    jtj = jac.T @ jac
    try:
        cov = s2 * np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        cov = np.full((n, n), np.nan)
    diag = np.diag(cov)
    sigma = np.where(diag >= 0, np.sqrt(np.abs(diag)), np.nan)
    with np.errstate(invalid='ignore', divide='ignore'):
        corr = cov / np.outer(sigma, sigma)
    return sigma * scale, corr
