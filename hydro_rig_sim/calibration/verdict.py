"""
Whether a fit can be trusted: the reasons (one line each) to exit 3 instead of 0.

In the order they are reported:
- the optimiser did not converge, or a parameter ended at its declared bound;
- a parameter the data cannot identify: its sensitivity (the norm of the noise-normalised
  residuals' derivative with respect to ln value) below MIN_SENSITIVITY, i.e. changing it
  by 100 % moves the fit by less than about one noise sigma; or a relative 1-sigma above
  MAX_RELATIVE_SIGMA; or two fitted parameters correlated beyond MAX_CORRELATION;
- residuals far above the noise: a signal whose residual RMS after the fit exceeds
  MAX_MISFIT times its sensor noise sigma estimated from the recording (at the true
  parameters the residual is within about 1.4 sigma: the sensor noise plus what the supply's
  noise leaves after the smoother): the model structure does not fit that signal;
- residuals that do not decorrelate within the window (uncertainty.bandwidth), so that no
  covariance estimate assumes the right correlation;
- a BDCV command that was assumed, not recorded, when the fit is not at the noise level.
"""

from __future__ import annotations

import math

MIN_SENSITIVITY = 1.0
MAX_RELATIVE_SIGMA = 0.5
MAX_CORRELATION = 0.99
MAX_MISFIT = 3.0


def verdict(result, recording) -> list:
    """Return the reasons not to trust ``result`` (fitted to ``recording``; empty: trusted)."""
    reasons = []
    if not result.converged:
        reasons.append(f'the optimiser did not converge ({result.message})')
    if result.at_bound:
        reasons.append(f'{", ".join(result.at_bound)} ended at its declared bound')
    weak = [n for n in result.names
            if not result.sensitivity.get(n, 0.0) >= MIN_SENSITIVITY
            or not result.sigma[n] <= MAX_RELATIVE_SIGMA * abs(result.values[n])]
    if weak:
        reasons.append(f'the data cannot identify {", ".join(weak)} (the replay is nearly '
                       'insensitive to it over the window; widen the window or fit fewer)')
    names = result.names
    for i, a in enumerate(names):
        for j in range(i + 1, len(names)):
            r = result.correlation[i, j]
            if math.isfinite(r) and abs(r) > MAX_CORRELATION:
                reasons.append(f'{a} and {names[j]} are correlated {r:+.3f}: the data '
                               'determine only a combination of them; fit one of them')
    misfit = [s for s, rms in result.rms_after.items()
              if rms > MAX_MISFIT * result.noise.get(s, math.inf)]
    if misfit:
        ratio = ', '.join(f'{s} {result.rms_after[s] / result.noise[s]:.1f}x'
                          for s in misfit)
        why = (f'residuals far above the sensor noise estimated from the recording ({ratio} '
               'its sigma): the model structure does not fit, or the fit ended in a local '
               'minimum')
        if not recording.bdcv_recorded:
            why += (f' (the bag has no bdcv/command and {recording.bdcv_source.split(" (")[0]} '
                    'was assumed: if the BDCV moved, record its command)')
        reasons.append(why)
    if not result.white:
        reasons.append(f'the residuals stay correlated beyond lag {result.lag} (a quarter of '
                       'the window): the sigma cannot be estimated; lengthen the window')
    return reasons
