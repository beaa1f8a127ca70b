"""
The node's Foxglove live view (-p foxglove.port:=N), seen by a WebSocket client.

In-process tests use their own rclpy Context, the node, a probe node with raw (CDR)
subscriptions and a SingleThreadedExecutor; the node is ticked with ``step(n)`` and every
wait is a condition with a timeout.  The client is test_live_view.FoxgloveClient.  The last
two tests run the installed executable (one-line error, exit 2; the no-authentication
warning).
"""

import os
import signal
import socket
import subprocess

import console_rig
from hydro_rig_sim.constants import ATMOSPHERIC_PRESSURE
from hydro_rig_sim.errors import ParameterError
from hydro_rig_sim.interface.topics import tick_topics
from hydro_rig_sim.ros.node import HydroRigNode
from hydro_rig_sim.testing.process import stop_process
from hypothesis import given, HealthCheck, settings, strategies as st
from processes import free_port, LoggedProcess, node_cmd
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from test_live_view import FoxgloveClient
from waiting import spin_until, wait_until

NS = console_rig.NS
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def stamp_of(cdr):
    """Return the header stamp [ns] of a FluidPressure CDR message (after the 4-byte header)."""
    return (int.from_bytes(cdr[4:8], 'little', signed=True) * 1_000_000_000
            + int.from_bytes(cdr[8:12], 'little'))


class Rig(console_rig.Rig):
    """console_rig's Rig (a node with a live view, one executor) plus a probe node."""

    def __init__(self, *params):
        """Create the context, the node (namespace /rig1) and the probe."""
        super().__init__(*params)
        self.probe = rclpy.create_node('probe', context=self.ctx)
        self.executor.add_node(self.probe)
        self.dds = {}

    def listen_raw(self, topic):
        """Subscribe to ``topic`` as raw CDR; keep {stamp: bytes}."""
        box = self.dds.setdefault(topic, {})
        self.probe.create_subscription(FluidPressure, topic,
                                       lambda data: box.__setitem__(stamp_of(data), data),
                                       RELIABLE, raw=True)
        return box

    def spin_until(self, condition, timeout=15.0, what='condition'):
        """Spin the executor until ``condition()``."""
        spin_until(self.executor, condition, what, timeout)

    def step(self, n, topic):
        """Run n ticks in batches of 10 and wait until the probe has each on ``topic``."""
        for _ in range(n // 10):
            self.node.step(10)
            last = self.node.stamp_ns(self.node.tick_count)
            self.spin_until(lambda: last in self.dds[topic], what=f'tick {last} on {topic}')

    def close(self):
        """Destroy everything (the node's destroy closes its live view)."""
        self.probe.destroy_node()
        super().close()


@pytest.fixture
def rig():
    """Return a Rig at its defaults (at rest: no scenario, PRV setpoint 0)."""
    r = Rig()
    yield r
    r.close()


def test_node_serves_the_cdr_it_publishes_decimated_with_sim_time(rig):
    p_a, truth = f'{NS}/sensors/p_a', f'{NS}/ground_truth/p_a'
    dds = rig.listen_raw(p_a)
    rig.spin_until(lambda: rig.node.publisher('sensors/p_a').get_subscription_count() > 0,
                   what='the probe matched')
    client = FoxgloveClient(rig.port, subscribe=[p_a, truth])
    try:
        # Every sample topic, in the node's namespace.
        expected = {f'{NS}/{t.name}' for t in tick_topics(ground_truth=True)}
        expected.add(f'{NS}/ground_truth/faults')      # the console's fault labels
        client.wait_for(lambda: set(client.channels) == expected, what='advertise')
        client.wait_for(lambda: client.messages.get(p_a) and client.messages.get(truth),
                        poke=lambda: rig.step(10, p_a), what='the first live samples')
        rig.step(300, p_a)
        last = rig.node.stamp_ns(rig.node.tick_count // 10 * 10)
        client.wait_for(lambda: client.messages[p_a][-1][0] == last
                        and client.messages[truth][-1][0] == last and client.times
                        and client.times[-1] == last, what='the live samples of 300 ticks')
        live = client.messages[p_a]
        assert len(live) >= 30
        # The same bytes as on DDS, for the same instants.
        assert all(data == dds[t] for t, data in live)
        # Decimated to 100 Hz of 1 kHz: every 10th tick, no gap; server time = sample time.
        period = rig.node.period_ns
        assert {b[0] - a[0] for a, b in zip(live, live[1:])} == {10 * period}
        assert all(b - a == 10 * period for a, b in zip(client.times, client.times[1:]))
        # The rig at rest: absolute pressure = ambient (truth exactly, the sensor in its noise).
        sigma = rig.node.config.sensors['p_a'].noise_sigma
        for _, msg in client.decoded(truth, 'sensor_msgs/msg/FluidPressure'):
            assert msg.fluid_pressure == pytest.approx(ATMOSPHERIC_PRESSURE, abs=1.0)
            assert msg.variance == 0.0
        for _, msg in client.decoded(p_a, 'sensor_msgs/msg/FluidPressure'):
            assert abs(msg.fluid_pressure - ATMOSPHERIC_PRESSURE) < 6 * sigma
            assert msg.variance == pytest.approx(sigma ** 2) and msg.header.frame_id == 'p_a'
        # /diagnostics reports the live view: where, how fast, nothing dropped.
        status = rig.node.diagnostics_snapshot().extra['foxglove_live_view']
        ticks = rig.node.tick_count // 10
        assert status.startswith(f'ws://127.0.0.1:{rig.port}, 100 Hz, {ticks} ticks offered, '
                                 f'0 dropped'), status
    finally:
        client.close()


def test_rate_changes_live_and_out_of_range_is_refused(rig):
    p_b = f'{NS}/sensors/p_b'
    rig.listen_raw(p_b)
    rig.spin_until(lambda: rig.node.publisher('sensors/p_b').get_subscription_count() > 0,
                   what='the probe matched')
    client = FoxgloveClient(rig.port, subscribe=[p_b])
    try:
        client.wait_for(lambda: client.messages.get(p_b), poke=lambda: rig.step(10, p_b),
                        what='the first live samples')
        rig.step(100 - rig.node.tick_count % 100, p_b)          # up to a multiple of 100
        for bad in (0.0, -5.0, 1e6):
            result = rig.node.set_parameters([Parameter('foxglove.rate_hz', value=bad)])[0]
            assert not result.successful, bad
        assert rig.node.set_parameters([Parameter('foxglove.rate_hz', value=20.0)])[0].successful
        assert rig.node.config.foxglove_rate_hz == 20.0
        start = rig.node.tick_count
        rig.step(200, p_b)
        end = rig.node.stamp_ns(start + 200)
        client.wait_for(lambda: client.messages[p_b][-1][0] == end, what='the 20 Hz samples')
        after = [t for t, _ in client.messages[p_b] if t > rig.node.stamp_ns(start)]
        period = rig.node.period_ns
        assert [(t - rig.node.stamp_ns(start)) // period for t in after] == [50, 100, 150, 200]
    finally:
        client.close()


@pytest.fixture(scope='module')
def module_rig():
    """Return one Rig for the property test (a node per example would take minutes)."""
    r = Rig()
    yield r
    r.close()


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rate=st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.floats(0.05, 2e5), st.integers(-10, 10**6)))
def test_any_live_rate_is_applied_exactly_or_refused(module_rig, rate):
    node = module_rig.node
    before = node.config.foxglove_rate_hz
    result = node.set_parameters([Parameter('foxglove.rate_hz', value=rate)])[0]
    accepted = (isinstance(rate, float) and 0.1 <= rate <= 1e5)   # declared type and range
    assert result.successful == accepted, (rate, result.reason)
    if accepted:
        assert node.config.foxglove_rate_hz == rate
        assert node.diagnostics_snapshot().extra['foxglove_live_view'].split(', ')[1] == (
            f'{1000.0 / max(1, round(1000.0 / rate)):g} Hz')
    else:
        assert node.config.foxglove_rate_hz == before
    node.step(10)   # the tick path runs with whatever is in force


def test_port_in_use_and_bad_host_are_parameter_errors_naming_them():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        with socket.socket() as busy:
            busy.bind(('127.0.0.1', 0))
            busy.listen()
            port = busy.getsockname()[1]
            in_use = rf'^foxglove\.port: {port} is already in use'
            with pytest.raises(ParameterError, match=in_use):
                HydroRigNode(context=ctx, cli_args=['--ros-args', '-p', f'foxglove.port:={port}'])
        with pytest.raises(ParameterError, match=r'^foxglove\.host: '):
            HydroRigNode(context=ctx, cli_args=['--ros-args', '-p', f'foxglove.port:={port}',
                                                '-p', 'foxglove.host:=no-such-host.invalid'])
        with pytest.raises(ParameterError, match=r'^foxglove\.port: '):
            HydroRigNode(context=ctx, cli_args=['--ros-args', '-p', 'foxglove.port:=70000'])
        with pytest.raises(ParameterError, match=r'^foxglove\.prot: unknown parameter; did you '
                                                 r'mean foxglove\.port[,?]'):
            HydroRigNode(context=ctx, cli_args=['--ros-args', '-p', 'foxglove.prot:=8765'])
    finally:
        rclpy.try_shutdown(context=ctx)


def test_executable_port_in_use_is_one_line_exit_2():
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = subprocess.run(node_cmd() + ['--ros-args', '-p', f'foxglove.port:={port}'],
                              capture_output=True, text=True, timeout=120, env=os.environ)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines == [lines[0]] and lines[0].startswith(
        f'hydro_rig_node: error: foxglove.port: {port} is already in use'), proc.stderr


def test_executable_warns_off_the_default_host_and_serves(tmp_path):
    port = free_port()
    node = LoggedProcess(node_cmd() + ['--ros-args', '-p', f'foxglove.port:={port}',
                                       '-p', 'foxglove.host:=localhost'],
                         tmp_path / 'node.log', env=os.environ)
    client = None
    try:
        wait_until(lambda: 'Foxglove console: ws://' in node.text()
                   or node.proc.poll() is not None, 'the console to start', timeout=60)
        assert node.proc.poll() is None, node.text()
        assert 'no authentication' in node.text()
        client = FoxgloveClient(port, subscribe=['/sensors/p_a'], host='localhost')
        client.wait_for(lambda: client.messages.get('/sensors/p_a'), timeout=30,
                        what='live samples from the process')
    finally:
        if client is not None:
            client.close()
        stop_process(node.proc, signal.SIGINT, timeout=30)
    assert node.proc.returncode == 0, node.text()
