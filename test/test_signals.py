"""
SIGINT and SIGTERM end the node promptly in every state, without a traceback.

Issue 17, item 6: SIGTERM during the start-up compile ended the node 8 s later with
"context is invalid"; during a 1e5-step ``step`` call 8.4 s later with a reply claiming every
tick; during a 1e6-step call it still ran after 40 s.  EXIT_BOUND_S is a bound for a hang,
generous for a loaded 2-core machine, not a speed figure.

Every node process and probe runs on a ROS domain of the test's own (the plugin's
``ros_domain_id``), not on the session's: a server another test left in this process
(rclpy keeps a destroyed lifecycle node's change_state/get_state servers in the graph
until its state machine is garbage-collected) would otherwise answer ``service_is_ready``
before the child's own server is discovered, and the request, sent to that dead server
only, would never be answered.
"""
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

from hydro_rig_sim.ros.node import HydroRigNode
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from processes import LoggedProcess, node_cmd
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

#: Longest time from the signal to the exit of the node process [s] (a hang bound).
EXIT_BOUND_S = 2.0
#: Longest wait for a state to be reached (start-up under load, cold compile) [s].
STATE_TIMEOUT_S = 180.0
SIGNALS = [signal.SIGINT, signal.SIGTERM]
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class Node(LoggedProcess):
    """A node process writing its log to a file."""

    def __init__(self, args, log: Path, domain_id: int, env=None):
        env = dict(os.environ if env is None else env, ROS_DOMAIN_ID=str(domain_id))
        super().__init__(node_cmd() + args, log, env)

    def wait_for(self, condition, what, spin=None):
        deadline = time.monotonic() + STATE_TIMEOUT_S
        while not condition():
            assert self.proc.poll() is None, f'node exited before {what}:\n{self.text()}'
            assert time.monotonic() < deadline, f'timed out waiting for {what}:\n{self.text()}'
            if spin is not None:
                spin()
            else:
                time.sleep(0.02)

    def signal_and_wait(self, sig) -> float:
        """Send ``sig``; return the seconds to the exit (killed and failed after the bound)."""
        t0 = time.monotonic()
        self.proc.send_signal(sig)
        try:
            self.proc.wait(EXIT_BOUND_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f'no exit within {EXIT_BOUND_S} s of {sig!r}:\n{self.text()}')
        return time.monotonic() - t0

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def _clean_exit(node: Node):
    assert node.proc.returncode == 0, node.text()
    assert 'Traceback' not in node.text() and 'RCLError' not in node.text(), node.text()


@pytest.fixture
def context(ros_domain_id):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_signal_during_the_start_up_compile(sig, tmp_path, ros_domain_id):
    """A cold numba cache: the signal arrives while the kernels compile (before 'ready')."""
    cache = tmp_path / 'numba_cache'
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    node = Node([], tmp_path / 'node.log', ros_domain_id, env)
    try:
        node.wait_for(lambda: cache.is_dir() and any(cache.rglob('*.nbi')),
                      'the first compiled kernel in the cache')
        node.signal_and_wait(sig)
    finally:
        node.kill()
    assert 'rig emulator ready' not in node.text()      # it was still starting
    _clean_exit(node)


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_signal_when_ready(sig, tmp_path, ros_domain_id):
    node = Node(['--ros-args', '-p', 'publish_ground_truth:=false'], tmp_path / 'node.log',
                ros_domain_id)
    try:
        node.wait_for(lambda: 'rig emulator ready' in node.text(), "'ready'")
        node.signal_and_wait(sig)
    finally:
        node.kill()
    _clean_exit(node)


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_signal_inside_a_million_step_call(sig, tmp_path, ros_domain_id, context):
    node = Node(['--ros-args', '-p', 'lockstep:=true', '-p', 'publish_ground_truth:=false',
                 '-p', 'lockstep.steps_per_call:=1000000'], tmp_path / 'node.log',
                ros_domain_id)
    probe = rclpy.create_node('signal_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    clocks = []
    probe.create_subscription(Clock, '/clock', clocks.append, RELIABLE)
    client = probe.create_client(Trigger, '/step')
    try:
        node.wait_for(client.service_is_ready, 'the step service',
                      spin=lambda: executor.spin_once(timeout_sec=0.02))
        future = client.call_async(Trigger.Request())
        node.wait_for(lambda: len(clocks) >= 20, 'ticks of the step call',
                      spin=lambda: executor.spin_once(timeout_sec=0.02))
        node.signal_and_wait(sig)
        assert not future.done() or not future.result().success   # never "all ticks"
    finally:
        node.kill()
        executor.shutdown()
        probe.destroy_node()
    _clean_exit(node)


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_signal_while_lifecycle_inactive(sig, tmp_path, ros_domain_id, context):
    node = Node(['--lifecycle', '--ros-args', '-p', 'publish_ground_truth:=false'],
                tmp_path / 'node.log', ros_domain_id)
    probe = rclpy.create_node('signal_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    change = probe.create_client(ChangeState, '/hydro_rig/change_state')
    get = probe.create_client(GetState, '/hydro_rig/get_state')

    def call(client, request, tries=12):
        # A request sent just as the service's endpoints match can go unanswered over DDS
        # (service_is_ready() only covers one direction), so an idempotent call is repeated.
        for _ in range(tries):
            future = client.call_async(request)
            deadline = time.monotonic() + 15.0
            while not future.done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.02)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        raise AssertionError(f'no reply from {client.srv_name}: {node.text()[-2000:]}')

    def state():
        return call(get, GetState.Request()).current_state.id
    try:
        node.wait_for(lambda: change.service_is_ready() and get.service_is_ready(),
                      'the lifecycle services', spin=lambda: executor.spin_once(timeout_sec=0.02))
        # an invalid transition is answered (issue 17, 13d), then configure -> inactive
        assert not call(change, ChangeState.Request(
            transition=Transition(id=Transition.TRANSITION_ACTIVATE))).success
        # configure is not idempotent: sent once, the state tells whether it was done
        change.call_async(ChangeState.Request(
            transition=Transition(id=Transition.TRANSITION_CONFIGURE)))
        node.wait_for(lambda: state() == State.PRIMARY_STATE_INACTIVE, 'the inactive state',
                      spin=lambda: executor.spin_once(timeout_sec=0.02))
        node.signal_and_wait(sig)
    finally:
        node.kill()
        executor.shutdown()
        probe.destroy_node()
    _clean_exit(node)
    assert 'refused: not valid' in node.text()


def test_a_step_call_cut_short_by_shutdown_reports_only_the_ticks_that_ran(context):
    """In-process: the context shuts down inside a 1e6-step call; the reply says so."""
    node = HydroRigNode(context=context, cli_args=[
        '--ros-args', '-p', 'lockstep:=true', '-p', 'publish_ground_truth:=false',
        '-p', 'lockstep.steps_per_call:=1000000'])
    try:
        (step,) = [s for s in node.services if s.srv_name.split('/')[-1] == 'step']
        k0 = node.tick_count

        def shut_down_after_some_ticks():
            while node.tick_count < k0 + 50:
                time.sleep(0.001)
            rclpy.try_shutdown(context=context)
        thread = threading.Thread(target=shut_down_after_some_ticks)
        thread.start()
        response = step.callback(Trigger.Request(), Trigger.Response())
        thread.join()
        done = node.tick_count - k0
        assert 50 <= done < 1_000_000
        assert not response.success
        assert f'advanced {done} of 1000000 tick(s)' in response.message, response.message
    finally:
        node.destroy_node()


def test_an_interrupt_that_lands_in_a_finalizer_is_not_lost():
    """The signal is handled inside a weakref callback: no 'Exception ignored', still ends."""
    code = """if True:
        import os, signal, time, weakref
        from hydro_rig_sim.ros.app import install_interrupt_handlers
        install_interrupt_handlers()

        class Thing:
            pass

        def finalizer(_):
            os.kill(os.getpid(), signal.SIGTERM)
            spin(0.2)                      # the handler runs here, inside the finalizer

        def spin(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                pass
        try:
            thing = Thing()
            ref = weakref.ref(thing, finalizer)
            del thing
            spin(30.0)
            print('not interrupted')
        except KeyboardInterrupt as exc:
            print('interrupted', exc)
    """
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)
    assert proc.stdout.strip() == 'interrupted SIGINT' and proc.stderr == '', proc
