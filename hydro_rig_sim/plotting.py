"""Figures in the layout of the paper's Figs. 3 and 4: pressures [bar], flows [l/min]."""
from __future__ import annotations

import numpy as np

PA_PER_BAR = 1e5
M3S_PER_LMIN = 1e-3 / 60.0


def plot_pressures_and_flows(path: str, series: list, title: str = "") -> None:
    """series: [(label, t [s], {"p_a": Pa gauge, ..., "q_a": m^3/s, ...}, style)] overlaid.

    Top panel P_A, P_B (and P_PRV) in bar gauge (Fig. 3); bottom Q_A, Q_B in l/min (Fig. 4).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_p, ax_q) = plt.subplots(2, 1, sharex=True, figsize=(9, 6.5))
    colours = {"p_a": "C0", "p_b": "C3", "p_prv": "C2", "q_a": "C0", "q_b": "C3"}
    labels = {"p_a": "P_A", "p_b": "P_B", "p_prv": "P_PRV", "q_a": "Q_A", "q_b": "Q_B"}
    for label, t, data, style in series:
        suffix = f" ({label})" if label else ""
        for name in ("p_prv", "p_a", "p_b"):
            if name in data:
                ax_p.plot(t, np.asarray(data[name]) / PA_PER_BAR, style, color=colours[name],
                          lw=0.9, label=labels[name] + suffix)
        for name in ("q_a", "q_b"):
            if name in data:
                ax_q.plot(t, np.asarray(data[name]) / M3S_PER_LMIN, style, color=colours[name],
                          lw=0.9, label=labels[name] + suffix)
    ax_p.set_ylabel("pressure [bar, gauge]")
    ax_q.set_ylabel("flow [l/min]")
    ax_q.set_xlabel("time [s]")
    for ax in (ax_p, ax_q):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    if title:
        ax_p.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
