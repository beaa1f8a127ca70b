"""
Least-squares fit of named RigParameters to a recording (scipy.optimize.least_squares).

Unknowns are scaled, theta_j = value_j / scale_j with scale_j = the starting value (or, for a
start at 0, a thousandth of the parameter's finite range, else 1), and bounded by the
parameter's declared bounds. Residuals: simulated minus recorded sensor reading on the grid
points of the window, per signal divided by that signal's white-noise sigma estimated from
the recording itself (replay.difference_noise), so the cost is a chi-square. A trial point
that the parameters refuse (ParameterError) or on which the model diverges gets a flat
penalty residual, which the trust region treats as a failed step.

Nuisance unknowns (``--supply recorded``; not written to the parameter file): errors in
variables for the smoothed supply, each with a Gaussian prior as one extra residual row:
- the piston position at k0 (a window after the replay's start): the supply's error moves
  the piston there and with it the impact instant. The unknown sets x at k0 (from x_ref, x
  there with the start values); the prior row is x's move from where the replay brought it
  over sigma_x, the spread of x there over the input-noise draws plus PISTON_PRIOR_FLOOR;
- the supply level over the window: a constant added where the window's own smoother acts
  (replay.SupplySmoother.weight), its prior sigma that of the window mean over the draws.

Jacobian: the relative step STAGE_STEP (forward) in the continuation's stages and the other
starts' loose fits; DIFF_STEP in the fits over the whole window to FINAL_TOL (central) and in
the refits (forward): the replay is rough at the small step's scale (doc/calibration.md).

Global stage (no local minima): the post-impact oscillation makes the cost multimodal in the
parameters that set its frequency. The fit runs a continuation over the window length
(``stage_ends``: each stage adds at most a few oscillation periods, starting from the
previous optimum) from the given values; if its residual is not near the noise level
(mean squared normalised residual above ACCEPT_COST), again from each fitted parameter at
MULTI_START_FACTORS times its start, and the lowest final cost wins.

Uncertainty: uncertainty.py (Newey-West HAC sandwich from the Jacobian and the residuals)
plus a parametric bootstrap (Efron & Tibshirani, *An Introduction to the Bootstrap*, 1993,
sec. 6.5) of the noise, input included: NOISE_DRAWS seeded copies of the recording, each with
white noise of the sensors' estimated sigma added to the fitted signals and the P_PRV noise
(through the same smoother) added to the prescribed supply, are refitted from the optimum
(``refit_draws``); their covariance is added to the HAC one (conservative: the sensor noise
is counted twice, but it is the small part).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import math

from hydro_rig_sim.errors import ModelDivergedError, ParameterError
from hydro_rig_sim.model import RigParameters
import numpy as np
from scipy.optimize import least_squares

from .recording import FITTED_SIGNALS
from .replay import difference_noise, Replayer
from .uncertainty import bandwidth, correlation, hac_covariance

FIRST_STAGE = 20
GROWTH = 1.3
DIFF_STEP = 3e-3          # relative steps of the Jacobian: over the window, tight
STAGE_STEP = 1e-4         # the continuation's stages (forward)
STAGE_TOL = 1e-3
FINAL_TOL = 1e-8
NOISE_DRAWS = 16
REFIT_EVALUATIONS = 40
NOISE_SEED = 20261214
ANCHOR = 0.1
PENALTY = 1e3
MIN_POINTS = 10
MULTI_START_FACTORS = (0.5, 2.0)
#: The other starts are tried when the first fit's mean squared normalised residual exceeds
#: this (1 = the sensor noise alone; the input's noise adds to it).
ACCEPT_COST = 2.0
NUISANCE_SCALE = {'piston': 1e-3, 'level': 1e3}    # m, Pa: scales of the nuisance unknowns
SHIFT_STARTS = (-5e-4, 5e-4)   # m: the shift's other starts
PISTON_PRIOR_FLOOR = 1e-4  # m added in quadrature to the propagated spread of x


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
    points: int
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

    def __init__(self, recording, base: RigParameters, names, k0: int, k1: int,
                 supply: str = 'recorded', replayer=None):
        self.base, self.names = base, tuple(names)
        self.replayer = replayer or Replayer(recording, supply, (k0, k1))
        self.k0, self.k1 = k0, k1
        fitted = FITTED_SIGNALS + (('p_prv',) if supply == 'command' else ())
        self.signals = [s for s in fitted if s in recording.signals]
        self.data, self.noise = {}, {}
        for s in self.signals:
            seg = recording.signals[s][k0:k1 + 1]
            self.data[s] = seg
            sigma = difference_noise(recording.signals[s])
            ok = np.isfinite(seg)
            spread = float(np.std(seg[ok])) if ok.sum() > 1 else 0.0
            self.noise[s] = sigma if sigma > 0 else (1e-3 * spread if spread > 0 else 1.0)
        self.size = int(sum(np.isfinite(self.data[s]).sum() for s in self.signals))
        if self.size < MIN_POINTS:
            raise ParameterError(f'--window: only {self.size} samples to fit in the window')
        rep = self.replayer
        self.supply = rep.supply.copy() if rep.smoother is not None else None
        self.noisy_input = self.supply is not None and rep.supply_noise > 0
        # The nuisance unknowns after the parameters (prescribed supply only): the piston
        # position at k0 (a window after the start), the supply level over the window (noise).
        self.nuisance = [u for u, use in (('piston', k0 > recording.start),
                                          ('level', self.noisy_input))
                         if use and self.supply is not None]
        self.x_ref, self.prior_sigma = self.input_spread()
        scales = [_scale_and_bounds(n, getattr(base, n)) for n in self.names]
        scales += [(NUISANCE_SCALE[u], -np.inf, np.inf) for u in self.nuisance]
        self.scale, self.lower, self.upper = (np.array(c) for c in zip(*scales))
        self.theta0 = np.array([getattr(base, n) for n in self.names] +
                               [0.0] * len(self.nuisance)) / self.scale
        self.evaluations = 0

    def noise_draws(self):
        """Yield NOISE_DRAWS seeded supply perturbations (the input noise, smoothed)."""
        rep, rng = self.replayer, np.random.default_rng(NOISE_SEED)
        for _ in range(NOISE_DRAWS):
            yield rep.smoother(rep.supply_noise * rng.standard_normal(len(self.supply)))

    def input_spread(self) -> tuple[float, np.ndarray]:
        """
        Return x at k0 from the start values, and the nuisance unknowns' prior sigmas.

        Over the input-noise draws: the spread of x at k0 (plus PISTON_PRIOR_FLOOR), and of the
        supply's mean over the window.
        """
        rep, sigmas, x_ref = self.replayer, [], 0.0
        draws = list(self.noise_draws()) if self.noisy_input else []
        if 'piston' in self.nuisance:
            x_ref, xs = rep.simulate(self.base, self.k0)['x'][self.k0], []
            try:
                for draw in draws:
                    rep.set_supply(self.supply + draw)
                    xs.append(rep.simulate(self.base, self.k0)['x'][self.k0])
            except ModelDivergedError:
                pass
            finally:
                rep.set_supply(self.supply)
            spread = float(np.std(xs, ddof=1)) if len(xs) > 2 else 0.0
            sigmas.append(math.hypot(spread, PISTON_PRIOR_FLOOR))
        if 'level' in self.nuisance:
            window = slice(self.k0 - rep.start, self.k1 + 1 - rep.start)
            sigmas.append(float(np.std([np.mean(d[window]) for d in draws], ddof=1)))
        return x_ref, np.array(sigmas)

    def params(self, theta) -> RigParameters:
        n = len(self.names)
        return self.base.replace(**dict(zip(self.names, map(float, theta[:n] * self.scale[:n]))))

    def errors(self, theta, end: int | None = None) -> tuple[dict, np.ndarray]:
        """
        ({signal: simulated - recorded over [k0, end]}, the nuisance unknowns' prior rows).

        NaN where nothing was recorded. The prior rows, each over its prior sigma: the piston's
        move at k0 from where the replay brought it; the supply level's change.
        """
        stop = self.k1 if end is None else end
        rep, extra = self.replayer, dict(zip(self.nuisance, theta[len(self.names):] *
                                             self.scale[len(self.names):]))
        shift = (self.k0, self.x_ref + extra['piston']) if 'piston' in extra else (-1, 0.0)
        if self.supply is not None:
            rep.set_supply(self.supply + extra.get('level', 0.0) * rep.smoother.weight)
        sim = rep.simulate(self.params(theta), stop, shift, self.k0)
        moved = {'piston': shift[1] - sim['x'][self.k0], 'level': extra.get('level')}
        prior = np.array([moved[u] for u in self.nuisance]) / self.prior_sigma
        return {s: sim[s][self.k0:stop + 1] - self.data[s][:stop + 1 - self.k0]
                for s in self.signals}, prior

    def residuals(self, theta, end: int, anchor=None, weight: float = 0.0) -> np.ndarray:
        self.evaluations += 1
        length = sum(int(np.isfinite(self.data[s][:end + 1 - self.k0]).sum())
                     for s in self.signals)
        try:
            err, prior = self.errors(theta, end)
        except (ParameterError, ModelDivergedError):
            base, prior = np.full(length, PENALTY), np.zeros(len(self.nuisance))
        else:
            base = np.concatenate([e[np.isfinite(e)] / self.noise[s] for s, e in err.items()])
        parts = [base, prior]
        if weight > 0.0:
            parts.append(weight * (theta - anchor))
        return np.concatenate(parts)

    def instants(self) -> np.ndarray:
        """Time index of each data row of residuals(theta, k1)."""
        return np.concatenate([np.flatnonzero(np.isfinite(self.data[s]))
                               for s in self.signals])

    def split(self, fun) -> list:
        """Return the data rows of a residual vector, one array per signal."""
        out, start = [], 0
        for s in self.signals:
            count = int(np.isfinite(self.data[s]).sum())
            out.append(fun[start:start + count])
            start += count
        return out

    def refit_draws(self, theta) -> np.ndarray:
        """
        Return theta refitted on NOISE_DRAWS seeded noisy copies of the recording.

        Each copy adds white noise of each fitted signal's estimated sigma to its recorded
        samples and, with a prescribed supply, the P_PRV noise through the smoother to the
        supply; the fit restarts from theta (final stage, at most REFIT_EVALUATIONS runs).
        """
        rep, rng, out = self.replayer, np.random.default_rng(NOISE_SEED), []
        saved, supply = {s: d.copy() for s, d in self.data.items()}, self.supply
        try:
            for _ in range(NOISE_DRAWS):
                for s in self.signals:
                    self.data[s] = saved[s] + self.noise[s] * rng.standard_normal(len(saved[s]))
                if self.noisy_input:
                    self.supply = supply + rep.smoother(
                        rep.supply_noise * rng.standard_normal(len(supply)))
                out.append(self.solve(theta, self.k1, 1e-6, REFIT_EVALUATIONS).x)
        finally:
            self.data, self.supply = saved, supply
            if supply is not None:
                rep.set_supply(supply)
        return np.array(out)

    def solve(self, theta, end: int, tol: float, max_nfev=None, anchor=None, weight=0.0):
        """Return least_squares from theta over [k0, end] (the Jacobian: module docstring)."""
        step = DIFF_STEP if end == self.k1 and tol < STAGE_TOL else STAGE_STEP
        jac = '3-point' if end == self.k1 and tol <= FINAL_TOL else '2-point'
        return least_squares(self.residuals, theta, bounds=(self.lower, self.upper), x_scale=1.0,
                             diff_step=step, jac=jac, method='trf', args=(end, anchor, weight),
                             xtol=tol, ftol=tol, gtol=tol, max_nfev=max_nfev)

    def rms(self, theta) -> tuple[dict, float]:
        err = self.errors(theta)[0]
        per = {s: float(np.sqrt(np.nanmean(e ** 2))) for s, e in err.items()}
        total = math.sqrt(sum((per[s] / self.noise[s]) ** 2 for s in per) / len(per))
        return per, total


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
        corr[:n, :n], rms_before, rms_after, cost_before, cost_after, params, prob.size,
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
