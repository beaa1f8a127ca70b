"""
Cramer-Rao bound of the tested calibration case: the least scatter any unbiased fit can have.

The tested case of bench_calibrate_coverage.py (paper scenario, E_max x 0.5, lambda_A x 1.3,
window 0.85..1.149 s), its Fisher information J^T J at the true parameters, J the derivative
of the sensors' readings (P_A, P_B, Q_A, Q_B over the window, each over its default white
noise sigma) by central differences of the replay of a noise-free bag. Prints the bound on
the relative 1 sigma of E_max and lambda_A (a) with the supply known (the piston's position at
the window start then follows from the stroke), (b) with that position unknown, (c) with the
supply level over the window unknown as well, measured by the P_PRV samples there: (b) and
(c) have the fit's nuisance unknowns (calibration/problem.py).

    python benchmarks/bench_calibrate_bound.py
"""

import dataclasses
from pathlib import Path
import tempfile

from hydro_rig_sim.bags import write_offline_bag
from hydro_rig_sim.calibration.problem import DIFF_STEP
from hydro_rig_sim.calibration.recording import load_recording
from hydro_rig_sim.calibration.replay import Replayer, sensor_filter
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.sensors import default_sensor_parameters
import numpy as np

DEFAULTS = RigParameters.defaults()
TRUTH = {'E_max': 0.5 * DEFAULTS.E_max, 'lambda_A': 1.3 * DEFAULTS.lambda_A}
K0, K1 = 850, 1149
SIGNALS = ('p_a', 'p_b', 'q_a', 'q_b')


def main() -> None:
    """Write the noise-free bag, build J, print the bounds."""
    sensors = default_sensor_parameters()
    quiet = {n: dataclasses.replace(s, noise_sigma=0.0) for n, s in sensors.items()}
    truth = DEFAULTS.replace(**TRUTH)
    with tempfile.TemporaryDirectory() as tmp:
        write_offline_bag(Path(tmp) / 'quiet', 'paper', duration=1.15, parameters=TRUTH,
                          sensor_parameters=quiet)
        rec = load_recording(Path(tmp) / 'quiet')
    rep = Replayer(rec, 'recorded', (K0, K1))
    supply, weight = rep.supply.copy(), rep.smoother.weight
    x0 = rep.simulate(truth, K0)['x'][K0]

    def rows(params=truth, x=None, level=0.0):
        """Return the readings over their noise sigma; x: the piston set there at K0."""
        rep.set_supply(supply + level * weight)
        sim = rep.simulate(params, K1, (-1, 0.0) if x is None else (K0, x), K0)
        return np.concatenate([sim[s][K0:K1 + 1] / sensors[s].noise_sigma for s in SIGNALS])

    prv = sensor_filter(weight, rep.gain['p_prv']) / sensors['p_prv'].noise_sigma
    zeros = np.zeros(len(prv))     # P_PRV rows: only the supply level moves them
    dx, dp = 1e-5, 100.0
    for label, x, extra in (
            ('(a) supply known', None, []),
            ('(b) piston position at the window start unknown', x0,
             [np.r_[(rows(x=x0 + dx) - rows(x=x0 - dx)) / (2 * dx), zeros]]),
            ('(c) and the supply level over the window', x0,
             [np.r_[(rows(x=x0 + dx) - rows(x=x0 - dx)) / (2 * dx), zeros],
              np.r_[(rows(x=x0, level=dp) - rows(x=x0, level=-dp)) / (2 * dp), prv]])):
        columns = []
        for name, value in TRUTH.items():    # d / d ln(value)
            up, down = (rows(truth.replace(**{name: value * (1 + h)}), x)
                        for h in (DIFF_STEP, -DIFF_STEP))
            columns.append(np.r_[(up - down) / (2 * DIFF_STEP), zeros])
        jac = np.array(columns + extra).T
        sigma = np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)))
        print(f'{label}: ' + ', '.join(f'{name} {100 * s:.3f} %'
                                       for name, s in zip(TRUTH, sigma)))


if __name__ == '__main__':
    main()
