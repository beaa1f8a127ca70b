"""
Lockstep starts with the rig's first sample, in-process (RigHarness): three controllers.

The protocol (doc/lockstep.md): discovery, then sample 0 (the initial state at t = 0, stamp
0, /clock 0), then tick k+1 once every waited-for topic delivered since sample k.  The PRV
outlet is a first-order lag of its setpoint (tau_prv), so the plant's answer to the commands
says which command was in force for which tick.
"""

import math

from hydro_rig_sim.interface.messages import ns_from_stamp
from hydro_rig_sim.testing.harness import HarnessTimeout
from hydro_rig_sim.testing.isolated_dds import allocate_domain_id
import numpy as np
from prv_listener import PrvListener, RELIABLE
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

T = 1e-3                    # s, sample period
TAU_PRV = 0.02              # s, default PRV lag
AMBIENT = 101325.0          # Pa, default ambient pressure
QUANT = 93.08               # Pa, pressure ADC step (sensor table)


class Reactive(PrvListener):
    """Answer every sensors/p_prv sample with one prv/command; no start-up code."""

    def __init__(self, context, value=8e5, silent_after=None):
        super().__init__('reactive', context)
        self.value, self.silent_after = value, silent_after
        self.sent = []
        self.pub = self.create_publisher(Float64, 'prv/command', 10)

    def publish(self, value):
        self.sent.append(value)
        self.pub.publish(Float64(data=value))

    def on_sample(self, msg):
        if self.silent_after is None or len(self.samples) <= self.silent_after:
            self.publish(self.value)


def _lag(commands):
    """P_PRV [Pa gauge] of ticks 1..n from 0, command i held over tick i (exact lag)."""
    a = math.exp(-T / TAU_PRV)
    y, out = 0.0, []
    for u in commands:
        y = a * y + (1.0 - a) * u
        out.append(y)
    return np.array(out)


@pytest.mark.hydro_rig(sensors={'p_prv': {'noise_sigma': 0.0}})
def test_reactive_controller_runs_from_sample_0(hydro_rig, ros_context):
    controller = Reactive(ros_context, value=8e5)
    hydro_rig.add_node(controller, wait_for=['prv/command'])
    initial = hydro_rig.truth
    hydro_rig.step(20)
    stamps = [k * 1_000_000 for k in range(21)]
    assert [s for s, _ in controller.samples] == stamps        # sample 0, then one per tick
    assert controller.clock == stamps                          # /clock 0 first
    assert [s for s, _ in controller.truth] == stamps
    assert controller.truth[0][1] == initial['p_prv'] + AMBIENT   # sample 0: the state at 0
    assert abs(controller.samples[0][1] - AMBIENT - initial['p_prv']) <= QUANT / 2
    assert len(controller.sent) == 21                          # its answers to samples 0..20
    trace = hydro_rig.trace()
    np.testing.assert_allclose(trace['t'], np.arange(1, 21) * T, rtol=0, atol=1e-12)
    # The answer to sample 0 is in force for tick 1: the lag response from the start.
    np.testing.assert_allclose(trace['p_prv'], _lag([8e5] * 20), rtol=1e-5)
    np.testing.assert_allclose([p - AMBIENT for _, p in controller.truth[1:]],
                               trace['p_prv'], rtol=0, atol=1e-6)


def test_message_before_sample_0_is_the_command_for_tick_1(hydro_rig, ros_context):
    controller = Reactive(ros_context, value=5e5)
    hydro_rig.add_node(controller, wait_for=['prv/command'])
    controller.publish(1.5e6)          # before sample 0: discovery of the node is done
    hydro_rig.step(30)
    assert controller.samples[0][0] == 0
    # Tick 1 runs on the early message, tick k + 2 on the answer to sample k.
    np.testing.assert_allclose(hydro_rig.trace()['p_prv'], _lag([1.5e6] + [5e5] * 29),
                               rtol=1e-5)


def test_silence_stops_the_rig_and_names_the_topic(hydro_rig, ros_context):
    controller = Reactive(ros_context, silent_after=7)       # answers samples 0..6
    hydro_rig.add_node(controller, wait_for=['prv/command'])
    hydro_rig.step(6)
    hydro_rig.timeout = 0.3
    with pytest.raises(HarnessTimeout, match=r'a message on prv/command since sample 7 '
                                             r'\(t=0\.007000 s\)'):
        hydro_rig.step(2)              # tick 7 runs on the answer to sample 6, then it waits
    assert hydro_rig.t == pytest.approx(0.007) and len(hydro_rig.trace()['t']) == 7
    assert len(controller.samples) == 8


def test_subscription_of_another_participant_gets_sample_0(hydro_rig, ros_context):
    """Discovery waits for a subscription on the graph (here a second context's node)."""
    other = Context()
    rclpy.init(context=other, domain_id=ros_context.get_domain_id())
    listener = Node('recorder_like', context=other)
    executor = SingleThreadedExecutor(context=other)
    got = []
    try:
        listener.create_subscription(FluidPressure, 'sensors/p_a',
                                     lambda m: got.append(ns_from_stamp(m.header.stamp)), RELIABLE)
        executor.add_node(listener)
        hydro_rig.step(3)                   # no wait_for: sample 0 once discovery settled
        hydro_rig.spin_until(lambda: (executor.spin_once(timeout_sec=0.01), len(got))[1] >= 4,
                             'the other participant to receive 4 samples')
        assert got == [0, 1_000_000, 2_000_000, 3_000_000]
    finally:
        executor.shutdown(timeout_sec=1.0)
        listener.destroy_node()
        other.try_shutdown()


def test_discovery_waits_for_every_subscription_the_rig_can_match(hydro_rig, ros_context):
    """A default-QoS subscription counts; one the rig's writer cannot serve (QoS, type) not."""
    from hydro_rig_sim.ros.lockstep import Discovery
    other = Context()
    rclpy.init(context=other, domain_id=ros_context.get_domain_id())
    listener = Node('recorder_like', context=other)
    try:
        listener.create_subscription(FluidPressure, 'sensors/p_a', lambda m: None, 10)
        listener.create_subscription(FluidPressure, 'sensors/p_b', lambda m: None, QoSProfile(
            depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        listener.create_subscription(Float64, 'sensors/p_prv', lambda m: None, 10)  # wrong type
        rig = hydro_rig.node
        hydro_rig.spin_until(lambda: all(rig.get_subscriptions_info_by_topic(t) for t in
                                         ('/sensors/p_a', '/sensors/p_b', '/sensors/p_prv')),
                             'the graph to show the three subscriptions')
        discovery = Discovery(rig, lambda: ())
        assert discovery.subscriptions_to_match(rig.publisher('sensors/p_a')) == 1
        assert discovery.subscriptions_to_match(rig.publisher('sensors/p_b')) == 0
        assert discovery.subscriptions_to_match(rig.publisher('sensors/p_prv')) == 0
    finally:
        listener.destroy_node()
        other.try_shutdown()


def test_node_on_another_domain_times_out_with_the_fix(hydro_rig, ros_context):
    domain, fd = allocate_domain_id()
    other = Context()
    rclpy.init(context=other, domain_id=domain)
    node = Reactive(other)
    try:
        hydro_rig.timeout = 0.5
        with pytest.raises(HarnessTimeout) as info:
            hydro_rig.add_node(node, wait_for=['prv/command'])
        text = str(info.value)
        assert 'timed out' in text and "node 'reactive' is on another rclpy context" in text
        assert f'domain {domain}, the harness is on domain {ros_context.get_domain_id()}' in text
        assert 'create it with context=hydro_rig.context' in text and '\n' not in text
    finally:
        hydro_rig.executor.remove_node(node)
        node.destroy_node()
        other.try_shutdown()
        import os
        os.close(fd)


class BdcvAnswer(Node):
    """Answer every sensors/p_prv sample with bdcv/command 1.0 (the default: no effect)."""

    def __init__(self, context):
        super().__init__('bdcv_answer', context=context)
        self.count = 0
        self.create_subscription(FluidPressure, 'sensors/p_prv', self.on_sample, RELIABLE)
        self.pub = self.create_publisher(Float64, 'bdcv/command', 10)

    def on_sample(self, _msg):
        self.count += 1
        self.pub.publish(Float64(data=1.0))


def test_node_added_after_sample_0_counts_from_the_next_sample(hydro_rig, ros_context):
    first = Reactive(ros_context, value=8e5)
    hydro_rig.add_node(first, wait_for=['prv/command'])
    hydro_rig.step(5)
    second = BdcvAnswer(ros_context)
    hydro_rig.add_node(second, wait_for=['bdcv/command'])   # it never saw sample 5
    hydro_rig.step(5)
    assert hydro_rig.t == pytest.approx(0.010) and second.count == 5   # samples 6..10
    np.testing.assert_allclose(hydro_rig.trace()['p_prv'], _lag([8e5] * 10), rtol=1e-5)
