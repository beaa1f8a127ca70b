"""
Figures in the layout of the paper: pressures [bar gauge], flows [l/min] against time.

P_A and P_B in one panel (Figs. 3 and 7), Q_A and Q_B in the next (Fig. 4), P_PRV in the last
(Fig. 6). Sensor readings (thin, light) and ground truth (solid) are overlaid. The single
renderer behind `hydro_rig simulate --plot` and `hydro_rig plot`; matplotlib, Agg backend.
"""
from __future__ import annotations

PA_PER_BAR = 1e5
LMIN_PER_M3S = 60_000.0
SIGNALS = ('p_a', 'p_b', 'p_prv', 'q_a', 'q_b')
KINDS = ('sensors', 'ground_truth')
LABELS = {'p_a': 'P_A', 'p_b': 'P_B', 'p_prv': 'P_PRV', 'q_a': 'Q_A', 'q_b': 'Q_B'}
COLOURS = {'p_a': 'C0', 'p_b': 'C3', 'p_prv': 'C2', 'q_a': 'C0', 'q_b': 'C3'}
PANELS = (('pressure', ('p_a', 'p_b')), ('flow', ('q_a', 'q_b')), ('pressure', ('p_prv',)))


def plot_signals(out, data: dict, title: str, pressure_label: str = 'bar gauge',
                 time_label: str = 'time [s]', truth_label: str = ' ground truth') -> None:
    """
    Plot the signals in data to the image file out.

    data: {(kind, signal): (t [s], values)}, kind in KINDS, pressures in Pa gauge, flows in m^3/s.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    panels = [(unit, sigs) for unit, sigs in PANELS
              if any((k, s) in data for k in KINDS for s in sigs)]
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(9, 2.6 * len(panels) + 0.8),
                             squeeze=False)
    for ax, (unit, sigs) in zip(axes[:, 0], panels):
        scale = (1 / PA_PER_BAR) if unit == 'pressure' else LMIN_PER_M3S
        for sig in sigs:
            if ('sensors', sig) in data:
                t, v = data[('sensors', sig)]
                ax.plot(t, v * scale, color=COLOURS[sig], lw=0.6, alpha=0.45,
                        label=f'{LABELS[sig]} sensor')
            if ('ground_truth', sig) in data:
                t, v = data[('ground_truth', sig)]
                ax.plot(t, v * scale, color=COLOURS[sig], lw=1.1, label=LABELS[sig] + truth_label)
        ax.set_ylabel(f"{unit} [{pressure_label if unit == 'pressure' else 'l/min'}]", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel(time_label)
    axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
