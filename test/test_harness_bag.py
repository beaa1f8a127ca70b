"""RigHarness.save_bag: the in-process run as a rosbag2 (MCAP) bag, and trace time on reset."""

from hydro_rig_sim.bags.continuity import bag_continuity
from hydro_rig_sim.constants import ATMOSPHERIC_PRESSURE
from hydro_rig_sim.errors import BagError
import numpy as np
import pytest
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64
from test_bags_batch import read_with_mcap_js
import yaml

TS = get_typestore(Stores.ROS2_JAZZY)
PERIOD_NS = 1_000_000
HEADER_TYPES = ('sensor_msgs/msg/FluidPressure', 'sensor_msgs/msg/JointState')


class Controller(Node):
    """Answer each p_a sample with a PRV command that grows by 1 kPa; one command at match."""

    def __init__(self, context):
        super().__init__('controller', context=context)
        self.sent = []
        self.pub = self.create_publisher(Float64, 'prv/command', 10)
        self.create_subscription(FluidPressure, 'sensors/p_a', self.on_sample, 10)
        self.timer = self.create_timer(0.005, self.kickoff)

    def send(self):
        value = 8e5 + 1e3 * len(self.sent)
        self.sent.append(value)
        self.pub.publish(Float64(data=value))

    def kickoff(self):
        if self.pub.get_subscription_count() > 0:
            self.timer.cancel()
            self.send()

    def on_sample(self, _msg):
        self.send()


def _read(path):
    """{topic: [(bag time, decoded message)]} and {topic: type}."""
    out = {}
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, TS.deserialize_cdr(raw, conn.msgtype)))
    return out, types


def _stamp(msg):
    stamp = msg.clock if hasattr(msg, 'clock') else msg.header.stamp
    return stamp.sec * 10**9 + stamp.nanosec


@pytest.mark.hydro_rig(scenario='paper', seed=3)
def test_save_bag_holds_every_sample_and_every_command(hydro_rig, ros_context, tmp_path):
    controller = Controller(ros_context)
    hydro_rig.add_node(controller, wait_for=['prv/command'])
    hydro_rig.run_for(0.3)
    path = hydro_rig.save_bag(tmp_path / 'run')
    assert path == tmp_path / 'run'
    msgs, types = _read(path)
    end_ns = round(hydro_rig.t * 1e9)
    # every stamped rig topic: one sample per tick, no gap, up to the last tick
    report = bag_continuity(path, PERIOD_NS)
    stamped = [t for t, c in report.items() if c.stamped]
    assert len(stamped) == 8    # 3 sensor + 3 true pressures, the piston, /clock
    for topic in stamped:
        c = report[topic]
        assert (c.gaps, c.missing, c.duplicates) == (0, 0, 0), topic
        assert _stamp(msgs[topic][-1][1]) == end_ns, topic
        assert c.messages >= 300, topic
    # bag time = simulation time: the tick's /clock; ground truth carries no sensor lag
    for topic in ('/clock', '/ground_truth/p_a', '/ground_truth/piston'):
        assert all(t == _stamp(m) for t, m in msgs[topic]), topic
    # ground truth = the harness' trace, tick for tick (absolute Pa in the bag)
    trace = hydro_rig.trace()
    p_a = {_stamp(m): m.fluid_pressure for _, m in msgs['/ground_truth/p_a']}
    for t, value in zip(trace['t'], trace['p_a']):
        assert p_a[round(t * 1e9)] == value + ATMOSPHERIC_PRESSURE
    # every command the controller sent, in order, logged at the tick it answers
    commands = msgs['/prv/command']
    assert [m.data for _, m in commands] == controller.sent
    times = [t for t, _ in commands]
    assert times == sorted(times) and times[-1] == end_ns
    assert types['/bdcv/command'] == 'std_msgs/msg/Float64' and '/bdcv/command' not in msgs
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['custom_data']['hydro_rig_sim.clock'] == 'sim'
    assert info['custom_data']['hydro_rig_sim.scenario'] == 'paper'
    controller.destroy_node()


def test_trace_stamps_and_bag_continue_across_reset(hydro_rig, tmp_path):
    hydro_rig.command(prv=1e6)
    hydro_rig.run_for(0.025)
    hydro_rig.reset()
    hydro_rig.command(prv=5e5)
    hydro_rig.run_for(0.005)
    trace = hydro_rig.trace()
    assert hydro_rig.t == pytest.approx(0.030)
    np.testing.assert_allclose(trace['t'], np.arange(26, 31) * 1e-3, rtol=0, atol=1e-12)
    msgs, _ = _read(hydro_rig.save_bag(tmp_path / 'after_reset'))
    # the bag holds the run since the reset, at the same times as the trace
    for topic in ('/clock', '/sensors/p_a', '/ground_truth/piston'):
        assert [_stamp(m) for _, m in msgs[topic]] == list(range(26, 31) * np.int64(10**6))
    assert [_stamp(m) * 1e-9 for _, m in msgs['/ground_truth/p_prv']] == pytest.approx(
        list(trace['t']), abs=1e-12)
    # command() values are messages on their topic, at the time they were set
    assert [(t, m.data) for t, m in msgs['/prv/command']] == [(25_000_000, 5e5)]
    with pytest.raises(BagError, match='exists already'):
        hydro_rig.save_bag(tmp_path / 'after_reset')


def test_foxglove_reader_reads_a_saved_bag(hydro_rig, tmp_path):
    """@mcap/core (the Foxglove app's reader) reads what rosbags reads, CRCs checked."""
    hydro_rig.command(bdcv=0.5)
    hydro_rig.run_for(0.05)
    path = hydro_rig.save_bag(tmp_path / 'fox')
    js = read_with_mcap_js(path / 'fox_0.mcap')
    msgs, _ = _read(path)
    assert js['done']
    for reader in ('indexed', 'stream'):
        assert {t: v['count'] for t, v in js[reader].items()} == {
            t: len(v) for t, v in msgs.items()}
        assert js[reader]['/clock']['first'] == '0'   # /clock 0 comes before tick 1
        assert js[reader]['/clock']['last'] == '50000000'
