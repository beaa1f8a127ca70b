"""
Least-squares fit of named RigParameters to a recording (scipy.optimize.least_squares).

The residual function, its scaled unknowns (nuisance unknowns included) and the Jacobian's
steps: problem.py. This module drives it.

Global stage (no local minima): the post-impact oscillation makes the cost multimodal in the
parameters that set its frequency. The fit runs a continuation over the window length
(``stage_ends``: each stage adds at most a few oscillation periods, starting from the
previous optimum) from the given values; if its residual is not near the noise level
(mean squared normalised residual above ACCEPT_COST), again from the piston position at
SHIFT_STARTS and from each fitted parameter at MULTI_START_FACTORS times its start, and the
lowest final cost wins.

Uncertainty: uncertainty.py (Newey-West HAC sandwich from the Jacobian and the residuals)
plus a parametric bootstrap of the noise, input included (``Problem.refit_draws``); their
covariances are added (conservative: the sensor noise is counted twice, but it is the small
part).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import math

from hydro_rig_sim.errors import ParameterError, shown
from hydro_rig_sim.model import RigParameters
import numpy as np

from .problem import FINAL_TOL, NUISANCE_SCALE, Problem, STAGE_TOL
from .uncertainty import bandwidth, correlation, hac_covariance

FIRST_STAGE = 20
GROWTH = 1.3
ANCHOR = 0.1
MULTI_START_FACTORS = (0.5, 2.0)
#: The other starts are tried when the first fit's mean squared normalised residual exceeds
#: this (1 = the sensor noise alone; the input's noise adds to it).
ACCEPT_COST = 2.0
SHIFT_STARTS = (-5e-4, 5e-4)   # m: the piston position's other starts


@dataclass
class FitResult:
    """Fitted values, 1-sigma uncertainties, residuals and the diagnostics of the verdict."""

    names: tuple
    start: dict
    values: dict
    sigma: dict                # total 1 sigma: HAC and input-noise terms combined
    sigma_fit: dict            # HAC sandwich part
    sigma_supply: dict         # propagated input-noise part
    supply_noise: float        # P_PRV noise sigma estimated from the recording [Pa]
    correlation: np.ndarray
    rms_before: dict           # signal -> RMS of (simulated - recorded), SI
    rms_after: dict
    cost_before: float         # RMS of the noise-normalised residuals, all signals
    cost_after: float
    params: RigParameters
    evaluations: int
    message: str
    converged: bool = True
    noise: dict = field(default_factory=dict)       # signal -> sensor noise sigma (estimated)
    sensitivity: dict = field(default_factory=dict)  # name -> |d r / d ln value| (noise units)
    white: bool = True
    lag: int = 0
    effective_samples: float = 0.0
    # nuisance unknown -> (fitted change, 1 sigma): 'piston' at the window start [m], supply
    # 'level' over the window [Pa] (recorded supply only)
    nuisance: dict = field(default_factory=dict)
    at_bound: tuple = ()
    starts: int = 1


def check_names(names) -> tuple:
    """Return the names as a tuple; ParameterError for an unknown or repeated one."""
    known = {f.name for f in dataclasses.fields(RigParameters)}
    out = []
    for name in names:
        if name not in known:
            raise ParameterError(f'--fit {shown(name)}: unknown parameter '
                                 f'(known: {", ".join(sorted(known))})')
        if name in out:
            raise ParameterError(f'--fit {name}: given twice')
        out.append(name)
    if not out:
        raise ParameterError('--fit: name at least one parameter')
    return tuple(out)


def staged(prob: Problem, theta, ends, tol_last: float):
    """Run the continuation over the window from theta; return the last least_squares result."""
    anchor = theta.copy()
    for end in ends:
        final = end == ends[-1]
        res = prob.solve(theta, end, tol_last if final else STAGE_TOL, anchor=anchor,
                         weight=0.0 if final else ANCHOR * math.sqrt(end + 1 - prob.k0))
        theta = res.x
    return res


def starts(prob: Problem) -> list:
    """
    Return the starts: given values; shift +-SHIFT_STARTS; each parameter x MULTI_START_FACTORS.

    (The phase of the post-impact oscillation makes the cost multimodal in the shift too.)
    """
    theta = np.clip(prob.theta0, prob.lower, prob.upper)
    out = [theta]
    if 'piston' in prob.nuisance:
        for dx in SHIFT_STARTS:
            t = theta.copy()
            t[len(prob.names)] = dx / NUISANCE_SCALE['piston']
            out.append(t)
    for j in range(len(prob.names)):
        for factor in MULTI_START_FACTORS:
            t = theta.copy()
            t[j] = min(max(t[j] * factor, prob.lower[j]), prob.upper[j])
            if not any(np.array_equal(t, o) for o in out):
                out.append(t)
    return out


def fit(recording, base: RigParameters, names, k0: int, k1: int,
        supply: str = 'recorded', replayer=None) -> FitResult:
    """Fit ``names`` over grid points [k0, k1] starting from ``base``."""
    names = check_names(names)
    prob = Problem(recording, base, names, k0, k1, supply, replayer)
    n = len(names)
    rms_before, cost_before = prob.rms(prob.theta0)
    ends = stage_ends(k0, k1, recording.signals['p_a'])
    candidates = starts(prob)
    res = staged(prob, candidates[0], ends, FINAL_TOL)
    trials = 1
    if not res.cost <= ACCEPT_COST * prob.size / 2.0:
        # Not at the noise level from the given start: try the others (loosely), polish the
        # best once.
        trials = len(candidates)
        best = min([res] + [staged(prob, theta, ends, STAGE_TOL) for theta in candidates[1:]],
                   key=lambda r: r.cost)
        if best is not res:
            res = prob.solve(best.x, k1, FINAL_TOL)
    theta = res.x
    params = prob.params(theta)
    rms_after, cost_after = prob.rms(theta)
    rows = prob.size
    jac, fun = res.jac[:rows], res.fun[:rows]
    lag, white, n_eff = bandwidth(prob.split(fun), k1 + 1 - k0)
    cov = hac_covariance(jac, fun, prob.instants(), lag)
    steps = prob.refit_draws(theta) - theta
    cov_total = cov + np.cov(steps.T).reshape(len(theta), len(theta))
    sig_fit, _ = correlation(cov)
    sig_total, corr = correlation(cov_total)
    sig_supply = np.std(steps, axis=0, ddof=1)
    scale = prob.scale
    sens = np.linalg.norm(jac, axis=0) * prob.theta0 if n else np.zeros(0)
    at_bound = tuple(names[j] for j in range(n)
                     if np.isclose(theta[j], prob.lower[j], rtol=1e-6, atol=1e-9)
                     or np.isclose(theta[j], prob.upper[j], rtol=1e-6, atol=1e-9))
    return FitResult(
        names, {k: getattr(base, k) for k in names}, {k: getattr(params, k) for k in names},
        dict(zip(names, sig_total[:n] * scale[:n])), dict(zip(names, sig_fit[:n] * scale[:n])),
        dict(zip(names, sig_supply[:n] * scale[:n])), prob.replayer.supply_noise,
        corr[:n, :n], rms_before, rms_after, cost_before, cost_after, params,
        prob.evaluations, res.message, converged=bool(res.status > 0),
        noise=dict(prob.noise),
        sensitivity=dict(zip(names, np.abs(sens[:n]))), white=white, lag=lag,
        effective_samples=n_eff,
        nuisance={u: (float(moved), float(sig)) for u, moved, sig in zip(
            prob.nuisance, prob.errors(theta)[1] * prob.prior_sigma, sig_total[n:] * scale[n:])},
        at_bound=at_bound, starts=trials)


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
