"""
Benchmark of the recording recipe over DDS (prints, asserts nothing; doc/recording.md).

For each time mode (receive time, --use-sim-time): starts ``hydro_rig record``, then
``hydro_rig_node -p lockstep:=true -p lockstep.wait_for:=[prv/command]`` (paper scenario), as
separate processes, then a purely reactive controller in this process that answers --samples
samples; stops the recorder once the bag holds sample N and prints per topic the samples kept
of the N+1 published (0..N), gaps and repeats, and the lockstep rate the controller saw.
Needs ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a private ROS_DOMAIN_ID (`make bench`).
"""
from __future__ import annotations

import argparse
import datetime
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

from hydro_rig_sim.bags.continuity import bag_continuity
from hydro_rig_sim.rosbag.recovery import read_mcap_messages
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

PERIOD_NS = 1_000_000
TIMEOUT_S = 300.0


class Reactive(Node):
    """Answer each p_a sample with one PRV command, ``limit`` times; no start-up code."""

    def __init__(self, context, limit):
        super().__init__('reactive_controller', context=context)
        self.limit, self.answered, self.first, self.last = limit, 0, None, None
        self.pub = self.create_publisher(Float64, 'prv/command', 1000)   # see recording.md
        self.create_subscription(FluidPressure, 'sensors/p_a', self.on_sample, 100)

    def on_sample(self, _msg):
        if self.answered < self.limit:
            self.answered += 1
            self.last = time.monotonic()
            self.first = self.first or self.last
            self.pub.publish(Float64(data=8e5))


def _wait(cond, what, poll):
    deadline = time.monotonic() + TIMEOUT_S
    while not cond():
        if time.monotonic() > deadline:
            raise SystemExit(f'timed out waiting for {what}')
        poll()


def messages_on_disk(bag: Path, topic: str) -> int:
    """Count the messages of ``topic`` in the bag's MCAP file so far (0 before it exists)."""
    storage = bag / f'{bag.name}_0.mcap'
    if not storage.exists():
        return 0
    return sum(1 for _s, channel, _m in read_mcap_messages(storage) if channel.topic == topic)


def run(tmp: Path, samples: int, sim_time: bool) -> None:
    bag, log = tmp / ('sim' if sim_time else 'receive'), tmp / 'record.log'
    context = Context()
    rclpy.init(context=context)
    controller = Reactive(context, samples)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(controller)
    procs = []
    try:
        with open(log, 'wb') as out:
            procs.append(subprocess.Popen(
                [sys.executable, '-m', 'hydro_rig_sim', 'record', '--out', str(bag)]
                + (['--use-sim-time'] if sim_time else []), stdout=out,
                stderr=subprocess.STDOUT))
        _wait(lambda: b'recording ' in log.read_bytes(), 'the recorder', lambda: time.sleep(0.05))
        procs.append(subprocess.Popen(
            [sys.executable, '-m', 'hydro_rig_sim.ros.app', '--ros-args', '-p', 'lockstep:=true',
             '-p', 'lockstep.wait_for:=[prv/command]', '-p', 'scenario:=paper'],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        _wait(lambda: controller.answered >= samples, 'the controller',
              lambda: executor.spin_once(0.05))
        _wait(lambda: messages_on_disk(bag, '/sensors/q_b') > samples, 'sample N in the bag',
              lambda: time.sleep(0.5))
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGINT)
            proc.wait(30)
        executor.shutdown()
        controller.destroy_node()
        context.try_shutdown()
    rate = (samples - 1) / (controller.last - controller.first)
    print(f'## {"--use-sim-time" if sim_time else "receive time"}: {samples} answers, '
          f'lockstep {rate:.0f} ticks/s seen by the controller')
    print(f'{"topic":28} {"kept":>7} {"of":>7} {"first":>6} {"gaps":>5} {"repeats":>7}')
    for topic, c in sorted(bag_continuity(bag, PERIOD_NS).items()):
        expected = (samples if topic.endswith('/command') else
                    '-' if topic == '/diagnostics' else samples + 1)   # diagnostics: 1 Hz wall
        first = '-' if c.first_ns is None else f'{c.first_ns / 1e9:.3f}'
        gaps = f'{c.gaps:5d} {c.duplicates:7d}' if c.stamped else f'{"-":>5} {"-":>7}'
        print(f'{topic:28} {c.messages:7d} {expected:>7} {first:>6} {gaps}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--samples', type=int, default=10000, help='samples answered (N)')
    args = parser.parse_args()
    print(f'# bench_record_lockstep  {datetime.date.today()}  paper scenario, 1 kHz steps, '
          'recorder default topics')
    with tempfile.TemporaryDirectory() as tmp:
        for sim_time in (False, True):
            run(Path(tmp), args.samples, sim_time)


if __name__ == '__main__':
    main()
