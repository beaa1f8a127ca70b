"""
hydro_rig_node in lockstep over real DDS (child process), controller and probes here.

The node runs in a child process (hydro_rig_process); the controller and the probes in this
process on the test's own domain (ros_context).  The protocol (doc/lockstep.md): discovery,
sample 0 (stamp 0, /clock 0), then tick k+1 once every waited-for topic delivered a message
since sample k -- checked for a purely reactive controller, one that publishes before sample
0, and a silent one.

Waits are spin-until-condition with wall-clock limits; "nothing arrives" is checked by
spinning the executor for a fixed window while counting (an absence cannot be awaited).
"""

import math
import re
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from hydro_rig_sim.interface.messages import ns_from_stamp
from prv_listener import PrvListener, RELIABLE
import pytest
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from waiting import wait_until

PERIOD_NS = 1_000_000
TAU_PRV = 0.02       # s, default PRV lag
AMBIENT = 101325.0   # Pa
SILENCE_S = 1.0      # wall window in which nothing may arrive


class Controller(PrvListener):
    """
    Answer every sensors/p_prv sample with a prv/command (unless silenced); no start-up code.

    ``early``: also publish this value once, when the publisher has matched the rig (before
    sample 0: the rig settles the graph first).
    """

    def __init__(self, context, value=9e5, early=None):
        super().__init__('lockstep_test_controller', context)
        self.value, self.answer, self.early = value, True, early
        self.diagnostics, self.arrivals, self.early_sent_before_sample_0 = [], [], None
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                 RELIABLE)
        self.step_client = self.create_client(Trigger, 'step')
        # Last (doc/lockstep.md): the rig starts once it sees the command publisher.
        events = PublisherEventCallbacks(matched=self.on_matched)
        self.pub = self.create_publisher(Float64, 'prv/command', 10, event_callbacks=events)

    def on_matched(self, info):
        if self.early is not None and self.early_sent_before_sample_0 is None \
                and info.current_count > 0:
            self.early_sent_before_sample_0 = not self.samples
            self.pub.publish(Float64(data=self.early))

    def on_sample(self, msg):
        self.arrivals.append(time.monotonic())
        if self.answer:
            self.pub.publish(Float64(data=self.value))


@pytest.fixture
def controller(ros_context):
    node = Controller(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    node.executor_ = executor
    yield node
    executor.remove_node(node)
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()


def spin_until(node, condition, what, timeout=30.0):
    wait_until(condition, what, timeout, lambda: node.executor_.spin_once(timeout_sec=0.02))


def spin_for(node, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        node.executor_.spin_once(timeout_sec=0.02)


def matched(node):
    spin_until(node, lambda: node.pub.get_subscription_count() > 0
               and all(s.get_publisher_count() > 0 for s in node.subscriptions
                       if s.topic_name in ('/sensors/p_prv', '/clock')),
               'discovery of the rig process')


def _lag(commands):
    """P_PRV [Pa gauge] of ticks 1..n from 0, command i held over tick i (exact lag)."""
    a = math.exp(-PERIOD_NS * 1e-9 / TAU_PRV)
    y, out = 0.0, []
    for u in commands:
        y = a * y + (1.0 - a) * u
        out.append(y)
    return out


@pytest.mark.hydro_rig(wait_for=['prv/command'], seed=1)
def test_reactive_controller_runs_from_sample_0(hydro_rig_process, controller):
    spin_until(controller, lambda: len(controller.samples) >= 300
               and len(controller.clock) >= 300, '300 samples and /clock messages')
    stamps = [s for s, _ in controller.samples[:300]]
    assert stamps == [k * PERIOD_NS for k in range(300)]       # sample 0, none skipped
    assert controller.clock[:300] == stamps                    # /clock 0 first
    spin_until(controller, lambda: len(controller.truth) >= 300, '300 ground-truth samples')
    assert controller.truth[0] == (0, AMBIENT)                 # the initial state, stamp 0
    # The answer to sample 0 is in force for tick 1: the lag response from the start.
    assert [p - AMBIENT for _, p in controller.truth[1:300]] == pytest.approx(
        _lag([9e5] * 299), rel=1e-5)


@pytest.mark.hydro_rig(wait_for=['prv/command'], seed=2)
def test_message_before_sample_0_is_the_command_for_tick_1(ros_context, hydro_rig_process):
    node = Controller(ros_context, value=5e5, early=1.5e6)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    node.executor_ = executor
    try:
        spin_until(node, lambda: len(node.truth) >= 50, '50 ground-truth samples')
        assert node.early_sent_before_sample_0           # the premise: it was early
        assert [s for s, _ in node.truth[:50]] == [k * PERIOD_NS for k in range(50)]
        # Tick 1 runs on the early message, tick k + 2 on the answer to sample k.
        assert [p - AMBIENT for _, p in node.truth[1:50]] == pytest.approx(
            _lag([1.5e6] + [5e5] * 48), rel=1e-5)
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()


@pytest.mark.hydro_rig(wait_for=['prv/command'], seed=1)
def test_silence_stops_the_rig(hydro_rig_process, controller):
    controller.answer = False
    matched(controller)
    spin_until(controller, lambda: len(controller.samples) == 1, 'sample 0')
    spin_for(controller, SILENCE_S)
    assert [s for s, _ in controller.samples] == [0] and controller.clock == [0]
    controller.pub.publish(Float64(data=9e5))                     # the answer to sample 0
    spin_until(controller, lambda: len(controller.samples) == 2, 'sample 1')
    spin_for(controller, SILENCE_S)
    assert len(controller.samples) == 2                           # waits for the next answer
    assert controller.clock == [0, PERIOD_NS]                     # /clock k*T from 0


@pytest.mark.hydro_rig(node_params={'lockstep.steps_per_call': 5})
def test_step_service_advances_steps_per_call_ticks(hydro_rig_process, controller):
    controller.answer = False
    spin_until(controller, lambda: controller.step_client.service_is_ready()
               and all(s.get_publisher_count() > 0 for s in controller.subscriptions
                       if s.topic_name == '/sensors/p_prv'), 'the step service')
    for call in (1, 2):
        future = controller.step_client.call_async(Trigger.Request())
        spin_until(controller, future.done, f'step call {call}')
        response = future.result()
        assert response.success, response.message
        assert re.search(rf'tick {5 * call}\b', response.message)
        assert f't={0.005 * call:.6f} s' in response.message
    spin_until(controller, lambda: len(controller.samples) == 11, '11 samples')
    assert [s for s, _ in controller.samples] == [k * PERIOD_NS for k in range(11)]


@pytest.mark.hydro_rig(lockstep=False)
def test_step_service_refuses_on_the_wall_clock(hydro_rig_process, controller):
    spin_until(controller, controller.step_client.service_is_ready, 'the step service')
    future = controller.step_client.call_async(Trigger.Request())
    spin_until(controller, future.done, 'the step answer')
    assert not future.result().success
    assert 'wall clock' in future.result().message


@pytest.mark.hydro_rig(wait_for=['prv/command'], node_params={'lockstep.timeout': 0.1})
def test_timeout_guard_advances_and_reports(hydro_rig_process, controller):
    controller.answer = False
    matched(controller)
    spin_until(controller, lambda: len(controller.samples) >= 25, '25 ticks by the guard')
    # Each tick waits the 0.1 s timeout; without the wait 23 ticks take milliseconds. Half
    # the nominal span is the bound, so that late reception of the first sample on a loaded
    # two-core machine (it shortens the measured span) does not fail the test.
    span = controller.arrivals[24] - controller.arrivals[1]
    assert span >= 23 * 0.1 * 0.5

    def warned():
        for array in controller.diagnostics:
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.level == DiagnosticStatus.WARN and int(
                        values.get('lockstep_timeouts_total', 0)) >= 1:
                    return True
        return False
    spin_until(controller, warned, 'a WARN /diagnostics with lockstep timeouts')
    hydro_rig_process.stop()
    times = [float(m.group(1)) for m in re.finditer(
        r'\[WARN\] \[(\d+\.\d+)\] \[[^]]*\]: lockstep timeout: no message on prv/command '
        r'within 0\.1 s', hydro_rig_process.stderr())]
    assert len(times) >= 2                    # 25 timeouts in >= 2.5 s: logged more than once
    # At most once a second, not once a tick (0.1 s): 0.5 s leaves room for the scheduling
    # delay between the limiter's clock read and the log line's stamp on a loaded machine.
    assert all(b - a >= 0.5 for a, b in zip(times, times[1:]))


@pytest.mark.hydro_rig(wait_for=['prv/command'], seed=9, scenario='paper')
def test_two_runs_over_dds_are_bit_identical(hydro_rig_process, controller, ros_domain_id,
                                             tmp_path):
    from hydro_rig_sim.testing.process import RigProcess

    runs = []
    for run in range(2):
        rig = hydro_rig_process if run == 0 else RigProcess(
            ros_domain_id, tmp_path / 'second', scenario='paper', seed=9,
            wait_for=['prv/command'])
        if run:
            rig.start()
        controller.samples.clear()

        def from_start():
            # The first rig's last samples may still arrive after it left: take this rig's
            # own run, from its sample 0.
            starts = [i for i, s in enumerate(controller.samples) if s[0] == 0]
            return controller.samples[starts[-1]:starts[-1] + 300] if starts else []
        spin_until(controller, lambda: len(from_start()) >= 300, '300 samples from t = 0')
        runs.append(from_start())
        rig.stop()
        rig.check()
        spin_until(controller, lambda: controller.pub.get_subscription_count() == 0,
                   'the first rig to leave the graph')
    assert runs[0] == runs[1]


@pytest.mark.hydro_rig(wait_for=['prv/command'], node_params={'lockstep.timeout': 0.1})
def test_guard_names_what_discovery_and_the_barrier_missed(hydro_rig_process, ros_context):
    """No node publishes prv/command: the guard starts the run, then ticks, naming the topic."""
    listener = Node('lockstep_listener', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    stamps = []
    listener.create_subscription(FluidPressure, 'sensors/p_prv',
                                 lambda m: stamps.append(ns_from_stamp(m.header.stamp)), RELIABLE)
    executor.add_node(listener)
    listener.executor_ = executor
    try:
        # 15 ticks take >= 1.5 s: the warnings' once-a-second limit lets a second one out.
        spin_until(listener, lambda: len(stamps) >= 15, '15 samples by the guard')
    finally:
        executor.remove_node(listener)
        executor.shutdown(timeout_sec=1.0)
        listener.destroy_node()
    hydro_rig_process.stop()
    text = hydro_rig_process.stderr()
    assert re.search(r'\[WARN\].*lockstep timeout: discovery waited 0\.1 s for a publisher on '
                     r'/prv/command; published sample 0 anyway', text), text
    assert re.search(r'\[WARN\].*lockstep timeout: no message on prv/command within 0\.1 s',
                     text), text
