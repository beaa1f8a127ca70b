"""
The recording recipe over DDS: ``hydro_rig record``, then a lockstep rig, then the controller.

1. ``hydro_rig record`` (a process) subscribes to the rig's topic table at start-up;
2. ``hydro_rig_node -p lockstep:=true -p lockstep.wait_for:=[prv/command]`` (a process) finds
   the recorder's subscriptions on the graph and waits for them to match before sample 0;
3. a purely reactive controller (this test's own rclpy context) answers every p_a sample
   with a PRV command, for N samples, then falls silent, so the rig stops at sample N.

The bag must hold every sample 0..N of every stamped topic, without a gap or a repeat, in
both time modes (receive time, ``--use-sim-time``), and the controller's N commands.  Waits
are conditions with timeouts (the bag's closed chunks are read while it is written).
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from hydro_rig_sim.bags.continuity import bag_continuity, format_continuity
from hydro_rig_sim.rosbag.recovery import read_mcap_messages
from hydro_rig_sim.testing.process import stop_process
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64
from waiting import wait_until
import yaml

N = 2000                    # samples answered: the rig publishes samples 0..N
PERIOD_NS = 1_000_000
STAMPED = 8                 # 3 sensor + 3 true pressures, the piston, /clock
UNSTAMPED = ('/sensors/q_a', '/sensors/q_b', '/ground_truth/q_a', '/ground_truth/q_b')
TIMEOUT_S = 120.0
#: The recorder writes its backlog after the rig stopped (its callbacks are Python, ~14
#: messages a sample): on a loaded 2-core machine that takes minutes.  It only has to make
#: progress: the wait fails when no new message reaches the bag for STALL_S (a lost sample
#: stalls it: the bag never reaches N + 1), and HANG_S only guards against a hang.
STALL_S = 120.0
HANG_S = 1800.0


class Reactive(Node):
    """Answer each p_a sample with one PRV command until N answers; no start-up code."""

    def __init__(self, context):
        super().__init__('reactive_controller', context=context)
        self.answered = 0
        # a history of 1000 like the rig's samples: the recorder may lag more than rclpy's
        # usual 10 commands behind on a loaded machine (doc/recording.md)
        self.pub = self.create_publisher(Float64, 'prv/command', 1000)
        self.create_subscription(FluidPressure, 'sensors/p_a', self.on_sample, 100)

    def on_sample(self, msg):
        if self.answered < N:
            self.answered += 1
            self.pub.publish(Float64(data=6e5 + 50.0 * (msg.fluid_pressure - 1e5)))


def wait_for(cond, timeout, what, poll=None):
    wait_until(cond, what, timeout, poll or (lambda: time.sleep(0.05)))


def _samples_on_disk(bag: Path) -> dict:
    """Messages per topic in the closed chunks of the bag being written."""
    counts: dict = {}
    storage = bag / f'{bag.name}_0.mcap'
    if storage.exists():
        for _schema, channel, _message in read_mcap_messages(storage):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def _wait_for_the_bag(bag: Path, recorder) -> None:
    """Wait until the bag holds sample N of every unstamped topic and every command."""
    progress = {'counts': None, 'since': time.monotonic()}

    def written():
        all_counts = _samples_on_disk(bag)
        # progress is counted on the rig's samples and the commands (/diagnostics comes
        # every second whatever happens to the samples)
        counts = {t: n for t, n in all_counts.items() if t != '/diagnostics'}
        if counts != progress['counts']:
            progress.update(counts=counts, since=time.monotonic())
        if time.monotonic() - progress['since'] > STALL_S:
            return True       # no sample for STALL_S: the assertions below say what is kept
        return ((all(counts.get(t, 0) >= N + 1 for t in UNSTAMPED)
                 and counts.get('/prv/command', 0) >= N)     # the commands lag the samples
                or recorder.poll() is not None)

    # every poll parses the bag's closed chunks (tenths of a CPU second at the end): poll
    # slowly, so that the test does not take the CPU the recorder needs
    wait_for(written, HANG_S, 'the recorder to write sample N', lambda: time.sleep(2.0))


@pytest.mark.parametrize('sim_time', [False, True], ids=['receive_time', 'use_sim_time'])
def test_recipe_keeps_every_sample_from_sample_0(ros_context, ros_domain_id, tmp_path,
                                                 sim_time):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain_id))
    bag = tmp_path / 'bag'
    rec_log, node_log = tmp_path / 'record.log', tmp_path / 'node.log'
    recorder = node = None
    controller = Reactive(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(controller)
    try:
        with open(rec_log, 'wb') as out:           # 1. the recorder, before the rig
            recorder = subprocess.Popen(
                [sys.executable, '-m', 'hydro_rig_sim', 'record', '--out', str(bag)]
                + (['--use-sim-time'] if sim_time else []),
                stdout=out, stderr=subprocess.STDOUT, env=env)
        wait_for(lambda: b'recording ' in rec_log.read_bytes() or recorder.poll() is not None,
                 TIMEOUT_S, 'the recorder to subscribe')
        assert recorder.poll() is None, rec_log.read_text()
        with open(node_log, 'wb') as out:          # 2. the lockstep rig
            node = subprocess.Popen(
                [sys.executable, '-m', 'hydro_rig_sim.ros.app', '--ros-args',
                 '-p', 'lockstep:=true', '-p', 'lockstep.wait_for:=[prv/command]',
                 '-p', 'scenario:=paper'], stdout=out, stderr=subprocess.STDOUT, env=env)
        # 3. the controller: it only reacts; the rig's sample 0 starts the loop
        wait_for(lambda: controller.answered >= N or node.poll() is not None, TIMEOUT_S,
                 f'the controller to answer {N} samples', lambda: executor.spin_once(0.05))
        assert node.poll() is None, node_log.read_text()
        _wait_for_the_bag(bag, recorder)
        recorder.send_signal(signal.SIGINT)
        assert recorder.wait(60) == 0, rec_log.read_text()
    finally:
        for proc in (recorder, node):
            if proc is not None:
                stop_process(proc, signal.SIGINT, timeout=30)
        executor.shutdown()
        controller.destroy_node()

    report = bag_continuity(bag, PERIOD_NS)
    table = format_continuity(report)
    stamped = {t: c for t, c in report.items() if c.stamped}
    assert report['/prv/command'].messages == N, table
    for topic, c in stamped.items():
        assert (c.gaps, c.missing, c.duplicates) == (0, 0, 0), f'{topic}\n{table}'
    assert len(stamped) == STAMPED, table
    for topic, c in stamped.items():
        assert (c.first_ns, c.last_ns) == (0, N * PERIOD_NS), f'{topic}\n{table}'
        assert c.messages == N + 1, f'{topic}\n{table}'
    for topic in UNSTAMPED:
        assert report[topic].messages == N + 1, f'{topic}\n{table}'
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    clock = info['custom_data']['hydro_rig_sim.clock']
    assert clock == ('sim' if sim_time else 'receive (system)')
    if sim_time:   # bag time = /clock at reception: sim seconds from 0, within the run
        assert info['starting_time']['nanoseconds_since_epoch'] == 0
        assert info['duration']['nanoseconds'] <= N * PERIOD_NS
