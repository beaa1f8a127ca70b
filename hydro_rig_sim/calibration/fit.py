"""Least-squares fit of named RigParameters to a recording (scipy.optimize.least_squares).

Unknowns are scaled, theta_j = value_j / scale_j with scale_j = the starting value (or, for a
start at 0, a thousandth of the parameter's finite range, else 1), and bounded by the
parameter's declared bounds. Residuals: simulated minus recorded sensor reading on the grid
points of the window, per signal divided by that signal's standard deviation over the window
(so P_A, P_B, Q_A, Q_B count alike whatever their units). A trial point that the parameters
refuse (ParameterError) or on which the model diverges gets a flat penalty residual, which the
trust region treats as a failed step.

Because the post-impact oscillation makes the cost multimodal in the parameters that set its
frequency, the window is grown in stages (an eighth, a quarter, half, all of it; each stage
starts from the previous optimum): the first stage sees only a few periods, where a frequency
error of tens of per cent is still a phase error of less than half a period.

Uncertainty (1 sigma) from the Jacobian at the optimum: cov = s^2 (J^T J)^-1 with
s^2 = sum(r^2) / (m - n), the textbook estimate for independent residuals of equal variance
(e.g. Seber & Wild, *Nonlinear Regression*, 1989, sec. 2.1).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from hydro_rig_sim.errors import ModelDivergedError, ParameterError
from hydro_rig_sim.model import RigParameters

from .recording import FITTED_SIGNALS
from .replay import Replayer

#: Fractions of the window fitted in turn (continuation over the window length).
STAGES = (0.125, 0.25, 0.5, 1.0)
#: Relative finite-difference step on the scaled unknowns (the impact location and the
#: integrator's step-splitting rules make the residual piecewise smooth at finer scales).
DIFF_STEP = 1e-4
PENALTY = 1e3
MIN_POINTS = 10


@dataclass
class FitResult:
    """Fitted values, 1-sigma uncertainties and the residuals before and after."""

    names: tuple
    start: dict
    values: dict
    sigma: dict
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
    """The names as a tuple; ParameterError for an unknown or repeated one."""
    known = {f.name for f in dataclasses.fields(RigParameters)}
    out = []
    for name in names:
        if name not in known:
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
        self.replayer = Replayer(recording, n_out=k1 + 1)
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
        sim = self.replayer.simulate(params)
        stop = self.k1 if end is None else end
        return {s: sim[s][self.k0:stop + 1] - self.data[s][:stop + 1 - self.k0]
                for s in self.signals}

    def residuals(self, theta, end: int) -> np.ndarray:
        self.evaluations += 1
        length = sum(int(np.isfinite(self.data[s][:end + 1 - self.k0]).sum())
                     for s in self.signals)
        try:
            err = self.errors(self.params(theta), end)
        except (ParameterError, ModelDivergedError):
            return np.full(length, PENALTY)
        parts = [(e[np.isfinite(e)]) / self.norm[s] for s, e in err.items()]
        return np.concatenate(parts)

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
    for frac in STAGES:
        end = k0 + max(MIN_POINTS, int(round(frac * (k1 - k0))))
        end = min(end, k1)
        res = least_squares(prob.residuals, theta, bounds=(prob.lower, prob.upper),
                            x_scale=1.0, diff_step=DIFF_STEP, args=(end,), method='trf')
        theta = res.x
        if progress is not None:
            progress(frac, prob.params(theta), res)
    params = prob.params(theta)
    rms_after, cost_after = prob.rms(params)
    sigma, corr = _uncertainty(res.jac, res.fun, prob.scale)
    return FitResult(names, {n: getattr(base, n) for n in names},
                     {n: getattr(params, n) for n in names},
                     dict(zip(names, sigma)), corr, rms_before, rms_after, cost_before,
                     cost_after, params, prob.size, prob.evaluations, res.message)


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
