#!/usr/bin/env python3
"""
Real-time benchmark of the hydro_rig node (1 kHz, every topic on).

Runs ``hydro_rig_node`` (``python -m hydro_rig_sim.ros.app``) as a separate
process in wall-clock mode with the paper scenario and ground truth on, and
subscribes to every sample topic from this (second) process, like a lab
controller would.  After a warm-up it measures for ``--duration`` seconds:

* CPU of the node process (utime+stime from /proc, share of one core);
* lag = publication time - sample instant, as measured inside the node
  (``lag_*_total`` of its /diagnostics: monotonic time when the tick's last
  publish returned minus the tick's absolute deadline) and at this subscriber
  (receive wall time - header.stamp; includes DDS delivery and this process'
  executor);
* missed ticks (node), achieved real-time factor (node, and stamps vs wall);
* lost / duplicated samples: per stamped topic, every stamp in the window must
  appear exactly once and consecutive stamps must differ by exactly one period;
  Float64 topics (no header) are counted.

Prints a small table; asserts nothing.  Needs ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
and a private ROS_DOMAIN_ID (``make bench`` sets both; by hand:
``python hydro_rig_sim/testing/isolated_dds.py -- python benchmarks/bench_node.py``).
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import struct
import subprocess
import sys
import time

import live_node

RATE_HZ = 1000.0
PERIOD_NS = 1_000_000


def _pct(values, q):
    if not values:
        return float('nan')
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--duration', type=float, default=30.0, help='measurement window [s]')
    ap.add_argument('--warmup', type=float, default=3.0, help='discarded start [s]')
    ap.add_argument('--runs', type=int, default=1, help='repeat and print each run + median')
    ap.add_argument('--params-file', action='append', default=[],
                    help='extra ROS parameter file for the node, e.g. config/recording.yaml')
    ap.add_argument('--node-arg', action='append', default=[],
                    help="extra '-p name:=value' for the node (repeatable)")
    args = ap.parse_args(argv)
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST' or \
            os.environ.get('ROS_DOMAIN_ID', '0') in ('', '0'):
        print('set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a private ROS_DOMAIN_ID '
              '(see the docstring)', file=sys.stderr)
        return 2
    results = [run_once(args) for _ in range(args.runs)]
    print_table(results, args)
    return 0


def run_once(args) -> dict:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy

    from hydro_rig_sim.interface.topics import TOPICS, msg_class

    node_cmd = [sys.executable, '-m', 'hydro_rig_sim.ros.app', '--ros-args',
                '-p', 'scenario:=paper', '-p', 'publish_ground_truth:=true',
                '-p', 'sample_rate_hz:=1000.0']
    for extra in args.node_arg:
        node_cmd += ['-p', extra]
    for path in args.params_file:
        node_cmd += ['--params-file', path]
    proc = subprocess.Popen(node_cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    sub_node = rclpy.create_node('bench_node_subscriber', context=ctx)
    try:
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor(context=ctx)
        executor_name = 'EventsExecutor'
    except ImportError:  # older rclpy
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=ctx)
        executor_name = 'SingleThreadedExecutor'
    executor.add_node(sub_node)

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_LAST)
    state = {'measuring': False}
    stamps = {}       # stamped topic -> list of stamp ns (measurement window)
    recv_lag = []     # ns, receive wall time - stamp (all stamped topics)
    counts = {}       # every sample topic -> messages in the window
    diags = []

    def stamped_cb(topic):
        unpack = struct.Struct('<iI').unpack_from
        lst = stamps.setdefault(topic, [])
        counts[topic] = 0

        def cb(raw):
            now = time.time_ns()
            if not state['measuring']:
                return
            sec, nsec = unpack(raw, 4)    # CDR: 4-byte encapsulation, then header.stamp
            stamp = sec * 1_000_000_000 + nsec
            lst.append(stamp)
            recv_lag.append(now - stamp)
            counts[topic] += 1
        return cb

    def count_cb(topic):
        counts[topic] = 0

        def cb(raw):
            if state['measuring']:
                counts[topic] += 1
        return cb

    sample_topics = [t for t in TOPICS if t.group in ('sensor', 'ground_truth')]
    for t in sample_topics:
        stamped = t.type != 'std_msgs/msg/Float64'
        sub_node.create_subscription(msg_class(t.type), t.name,
                                     stamped_cb(t.name) if stamped else count_cb(t.name),
                                     qos, raw=True)

    def diag_cb(msg):   # the node's tasks (emulator, commands, timing) as one dict
        values = {kv.key: kv.value for st in msg.status for kv in st.values}
        if 'real_time_factor' in values:
            diags.append((values, time.monotonic()))
    sub_node.create_subscription(msg_class('diagnostic_msgs/msg/DiagnosticArray'),
                                 '/diagnostics', diag_cb, 10)

    def spin_for(seconds):
        live_node.spin_for(executor, proc, seconds)

    try:
        # Wait for the node (numba cache load, DDS discovery), then warm up.
        live_node.wait_for_diagnostics(executor, proc, diags, 60.0)
        spin_for(args.warmup)
        diag_start = len(diags)
        state['measuring'] = True
        cpu0, wall0 = live_node.proc_cpu_s(proc.pid), time.monotonic()
        recv_wall0 = time.time_ns()
        spin_for(args.duration)
        cpu1, wall1 = live_node.proc_cpu_s(proc.pid), time.monotonic()
        recv_wall1 = time.time_ns()
        state['measuring'] = False
        spin_for(1.2)   # in-flight samples + one more /diagnostics
    finally:
        live_node.stop(proc)
        sub_node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=ctx)

    # Lost / duplicated: per stamped topic, stamps exactly periodic and unique.
    lost = dup = nonperiodic = 0
    spans = []
    for topic, lst in stamps.items():
        if len(lst) < 2:
            lost += 1
            continue
        ordered = sorted(lst)
        dup += len(ordered) - len(set(ordered))
        uniq = sorted(set(ordered))
        expected = (uniq[-1] - uniq[0]) // PERIOD_NS + 1
        lost += expected - len(uniq)
        nonperiodic += sum(1 for a, b in zip(uniq, uniq[1:]) if (b - a) % PERIOD_NS)
        spans.append((uniq[0], uniq[-1]))
    # Float64 topics: counts must match the stamped topics' counts.
    stamped_counts = [counts[t] for t in stamps]
    float_counts = [counts[t] for t in counts if t not in stamps]
    float_mismatch = sum(abs(c - statistics.median(stamped_counts)) for c in float_counts) \
        if stamped_counts else 0

    in_window = [d for d, _ in diags[diag_start:]]
    last = diags[-1][0]
    window_rtf = [float(d['real_time_factor']) for d in in_window]
    first_stamp = min(s for s, _ in spans) if spans else 0
    last_stamp = max(e for _, e in spans) if spans else 0
    return {
        'executor': executor_name,
        'cpu_pct': 100.0 * (cpu1 - cpu0) / (wall1 - wall0),
        'node_lag_median_us': float(last['lag_median_us_total']),
        'node_lag_p99_us': float(last['lag_p99_us_total']),
        'node_lag_max_us': float(last['lag_max_us_total']),
        'node_lag_window_p99_max_us': max(float(d['lag_p99_us_window']) for d in in_window),
        'sub_lag_median_us': _pct(recv_lag, 0.5) / 1e3,
        'sub_lag_p99_us': _pct(recv_lag, 0.99) / 1e3,
        'sub_lag_max_us': max(recv_lag) / 1e3 if recv_lag else float('nan'),
        'missed_total': int(last['ticks_missed']),
        'ticks_total': int(last['ticks']),
        'rtf_node': statistics.median(window_rtf) if window_rtf else float('nan'),
        'rtf_stamps': ((last_stamp - first_stamp) / (recv_wall1 - recv_wall0) if spans
                       else float('nan')),
        'samples_per_topic': int(statistics.median(stamped_counts)) if stamped_counts else 0,
        'topics': len(counts),
        'lost': lost, 'duplicated': dup, 'nonperiodic': nonperiodic,
        'float_count_mismatch': float_mismatch,
        'rmw': last.get('rmw', '?'),
        'scheduling': last.get('tick_thread_scheduling', '?'),
    }


def print_table(results, args):
    keys = [
        ('cpu_pct', 'node CPU [% of one core]', '{:.1f}'),
        ('node_lag_median_us', 'lag in node, median [us]', '{:.0f}'),
        ('node_lag_p99_us', 'lag in node, p99 [us]', '{:.0f}'),
        ('node_lag_max_us', 'lag in node, max [us]', '{:.0f}'),
        ('node_lag_window_p99_max_us', 'lag in node, worst 1-s p99 [us]', '{:.0f}'),
        ('sub_lag_median_us', 'lag at subscriber, median [us]', '{:.0f}'),
        ('sub_lag_p99_us', 'lag at subscriber, p99 [us]', '{:.0f}'),
        ('sub_lag_max_us', 'lag at subscriber, max [us]', '{:.0f}'),
        ('missed_total', 'missed ticks (node, since start)', '{:d}'),
        ('ticks_total', 'ticks (node, since start)', '{:d}'),
        ('rtf_node', 'real-time factor (node, median 1-s)', '{:.4f}'),
        ('rtf_stamps', 'real-time factor (stamps / wall)', '{:.4f}'),
        ('samples_per_topic', 'samples per topic in window', '{:d}'),
        ('topics', 'sample topics subscribed', '{:d}'),
        ('lost', 'lost samples (stamped topics)', '{:d}'),
        ('duplicated', 'duplicated samples', '{:d}'),
        ('nonperiodic', 'stamp steps != 1 period', '{:d}'),
        ('float_count_mismatch', 'Float64 count diff (window edges, <=2)', '{:.0f}'),
    ]
    r0 = results[0]
    print(f'hydro_rig node benchmark  {datetime.date.today().isoformat()}  '
          f"{platform.node()}  {os.cpu_count()} CPUs  rmw {r0['rmw']}  "
          f'1 kHz, paper scenario, every topic on, {args.duration:g} s window, '
          f"subscriber: separate process ({r0['executor']}), "
          f"tick thread {r0['scheduling']}")
    head = f"{'metric':40s}" + ''.join(f"{'run ' + str(i + 1):>10s}" for i in range(len(results)))
    if len(results) > 1:
        head += f"{'median':>10s}"
    print(head)
    print('-' * len(head))
    for key, label, fmt in keys:
        row = f'{label:40s}' + ''.join(f'{fmt.format(r[key]):>10s}' for r in results)
        if len(results) > 1:
            med = statistics.median(r[key] for r in results)
            cell = fmt.format(type(r0[key])(med)) if isinstance(r0[key], int) else fmt.format(med)
            row += f'{cell:>10s}'
        print(row)
    print('requirement: no sample lost or duplicated, p99 lag < 1000 us, CPU < 50 % of one core')


if __name__ == '__main__':
    sys.exit(main())
