"""
Coverage of ``hydro_rig calibrate``'s reported sigma over repeated noisy recordings.

The tested case (paper scenario, E_max x 0.5, lambda_A x 1.3, default sensor noise), one
offline bag per seed, fitted from the defaults over the window 0.85..1.149 s as the CLI does.
Prints per seed the exit verdict and each parameter's z = (fitted - true) / sigma; per
parameter over the trusted fits the mean error (and its standard error), RMS and largest
error, median sigma and RMS z; then the coverage: the share of (seed, parameter) pairs with
|z| <= 3 among the trusted fits (the contract asks for at least 95 %), and how many fits
were trusted and within 2 %. ``--supply command``: each bag gets the PRV setpoint (11 bar) as
a recorded prv/command, and the fit runs the PRV from it (``hydro_rig calibrate --supply
command``).

    python benchmarks/bench_calibrate_coverage.py [--seeds N] [--first S] [--supply MODE]
"""

import argparse
from pathlib import Path
import tempfile
import time

from bench_calibrate_cases import with_prv_command
from hydro_rig_sim.bags import write_offline_bag
from hydro_rig_sim.calibration.fit import fit
from hydro_rig_sim.calibration.recording import load_recording
from hydro_rig_sim.calibration.verdict import verdict
from hydro_rig_sim.model import RigParameters
import numpy as np

DEFAULTS = RigParameters.defaults()
TRUTH = {'E_max': 0.5 * DEFAULTS.E_max, 'lambda_A': 1.3 * DEFAULTS.lambda_A}
WINDOW = (850, 1149)


def main() -> None:
    """Run the seeds and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--seeds', type=int, default=20)
    parser.add_argument('--first', type=int, default=100)
    parser.add_argument('--supply', choices=('recorded', 'command'), default='recorded')
    args = parser.parse_args()
    inside = total = trusted = close = 0
    errors, sigmas = {k: [] for k in TRUTH}, {k: [] for k in TRUTH}
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.first, args.first + args.seeds):
            bag = Path(tmp) / f's{seed}'
            write_offline_bag(bag, 'paper', duration=1.15, seed=seed, parameters=TRUTH)
            if args.supply == 'command':
                with_prv_command(bag, Path(tmp) / f'c{seed}', 1.1e6)
                bag = Path(tmp) / f'c{seed}'
            rec = load_recording(bag)
            result = fit(rec, DEFAULTS, tuple(TRUTH), *WINDOW, args.supply)
            reasons = verdict(result, rec)
            z = {k: (result.values[k] - v) / result.sigma[k] for k, v in TRUTH.items()}
            err = {k: result.values[k] / v - 1.0 for k, v in TRUTH.items()}
            line = ' '.join(f'{k} {100 * err[k]:+.3f} % (sigma {100 * result.sigma[k] / v:.3f}'
                            f' %, z {z[k]:+.2f})' for k, v in TRUTH.items())
            print(f'seed {seed}: {"trusted" if not reasons else "NOT trusted"}: {line}'
                  f'{"; " + reasons[0] if reasons else ""}', flush=True)
            if not reasons:
                trusted += 1
                close += all(abs(e) < 0.02 for e in err.values())
                inside += sum(abs(v) <= 3.0 for v in z.values())
                total += len(z)
                for k, v in TRUTH.items():
                    errors[k].append(err[k])
                    sigmas[k].append(result.sigma[k] / v)
    for k in TRUTH:
        e, s = 100 * np.array(errors[k]), 100 * np.array(sigmas[k])
        if len(e) > 1:
            print(f'{k}: {np.sum(np.abs(e) <= 3 * s)} of {len(e)} within 3 sigma; error mean '
                  f'{e.mean():+.3f} % (standard error {e.std(ddof=1) / np.sqrt(len(e)):.3f} %), '
                  f'RMS {np.sqrt(np.mean(e ** 2)):.3f} %, largest {np.abs(e).max():.3f} %; '
                  f'median sigma {np.median(s):.3f} %; RMS z {np.sqrt(np.mean((e / s) ** 2)):.2f}')
    print(f'coverage: {inside} of {total} parameter estimates within 3 sigma of the truth '
          f'({100 * inside / max(total, 1):.1f} %) over {trusted} trusted fits of '
          f'{args.seeds} seeds; trusted and within 2 %: {close} of {args.seeds} '
          f'({time.perf_counter() - t_start:.0f} s)')


if __name__ == '__main__':
    main()
