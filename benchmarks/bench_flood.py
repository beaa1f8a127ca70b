#!/usr/bin/env python3
"""
Command-flood benchmark: the node's tick deadlines while NaN/inf/1e308 commands pour in.

Runs ``hydro_rig_node`` (1 kHz, wall clock, ground truth off) as a separate process and,
from flooder processes, publishes pre-serialized std_msgs/Float64 commands (NaN, +inf,
-inf, 1e308 in turn) on prv/command and bdcv/command as fast as they can (best effort and
reliable publishers).  Two windows of ``--duration`` s each: quiet, then flood.  Prints,
per window, the node's own figures from /diagnostics (``timing`` task: ticks missed,
lag p99/max per window), the node's CPU share (utime+stime from /proc), the commands
sent and the commands the node counted as refused/clamped.  Asserts nothing; wall-clock
figures depend on the machine's load.

    python hydro_rig_sim/testing/isolated_dds.py -- python benchmarks/bench_flood.py
"""

import argparse
import datetime
import math
import multiprocessing as mp
import os
import struct
import subprocess
import sys
import time

import live_node


def _flood(topic: str, stop, counter) -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    rclpy.init()
    node = rclpy.create_node('flooder_' + topic.split('/')[0])
    pubs = [node.create_publisher(Float64, topic, QoSProfile(depth=10, reliability=r))
            for r in (ReliabilityPolicy.BEST_EFFORT, ReliabilityPolicy.RELIABLE)]
    payloads = [b'\x00\x01\x00\x00' + struct.pack('<d', v)
                for v in (math.nan, math.inf, -math.inf, 1e308)]
    n = 0
    while not stop.is_set():
        for data in payloads:
            pubs[n & 1].publish(data)
            n += 1
        if n % 4096 == 0:
            counter.value = n
    counter.value = n
    rclpy.shutdown()


def main(argv=None) -> int:
    """Run the benchmark; print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--duration', type=float, default=20.0, help='each window [s]')
    ap.add_argument('--flooders', type=int, default=2, help='processes per command topic')
    args = ap.parse_args(argv)
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    node = subprocess.Popen([sys.executable, '-m', 'hydro_rig_sim.ros.app', '--ros-args',
                             '-p', 'publish_ground_truth:=false'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    probe = rclpy.create_node('flood_probe')
    diags = []
    probe.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diags.append(
        {kv.key: kv.value for st in m.status for kv in st.values}), 10)

    executor = SingleThreadedExecutor()
    executor.add_node(probe)

    def spin(seconds):
        live_node.spin_for(executor, node, seconds)

    def window(label, seconds):
        first = len(diags)
        cpu0, t0 = live_node.proc_cpu_s(node.pid), time.monotonic()
        spin(seconds)
        cpu = (live_node.proc_cpu_s(node.pid) - cpu0) / (time.monotonic() - t0)
        got = diags[first:]
        missed = sum(int(d['ticks_missed_window']) for d in got)
        ticks = sum(int(d['ticks_window']) for d in got)
        p99 = max((float(d['lag_p99_us_window']) for d in got), default=math.nan)
        lag_max = max((float(d['lag_max_us_window']) for d in got), default=math.nan)
        refused = sum(int(d['commands_refused_window']) + int(d['commands_clamped_window'])
                      for d in got)
        share = 100 * missed / max(ticks, 1)
        print(f'{label:6s} ticks {ticks:6d}  missed {missed:5d} ({share:5.2f} %)'
              f'  worst-window lag p99 {p99:8.1f} us  max {lag_max:9.1f} us'
              f'  node CPU {100 * cpu:5.1f} %  commands refused/clamped {refused}')
        return refused

    try:
        live_node.wait_for_diagnostics(executor, node, diags, 60)
        print(f'bench_flood {datetime.datetime.utcnow():%Y-%m-%d %H:%M} UTC, '
              f'{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}')
        spin(2.0)
        window('quiet', args.duration)
        spawn = mp.get_context('spawn')      # no fork after rclpy.init
        stop = spawn.Event()
        counters = [spawn.Value('q', 0) for _ in range(2 * args.flooders)]
        procs = [spawn.Process(target=_flood, args=(topic, stop, c))
                 for topic, c in zip(['prv/command', 'bdcv/command'] * args.flooders,
                                     counters)]
        for p in procs:
            p.start()
        spin(3.0)
        sent0, t0 = sum(c.value for c in counters), time.monotonic()
        window('flood', args.duration)
        rate = (sum(c.value for c in counters) - sent0) / (time.monotonic() - t0)
        stop.set()
        for p in procs:
            p.join(10)
        print(f'flood rate {rate:,.0f} commands/s sent (both topics)')
    finally:
        live_node.stop(node)
        executor.shutdown()
        rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
