"""
Soak benchmark: the rig node for an hour with a recorder on every topic (prints, asserts nothing).

Starts ``hydro_rig_node`` (default parameters, paper scenario, wall clock, 1 kHz) and
``hydro_rig record`` (default arguments: every topic the node publishes) as separate
processes, samples the node's resident memory and CPU time every ``--sample-every`` s, and at
the end reads the bag back and prints: samples lost and stamp gaps per stamped topic (header
stamps must run on one period apart), duplicates, message counts of the unstamped topics, the
node's RSS growth after warm-up, and the ticks the node missed (from its last /diagnostics).
Needs ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a private ROS_DOMAIN_ID (`make soak` sets
both).

    python benchmarks/soak.py [--duration 3600] [--keep DIR]
"""

import argparse
import datetime
import os
from pathlib import Path
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from hydro_rig_sim.bags.continuity import bag_continuity, format_continuity
from live_node import proc_cpu_s, stop
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

PERIOD_NS = 1_000_000
WARM_UP_S = 60.0


def proc_rss_kib(pid: int) -> int:
    """Resident set size of a process [KiB] from /proc."""
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    return 0


def last_diagnostics(bag: Path) -> dict:
    """Key/values of the rig node's statuses in the last /diagnostics message of the bag."""
    store = get_typestore(Stores.ROS2_JAZZY)
    last = None
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, _, raw in reader.messages(connections=conns):
            last = (conn, raw)
    if last is None:
        return {}
    msg = store.deserialize_cdr(last[1], last[0].msgtype)
    return {f'{s.name}/{kv.key}': kv.value for s in msg.status for kv in s.values}


def wait_for_text(path: Path, text: bytes, proc, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while text not in path.read_bytes():
        if proc.poll() is not None or time.monotonic() > deadline:
            sys.exit(f'soak: error: {path.name}: no {text.decode()!r} '
                     f'(exit {proc.poll()}):\n{path.read_text()[-2000:]}')
        time.sleep(0.1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--duration', type=float, default=3600.0, help='recording length [s]')
    parser.add_argument('--sample-every', type=float, default=10.0,
                        help='memory/CPU sampling period [s]')
    parser.add_argument('--keep', metavar='DIR', help='keep the bag in DIR (default: deleted)')
    args = parser.parse_args()

    work = Path(tempfile.mkdtemp(prefix='hydro_rig_soak-'))
    bag = work / 'bag'
    node_log, rec_log = work / 'node.log', work / 'record.log'
    with open(node_log, 'wb') as out:
        node = subprocess.Popen([sys.executable, '-m', 'hydro_rig_sim.ros.app', '--ros-args',
                                 '-p', 'scenario:=paper'], stdout=out, stderr=subprocess.STDOUT)
    recorder = None
    samples = []   # (t since recording start [s], node RSS [KiB], node CPU [s])
    try:
        wait_for_text(node_log, b'ready', node, 60)
        with open(rec_log, 'wb') as out:
            recorder = subprocess.Popen(
                [sys.executable, '-m', 'hydro_rig_sim', 'record', '--out', str(bag),
                 '--duration', str(args.duration), '--wait', '30'],
                stdout=out, stderr=subprocess.STDOUT)
        wait_for_text(rec_log, b'recording ', recorder, 60)
        start = time.monotonic()
        while recorder.poll() is None:
            samples.append((time.monotonic() - start, proc_rss_kib(node.pid),
                            proc_cpu_s(node.pid)))
            try:
                recorder.wait(args.sample_every)
            except subprocess.TimeoutExpired:
                pass
        if recorder.returncode != 0:
            sys.exit(f'soak: error: recorder exited {recorder.returncode}:\n'
                     f'{rec_log.read_text()[-2000:]}')
    finally:
        for proc in (recorder, node):
            if proc is not None:
                stop(proc, signal.SIGINT)

    t_read = time.monotonic()
    report = bag_continuity(bag, PERIOD_NS)
    diag = last_diagnostics(bag)
    read_s = time.monotonic() - t_read
    stamped = [c for t, c in report.items() if c.stamped and t != '/clock']
    warm = [s for s in samples if s[0] >= WARM_UP_S] or samples
    cpu = ((samples[-1][2] - samples[0][2]) / (samples[-1][0] - samples[0][0])
           if len(samples) > 1 and samples[-1][0] > samples[0][0] else float('nan'))
    print(f'# soak  {datetime.datetime.now().isoformat(timespec="minutes")}  '
          f'{platform.node()} {os.cpu_count()} cores, Python {platform.python_version()}; '
          f'node: default parameters, paper scenario, 1 kHz wall clock; '
          f'recorder: hydro_rig record (default), {args.duration:g} s')
    print(format_continuity(report))
    print(f'samples lost (stamped topics): {sum(c.missing for c in stamped)} in '
          f'{sum(c.gaps for c in stamped)} gaps; duplicates {sum(c.duplicates for c in stamped)}; '
          f'{sum(c.messages for c in stamped)} stamped samples on {len(stamped)} topics')
    if warm:
        print(f'node RSS: {warm[0][1] / 1024:.1f} MiB at {warm[0][0]:.0f} s -> '
              f'{warm[-1][1] / 1024:.1f} MiB at {warm[-1][0]:.0f} s '
              f'(growth {(warm[-1][1] - warm[0][1]) / 1024:+.1f} MiB); '
              f'max {max(s[1] for s in samples) / 1024:.1f} MiB; '
              f'node CPU {100 * cpu:.1f} % of a core')
    missed = {k: v for k, v in diag.items() if 'miss' in k.lower() or 'tick' in k.lower()}
    print('node diagnostics at the end: ' + ('; '.join(f'{k} = {v}' for k, v in missed.items())
                                             or 'no /diagnostics in the bag'))
    print(f'bag: {sum(p.stat().st_size for p in bag.iterdir()) / 1e9:.2f} GB, '
          f'read back in {read_s:.0f} s')
    if args.keep:
        shutil.move(str(bag), args.keep)
    shutil.rmtree(work, ignore_errors=True)


if __name__ == '__main__':
    main()
