"""
Print the cost of fault injection and excitation segments per emulator tick.

Usage: python benchmarks/bench_faults.py [--ticks N]. Prints the median over 5 runs of the
RigEmulator tick time [us] for the paper scenario healthy, with one fault of each kind, and
for the identification scenario (chirp + PRBS segments). Asserts nothing.
"""
import argparse
import dataclasses
import statistics
import time

from hydro_rig_sim.emulator import RigEmulator
from hydro_rig_sim.faults import read_faults
from hydro_rig_sim.scenarios import load_scenario

EVERY_KIND = [
    {'id': 'dropout', 'target': 'p_a', 'kind': 'dropout', 'start': 0.0, 'duration': 0.1},
    {'id': 'stuck', 'target': 'q_a', 'kind': 'stuck', 'start': 0.0},
    {'id': 'bias', 'target': 'p_b', 'kind': 'bias', 'start': 0.0, 'magnitude': 1e5},
    {'id': 'drift', 'target': 'p_b', 'kind': 'drift', 'start': 0.0, 'magnitude': 1e4},
    {'id': 'spikes', 'target': 'p_a', 'kind': 'spikes', 'start': 0.0, 'magnitude': 1e5,
     'probability': 0.01},
    {'id': 'noise', 'target': 'q_b', 'kind': 'noise', 'start': 0.0, 'magnitude': 1e-6},
    {'id': 'scale', 'target': 'p_prv', 'kind': 'scale', 'start': 0.0, 'magnitude': 0.9},
    {'id': 'delay', 'target': 'p_prv', 'kind': 'delay', 'start': 0.0, 'magnitude': 0.01},
    {'id': 'leak', 'target': 'plant', 'kind': 'internal_leakage', 'start': 0.0,
     'magnitude': 1e-12, 'profile': 'incipient', 'ramp_time': 100.0},
    {'id': 'ext', 'target': 'plant', 'kind': 'external_leakage', 'start': 0.0,
     'magnitude': 1e-12},
    {'id': 'friction', 'target': 'plant', 'kind': 'friction', 'start': 0.0, 'magnitude': 1.1},
    {'id': 'supply', 'target': 'plant', 'kind': 'supply_drop', 'start': 0.0, 'magnitude': 0.9},
    {'id': 'spool', 'target': 'plant', 'kind': 'bdcv_stuck', 'start': 0.0},
]


def tick_us(scenario, ticks):
    emu = RigEmulator(scenario=scenario)
    emu.tick()                                   # JIT and first-tick costs
    runs = []
    for _ in range(5):
        emu.reset()
        t0 = time.perf_counter()
        for _ in range(ticks):
            emu.tick()
        runs.append((time.perf_counter() - t0) / ticks * 1e6)
    return statistics.median(runs)


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--ticks', type=int, default=2000)
    args = parser.parse_args()
    paper = load_scenario('paper')
    cases = [('paper, healthy', paper),
             ('paper, one fault of each kind (13)',
              dataclasses.replace(paper, faults=read_faults(EVERY_KIND))),
             ('identification (chirp + PRBS segments)', load_scenario('identification'))]
    print(f'RigEmulator tick, median of 5 runs of {args.ticks} ticks ({time.strftime("%F")}):')
    for name, scenario in cases:
        print(f'  {name:42s} {tick_us(scenario, args.ticks):8.1f} us/tick')


if __name__ == '__main__':
    main()
