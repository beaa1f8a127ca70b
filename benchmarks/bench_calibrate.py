"""
Recovery of E_max x 0.5 and lambda_A x 1.3 by ``hydro_rig calibrate`` over several noise seeds.

For each seed: an offline bag of the paper scenario (1.2 s, default sensor noise, no ground
truth, so the replay assumes x = L at the start), then the fit from the defaults over
0.85..1.2 s. Prints the relative error of each parameter, the reported 1 sigma, the model runs
and the wall time of the fit. Asserts nothing.

    .venv/bin/python benchmarks/bench_calibrate.py [--seeds 0-4]
"""

import argparse
from pathlib import Path
import tempfile
import time

from hydro_rig_sim.bags import write_offline_bag
from hydro_rig_sim.calibration.fit import fit
from hydro_rig_sim.calibration.recording import load_recording
from hydro_rig_sim.model import RigParameters

DEFAULTS = RigParameters.defaults()
TRUTH = {'E_max': 0.5 * DEFAULTS.E_max, 'lambda_A': 1.3 * DEFAULTS.lambda_A}
WINDOW = (0.85, 1.2)


def main() -> None:
    """Run the recovery for each seed and print one line per seed."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seeds', default='0-2', help='first-last seed (default 0-2)')
    args = parser.parse_args()
    first, _, last = args.seeds.partition('-')
    print(f'{time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}: window {WINDOW[0]}..'
          f'{WINDOW[1]} s, truth {TRUTH}')
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(int(first), int(last or first) + 1):
            bag = Path(tmp) / f'seed{seed}'
            write_offline_bag(bag, 'paper', duration=WINDOW[1] + 0.001, seed=seed,
                              parameters=TRUTH, ground_truth=False)
            rec = load_recording(bag)
            k0, k1 = (int(round(t / rec.period)) for t in WINDOW)
            t0 = time.perf_counter()
            res = fit(rec, DEFAULTS, tuple(TRUTH), k0, min(k1, rec.n - 1))
            wall = time.perf_counter() - t0
            cells = [f'{n} {100 * (res.values[n] / TRUTH[n] - 1):+.2f} % '
                     f'(1 sigma {100 * res.sigma[n] / res.values[n]:.2f} %)' for n in TRUTH]
            print(f'seed {seed}: {"; ".join(cells)}; {res.evaluations} model runs, '
                  f'{wall:.1f} s', flush=True)


if __name__ == '__main__':
    main()
