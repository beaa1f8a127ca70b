"""Benchmark of `hydro_rig record` against a live node (prints, asserts nothing).

Starts hydro_rig_node (paper scenario, every topic on, 1 kHz, wall clock) as a separate
process, records every rig topic for --duration s with the Recorder, reads the bag back with
rosbags and reports per topic: messages, gaps (stamps not one period apart), duplicates, and
the recorder's CPU share. Issue 4: at 1 kHz on all topics for 60 s the bag holds every
published sample. Needs ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a private ROS_DOMAIN_ID
(`make bench` sets both).
"""
from __future__ import annotations

import argparse
import datetime
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from hydro_rig_sim.bags.recorder import Recorder

PERIOD_NS = 1_000_000
STAMPED = ("sensor_msgs/msg/FluidPressure", "sensor_msgs/msg/JointState")
RECORDING_QOS = Path(__file__).resolve().parents[1] / "config" / "recording.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="recording length [s]")
    parser.add_argument("--recording-qos", action="store_true",
                        help="start the node with config/recording.yaml (publisher depth 1000)")
    args = parser.parse_args()
    store = get_typestore(Stores.ROS2_JAZZY)
    overrides = ["--params-file", str(RECORDING_QOS)] if args.recording_qos else []
    node = subprocess.Popen([sys.executable, "-m", "hydro_rig_sim.ros.node", "--ros-args",
                             "-p", "scenario:=paper", *overrides], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "bench"
            cpu0, wall0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
            result = Recorder(out, duration=args.duration, wait=60.0, progress=None).run()
            cpu1, wall1 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
            cpu = (cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime) / (wall1 - wall0)
            print(f"# bench_record  {datetime.date.today()}  1 kHz, paper scenario, all topics, "
                  f"{args.duration:g} s, publisher depth {1000 if args.recording_qos else 10}, recorder CPU {100 * cpu:.0f} % of one core, "
                  f"{result.bytes / 1e6:.1f} MB")
            print(f"{'topic':28} {'messages':>9} {'gaps':>5} {'duplicates':>10}")
            with Reader(out) as reader:
                stamps = {c.topic: [] for c in reader.connections}
                types = {c.topic: c.msgtype for c in reader.connections}
                for conn, _, raw in reader.messages():
                    if conn.msgtype in STAMPED:
                        h = store.deserialize_cdr(raw, conn.msgtype).header.stamp
                        stamps[conn.topic].append(h.sec * 10**9 + h.nanosec)
                    else:
                        stamps[conn.topic].append(None)
            for topic in sorted(stamps):
                s = stamps[topic]
                if types[topic] in STAMPED:
                    steps = [b - a for a, b in zip(s, s[1:])]
                    gaps = sum(d > PERIOD_NS for d in steps)
                    dups = sum(d <= 0 for d in steps)
                    where = [f"{(a - s[0]) / 1e9:.3f}s+{(b - a) // PERIOD_NS - 1}"
                             for a, b in zip(s, s[1:]) if b - a > PERIOD_NS][:4]
                    print(f"{topic:28} {len(s):9d} {gaps:5d} {dups:10d}  {' '.join(where)}")
                else:
                    print(f"{topic:28} {len(s):9d} {'-':>5} {'-':>10}")
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(10)


if __name__ == "__main__":
    main()
