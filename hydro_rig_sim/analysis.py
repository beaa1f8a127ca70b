"""Figures of merit of a run: impact time, steady values, oscillation frequency, decay."""
from __future__ import annotations

import numpy as np

STEADY_WINDOW = (0.7, 0.95)       # fractions of the first impact time
FREQUENCY_WINDOW = (0.02, 1.0)   # s after the first impact
PEAK_TO_PEAK_WINDOW = (1.0, 1.1)  # s after the first impact


def steady_values(t, columns: dict, t_impact: float, names=('p_a', 'p_b', 'q_a', 'q_b')) -> dict:
    """Means over [0.7, 0.95] x the first impact time: the steady stroke before the impact."""
    mask = (t >= STEADY_WINDOW[0] * t_impact) & (t <= STEADY_WINDOW[1] * t_impact)
    return {name: float(np.mean(columns[name][mask])) for name in names}


def dominant_frequency(t, signal, t_start: float, t_end: float) -> float:
    """
    Frequency [Hz] of the largest spectral peak of signal on [t_start, t_end].

    Hann window, 16x zero padding, parabolic interpolation of the log peak.
    """
    mask = (t >= t_start) & (t <= t_end)
    x = signal[mask] - np.mean(signal[mask])
    dt = float(np.median(np.diff(t[mask])))
    n = 16 * len(x)
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x)), n))
    k = int(np.argmax(spectrum[1:])) + 1
    a, b, c = np.log(spectrum[k - 1:k + 2] + 1e-300)
    shift = 0.5 * (a - c) / (a - 2 * b + c)
    return float((k + shift) / (n * dt))


def peak_to_peak(t, signal, t_start: float, t_end: float) -> float:
    mask = (t >= t_start) & (t <= t_end)
    return float(np.ptp(signal[mask]))


def summary(t, columns: dict, impacts) -> dict:
    """
    Return the paper-scenario figures.

    Impact time, steady P/Q, P_A frequency and p-p after impact.
    """
    if not impacts:
        return {'impact_time': None}
    t_i = float(impacts[0].t)
    result = {'impact_time': t_i, 'impacts': len(impacts),
              'steady': steady_values(t, columns, t_i)}
    if t[-1] >= t_i + FREQUENCY_WINDOW[1]:
        result['frequency_p_a'] = dominant_frequency(t, columns['p_a'], t_i + FREQUENCY_WINDOW[0],
                                                     t_i + FREQUENCY_WINDOW[1])
    if t[-1] >= t_i + PEAK_TO_PEAK_WINDOW[1]:
        result['p2p_p_a_1s'] = peak_to_peak(t, columns['p_a'], t_i + PEAK_TO_PEAK_WINDOW[0],
                                            t_i + PEAK_TO_PEAK_WINDOW[1])
    return result


def oscillation_peaks(t, signal, t_start: float):
    """Return times and values of the local maxima of (signal - its final mean) after t_start."""
    mask = t >= t_start
    tt, x = t[mask], signal[mask]
    x = x - np.mean(x[len(x) // 2:])
    inner = (x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:]) & (x[1:-1] > 0)
    idx = np.flatnonzero(inner) + 1
    return tt[idx], x[idx]
