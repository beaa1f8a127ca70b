"""
The residual function of a calibration: one recording, window and set of unknowns.

Unknowns are scaled, theta_j = value_j / scale_j with scale_j = the starting value (or, for a
start at 0, a thousandth of the parameter's finite range, else 1), and bounded by the
parameter's declared bounds. Residuals: simulated minus recorded sensor reading on the grid
points of the window, per signal divided by that signal's white-noise sigma estimated from
the recording itself (replay.difference_noise), so the cost is a chi-square. A trial point
that the parameters refuse (ParameterError) or on which the model diverges gets a flat
penalty residual, which the trust region treats as a failed step.

Nuisance unknowns (not written to the parameter file): errors in variables for the replay's
input, each with a Gaussian prior as one extra residual row. The input's noise is, with a
prescribed supply (``--supply recorded``), the P_PRV noise through the smoother; with
``--supply command``, the noise of the first samples, from which the replay takes its initial
pressures (``input_noise``).
- the piston position at k0 (a window after the replay's start): the input's error moves
  the piston there and with it the impact instant. The unknown sets x at k0 (from x_ref, x
  there with the start values); the prior row is x's move from where the replay brought it
  over sigma_x, the spread of x there over the input-noise draws plus PISTON_PRIOR_FLOOR;
- the supply level over the window (prescribed supply): a constant added where the window's
  own smoother acts (replay.SupplySmoother.weight), its prior sigma that of the window mean
  over the draws.

Jacobian: the relative step STAGE_STEP (forward) in the continuation's stages and the other
starts' loose fits; DIFF_STEP in the fits over the whole window to FINAL_TOL (central) and in
the refits (forward): the replay is rough at the small step's scale (doc/calibration.md).

``refit_draws``: the parametric bootstrap of fit.py (Efron & Tibshirani, *An Introduction to
the Bootstrap*, 1993, sec. 6.5): NOISE_DRAWS seeded copies of the recording, each with white
noise of the sensors' estimated sigma added to the fitted signals and a draw of the input's
noise added to the replay's input, refitted from the optimum.
"""

from __future__ import annotations

import contextlib
import math

from hydro_rig_sim.errors import ModelDivergedError, ParameterError
from hydro_rig_sim.model import RigParameters
import numpy as np
from scipy.optimize import least_squares

from .recording import FITTED_SIGNALS
from .replay import difference_noise, INITIAL_SIGNALS, Replayer

DIFF_STEP = 3e-3          # relative steps of the Jacobian: over the window, tight
STAGE_STEP = 1e-4         # the continuation's stages (forward)
STAGE_TOL = 1e-3
FINAL_TOL = 1e-8
NOISE_DRAWS = 16
REFIT_EVALUATIONS = 40
NOISE_SEED = 20261214
PENALTY = 1e3
MIN_POINTS = 10
NUISANCE_SCALE = {'piston': 1e-3, 'level': 1e3}    # m, Pa: scales of the nuisance unknowns
PISTON_PRIOR_FLOOR = 1e-4  # m added in quadrature to the propagated spread of x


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
        # --supply command: the initial pressures come from single noisy samples; their sigmas.
        self.initial_sigma = None if self.supply is not None else np.array(
            [difference_noise(recording.signals[s]) if s in recording.signals else 0.0
             for s in INITIAL_SIGNALS])
        self.noisy = self.noisy_input or self.initial_sigma is not None   # input_noise draws
        self.supply_draw = 0.0           # input_noise's draw added to the supply
        # The nuisance unknowns after the parameters: the piston position at k0 (a window
        # after the start), the supply level over the window (prescribed, noisy supply).
        self.nuisance = [u for u, use in (('piston', k0 > recording.start),
                                          ('level', self.noisy_input)) if use]
        self.x_ref, self.prior_sigma = self.input_spread()
        scales = [_scale_and_bounds(n, getattr(base, n)) for n in self.names]
        scales += [(NUISANCE_SCALE[u], -np.inf, np.inf) for u in self.nuisance]
        self.scale, self.lower, self.upper = (np.array(c) for c in zip(*scales))
        self.theta0 = np.array([getattr(base, n) for n in self.names] +
                               [0.0] * len(self.nuisance)) / self.scale
        self.evaluations = 0

    def input_noise(self, rng) -> np.ndarray | None:
        """
        Apply one seeded draw of the input noise to the replay; return the supply's change.

        Prescribed supply: the P_PRV noise through the smoother, added to the supply.
        ``command``: the first samples' noise, added to the initial pressures (None returned).
        """
        rep = self.replayer
        if self.initial_sigma is not None:
            rep.initial_offset = self.initial_sigma * rng.standard_normal(len(INITIAL_SIGNALS))
            return None
        self.supply_draw = rep.smoother(rep.supply_noise * rng.standard_normal(len(self.supply)))
        rep.set_supply(self.supply + self.supply_draw)
        return self.supply_draw

    def input_restore(self) -> None:
        """Undo input_noise."""
        rep = self.replayer
        rep.initial_offset = np.zeros(len(INITIAL_SIGNALS))
        if self.supply is not None:
            self.supply_draw = 0.0
            rep.set_supply(self.supply)

    def input_spread(self) -> tuple[float, np.ndarray]:
        """
        Return x at k0 from the start values, and the nuisance unknowns' prior sigmas.

        Over the input-noise draws: the spread of x at k0 (plus PISTON_PRIOR_FLOOR), and of the
        supply's mean over the window.
        """
        rep, sigmas, x_ref, xs, levels = self.replayer, [], 0.0, [], []
        if 'piston' in self.nuisance:
            x_ref = rep.simulate(self.base, self.k0)['x'][self.k0]
        window = slice(self.k0 - rep.start, self.k1 + 1 - rep.start)
        rng = np.random.default_rng(NOISE_SEED)
        try:
            for _ in range(NOISE_DRAWS if self.noisy and self.nuisance else 0):
                change = self.input_noise(rng)
                if change is not None:
                    levels.append(np.mean(change[window]))
                if 'piston' in self.nuisance:
                    with contextlib.suppress(ModelDivergedError):
                        xs.append(rep.simulate(self.base, self.k0)['x'][self.k0])
        finally:
            self.input_restore()
        if 'piston' in self.nuisance:
            spread = float(np.std(xs, ddof=1)) if len(xs) > 2 else 0.0
            sigmas.append(math.hypot(spread, PISTON_PRIOR_FLOOR))
        if 'level' in self.nuisance:
            sigmas.append(float(np.std(levels, ddof=1)))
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
            rep.set_supply(self.supply + self.supply_draw
                           + extra.get('level', 0.0) * rep.smoother.weight)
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
        samples and the input noise (input_noise: the supply's, or the first samples') to the
        replay's input; the fit restarts from theta (final stage, at most REFIT_EVALUATIONS
        runs).
        """
        rng, out = np.random.default_rng(NOISE_SEED), []
        saved = {s: d.copy() for s, d in self.data.items()}
        try:
            for _ in range(NOISE_DRAWS):
                for s in self.signals:
                    self.data[s] = saved[s] + self.noise[s] * rng.standard_normal(len(saved[s]))
                if self.noisy:
                    self.input_noise(rng)
                out.append(self.solve(theta, self.k1, 1e-6, REFIT_EVALUATIONS).x)
        finally:
            self.data = saved
            self.input_restore()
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
