"""
Uncertainty of a least-squares fit whose residuals are correlated in time.

The residuals r (simulated minus recorded, each signal divided by its sensor noise sigma
estimated from the recording, replay.difference_noise) are white only where the residual is
the sensor noise alone. Where the model's response to the noise of its *input* (the recorded
supply) or a slow misfit remains, neighbouring samples are correlated and the textbook
covariance s^2 (J^T J)^-1 (Seber & Wild, *Nonlinear Regression*, 1989, sec. 2.1) is too
small. Two terms are therefore combined:

1. the heteroskedasticity- and autocorrelation-consistent (HAC) sandwich covariance of
   Newey & West (Econometrica 55, 1987, 703): with B = J^T J and the scores g_t = sum over
   signals of J_st r_st at each instant t,
       cov = B^-1 S B^-1,   S = sum_{|l| <= L} (1 - |l| / (L + 1)) sum_t g_t g_{t+l}^T,
   the Bartlett kernel keeping S positive semi-definite. The bandwidth L is the first lag at
   which the residuals' pooled autocorrelation falls inside the white-noise band
   +-2/sqrt(T) (T instants in the window); for white residuals S -> B and cov -> B^-1;
2. the input's and the sensors' noise refitted: problem.py's parametric bootstrap.

``whiteness`` says whether the residuals decorrelate within the window: if the
autocorrelation stays outside the band beyond MAX_LAG_FRACTION of the window, no bandwidth
is short enough for S to be estimated and the sigma cannot be trusted.
"""

from __future__ import annotations

import numpy as np

#: Longest usable HAC bandwidth, as a fraction of the instants in the window.
MAX_LAG_FRACTION = 0.25


def pooled_acf(series: list, max_lag: int) -> np.ndarray:
    """Autocorrelation at lags 0..max_lag, pooled over several residual series."""
    num = np.zeros(max_lag + 1)
    den = 0.0
    for r in series:
        r = np.asarray(r, dtype=float)
        den += float(r @ r)
        for lag in range(min(max_lag, len(r) - 1) + 1):
            num[lag] += float(r[lag:] @ r[:len(r) - lag])
    return num / den if den > 0 else np.r_[1.0, np.zeros(max_lag)]


def bandwidth(series: list, instants: int) -> tuple[int, bool, float]:
    """
    (L, white_enough, effective sample size) of the residual series.

    L is the first lag with |acf| < 2/sqrt(T); white_enough is False if there is none up to
    MAX_LAG_FRACTION T. The effective sample size is T / (1 + 2 sum_{l=1..L} acf(l)).
    """
    cap = max(1, int(MAX_LAG_FRACTION * instants))
    acf = pooled_acf(series, cap)
    band = 2.0 / np.sqrt(max(instants, 1))
    inside = np.flatnonzero(np.abs(acf[1:]) < band)
    if len(inside) == 0:
        return cap, False, instants / max(1.0, 1.0 + 2.0 * float(np.sum(acf[1:])))
    lag = int(inside[0])            # acf[1 + lag] is inside: lags 1..lag are outside
    tau = 1.0 + 2.0 * float(np.sum(acf[1:lag + 1]))
    return lag, True, instants / max(tau, 1.0)


def hac_covariance(jac: np.ndarray, fun: np.ndarray, instants: np.ndarray,
                   lag: int) -> np.ndarray:
    """
    Newey-West covariance of the scaled unknowns (see the module docstring).

    jac, fun: the weighted residuals' Jacobian and values (rows = samples); instants[i] the
    time index of row i (rows of several signals share an instant).
    """
    n = jac.shape[1]
    t0 = int(instants.min())
    scores = np.zeros((int(instants.max()) - t0 + 1, n))
    np.add.at(scores, instants - t0, jac * fun[:, None])
    meat = scores.T @ scores
    for lo in range(1, lag + 1):
        gamma = scores[lo:].T @ scores[:-lo]
        meat += (1.0 - lo / (lag + 1.0)) * (gamma + gamma.T)
    bread = np.linalg.pinv(jac.T @ jac)
    return bread @ meat @ bread


def correlation(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sigma, correlation matrix) of a covariance; NaN where a variance is not positive."""
    diag = np.diag(cov)
    sigma = np.where(diag > 0, np.sqrt(np.abs(diag)), np.nan)
    with np.errstate(invalid='ignore', divide='ignore'):
        corr = cov / np.outer(sigma, sigma)
    return sigma, corr
