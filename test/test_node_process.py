"""
hydro_rig_node as a separate process, talked to only over DDS (like a lab controller).

The child inherits this session's environment from conftest.py (loopback only,
private ROS_DOMAIN_ID).  Waits are conditions with timeouts, never fixed sleeps.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from hydro_rig_sim.testing.process import stop_process
from processes import LoggedProcess, node_cmd
import pytest
from rcl_interfaces.msg import Parameter, ParameterValue
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter as RclpyParameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

REPO = Path(__file__).resolve().parents[1]
PKG = 'hydro_rig_sim'
AMBIENT = 101325.0
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


class Rig(LoggedProcess):
    """A node process and a log file."""

    def stop(self, sig=signal.SIGINT, timeout=15.0):
        if not stop_process(self.proc, sig, timeout):
            raise AssertionError(
                f'node did not exit on {sig!r} within {timeout} s:\n{self.text()}')
        return self.proc.returncode


class Controller:
    """The test's own DDS participant."""

    def __init__(self):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node('lab_controller', context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout, what, rig=None, every=None):
        deadline = time.monotonic() + timeout
        while not condition():
            if rig is not None and rig.proc.poll() is not None:
                raise AssertionError(f'node exited ({rig.proc.returncode}):\n{rig.text()}')
            if time.monotonic() > deadline:
                extra = f'\nnode log:\n{rig.text()}' if rig is not None else ''
                raise AssertionError(f'timed out after {timeout} s waiting for {what}{extra}')
            if every is not None:
                every()
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def controller():
    c = Controller()
    try:
        yield c
    finally:
        c.close()


# ------------------------------------------------------------------ start-up errors
@pytest.mark.parametrize('args, name', [
    (['-p', 'plant.m:=-1.0'], 'plant.m'),
    (['-p', 'sensors.p_a.decimation:=0'], 'sensors.p_a.decimation'),
    (['-p', 'plant.lambda_A:=abc'], 'plant.lambda_A'),
    (['-p', 'scenario:=no_such_scenario'], 'scenario'),
    (['-p', 'plant.masss:=3.0'], 'plant.masss'),
    (['-p', 'qos_overrides./sensors/p_a.publisher.depth:=-1'],
     'qos_overrides./sensors/p_a.publisher.depth'),
    (['-p', 'qos_overrides./sensors/p_a.publisher.reliability:=bogus'],
     'qos_overrides./sensors/p_a.publisher.reliability'),
    (['-p', 'plant.m:=1e-300'], 'plant.m:'),
    (['-p', 'status_period:=1e-9'], 'status_period'),
])
def test_bad_start_up_parameter_exits_2_with_one_line(args, name):
    proc = subprocess.run(node_cmd() + ['--ros-args'] + args, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert 'Traceback' not in lines[0] and name in lines[0] and 'error' in lines[0]


@pytest.mark.parametrize('name', ['smaple_rate_hz', 'publsh_ground_truth', 'scenaro'])
def test_misspelt_name_in_a_parameter_file_exits_2_naming_it(tmp_path, name):
    path = tmp_path / 'params.yaml'
    path.write_text(f'/**:\n  ros__parameters:\n    {name}: 1.0\n')
    proc = subprocess.run(node_cmd() + ['--ros-args', '--params-file', str(path)],
                          capture_output=True, text=True, timeout=120)
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1, lines
    assert f'{name}: unknown parameter' in lines[0]


def test_stray_non_ros_argument_exits_2_naming_it():
    proc = subprocess.run(node_cmd() + ['--sample-rate', '500', '--ros-args', '-p', 'seed:=1'],
                          capture_output=True, text=True, timeout=120)
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1, lines
    assert '--sample-rate' in lines[0] and 'Traceback' not in lines[0]


# ------------------------------------------------------------------ lab controller
def test_lab_controller_over_dds(controller, tmp_path):
    """Publish a PRV setpoint; the pressures respond; SIGINT ends the node cleanly."""
    rig = Rig(node_cmd() + ['--ros-args', '-p', 'prv.initial_setpoint:=0.0',
                            '-p', 'bdcv.initial_command:=1.0', '-p', 'seed:=11'],
              tmp_path / 'node.log')
    try:
        c = controller
        p_prv, p_a, diags = [], [], []
        c.node.create_subscription(FluidPressure, 'sensors/p_prv', p_prv.append, RELIABLE)
        c.node.create_subscription(FluidPressure, 'sensors/p_a', p_a.append, RELIABLE)
        c.node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
        cmd = c.node.create_publisher(Float64, 'prv/command', 10)
        c.spin_until(lambda: len(p_prv) >= 10, 90.0, 'sensor samples', rig)
        assert p_prv[-1].fluid_pressure == pytest.approx(AMBIENT, abs=5 * 15250.0)
        assert p_prv[-1].header.frame_id == 'p_prv'
        c.spin_until(lambda: p_prv[-1].fluid_pressure > AMBIENT + 1.8e6, 60.0,
                     'P_PRV to follow the 20 bar setpoint', rig,
                     every=lambda: cmd.publish(Float64(data=2.0e6)))
        # BDCV +1 connects A to the supply: P_A rises behind P_PRV
        c.spin_until(lambda: p_a[-1].fluid_pressure > AMBIENT + 5e5, 60.0, 'P_A to rise', rig)
        c.spin_until(lambda: any(kv.key == 'prv_command_age_s' and kv.value != 'never'
                                 for d in diags for st in d.status for kv in st.values),
                     60.0, 'diagnostics to report the command', rig)
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in p_prv]
        assert all(b > a and (b - a) % 1_000_000 == 0 for a, b in zip(stamps, stamps[1:]))
    finally:
        code = rig.stop(signal.SIGINT)
    assert code == 0, rig.text()
    assert 'Traceback' not in rig.text()
    # The node's Fast DDS writer profile was chosen and parsed (a bad one logs XMLPARSER).
    assert 'Fast DDS writer heartbeat 50 ms' in rig.text() and 'XMLPARSER' not in rig.text()


def _call(c, client, request, rig, timeout=60.0):
    """Call an idempotent service until answered (see _answer)."""
    return _answer(c, client, lambda: request, rig, f'a response from {client.srv_name}',
                   timeout=timeout)


def test_invalid_parameter_type_code_is_refused_and_the_node_keeps_ticking(controller, tmp_path):
    """A raw SetParameters with type code 99 (known or unknown name) used to end the node."""
    rig = Rig(node_cmd() + ['--ros-args', '-p', 'publish_ground_truth:=false'],
              tmp_path / 'node.log')
    c = controller
    try:
        box = []
        c.node.create_subscription(FluidPressure, 'sensors/p_a', box.append, RELIABLE)
        c.spin_until(lambda: len(box) >= 5, 90.0, 'samples', rig)
        bad = [Parameter(name=name, value=ParameterValue(type=99))
               for name in ('no_such_parameter', 'plant.tau_prv')]
        client = c.node.create_client(SetParameters, '/hydro_rig/set_parameters')
        response = _call(c, client, SetParameters.Request(parameters=bad), rig)
        assert [r.successful for r in response.results] == [False, False]
        assert all('type' in r.reason for r in response.results)
        atomic = c.node.create_client(SetParametersAtomically,
                                      '/hydro_rig/set_parameters_atomically')
        result = _call(c, atomic, SetParametersAtomically.Request(parameters=bad), rig).result
        assert not result.successful and '99' in result.reason
        # a valid value in the same request as a bad one is still applied
        good = Parameter(name='status_period', value=ParameterValue(type=3, double_value=0.5))
        response = _call(c, client, SetParameters.Request(parameters=[bad[0], good]), rig)
        assert [r.successful for r in response.results] == [False, True]
        n = len(box)
        c.spin_until(lambda: len(box) >= n + 200, 30.0, '200 more samples', rig)
    finally:
        code = rig.stop(signal.SIGINT)
    assert code == 0 and 'Traceback' not in rig.text(), rig.text()


def test_sigint_after_parameter_abuse_ends_the_node_promptly(controller, tmp_path):
    """
    Extreme, wrong-typed and invalid-type-code values live, then SIGINT: a clean, prompt exit.

    The 60 s bound is a hang guard, not a speed figure (the node needs well under 2 s; a
    loaded two-core machine may take many times that).
    """
    rig = Rig(node_cmd() + ['--ros-args', '-p', 'scenario:=paper'], tmp_path / 'node.log')
    c = controller
    try:
        client = AsyncParameterClient(c.node, 'hydro_rig')
        c.spin_until(client.services_are_ready, 90.0, 'parameter services', rig)
        names = ['plant.tau_prv', 'plant.p_prv_max', 'plant.spool_closed', 'status_period',
                 'ambient_pressure', 'sensors.p_a.quantization', 'sensors.q_b.noise_sigma',
                 'sensors.p_b.decimation', 'publish_ground_truth']
        values = [5e-324, 1e308, math.inf, -math.inf, math.nan, -1.0, 0.0, 2 ** 62, 'x']
        for name in names:
            for value in values:
                future = client.set_parameters([RclpyParameter(name, value=value)])
                c.spin_until(future.done, 20.0, f'the answer to {name}={value!r}', rig)
        raw = c.node.create_client(SetParameters, '/hydro_rig/set_parameters')
        _call(c, raw, SetParameters.Request(parameters=[
            Parameter(name='plant.tau_prv', value=ParameterValue(type=99))]), rig)
        assert rig.proc.poll() is None
    finally:
        start = time.monotonic()
        code = rig.stop(signal.SIGINT, timeout=60.0)
        took = time.monotonic() - start
    assert code == 0 and 'Traceback' not in rig.text(), rig.text()
    print(f'exit {took:.2f} s after SIGINT')


def _answer(c, client, make_request, rig, what, every_s=2.0, timeout=120.0):
    """
    Send ``make_request()`` every ``every_s`` until one is answered; return the answer.

    A service response is lost if it is sent before the server has discovered the
    client's response reader (more likely under load), so an unanswered request is sent
    again: only for requests that are safe to repeat.
    """
    c.spin_until(client.service_is_ready, 90.0, f'service {client.srv_name}', rig)
    sent = []

    def send():
        if not sent or time.monotonic() - sent[-1][0] > every_s:
            sent.append((time.monotonic(), client.call_async(make_request())))
    c.spin_until(lambda: any(f.done() for _, f in sent), timeout, what, rig, every=send)
    return next(f.result() for _, f in sent if f.done())


def test_lifecycle_option_runs_a_managed_node(controller, tmp_path):
    from lifecycle_msgs.msg import State, Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    rig = Rig(node_cmd() + ['--lifecycle', '--ros-args', '-p', 'publish_ground_truth:=false'],
              tmp_path / 'node.log')
    c = controller
    try:
        box = []
        c.node.create_subscription(FluidPressure, 'sensors/p_a', box.append, RELIABLE)
        change = c.node.create_client(ChangeState, '/hydro_rig/change_state')
        get = c.node.create_client(GetState, '/hydro_rig/get_state')

        def state():
            return _answer(c, get, GetState.Request, rig, 'a GetState answer').current_state.id
        assert state() == State.PRIMARY_STATE_UNCONFIGURED
        for tid, target in ((Transition.TRANSITION_CONFIGURE, State.PRIMARY_STATE_INACTIVE),
                            (Transition.TRANSITION_ACTIVATE, State.PRIMARY_STATE_ACTIVE)):
            assert not box                                  # nothing before activation
            change.call_async(ChangeState.Request(transition=Transition(id=tid)))
            # the response may be lost (see _answer): the state tells; configure loads the JIT
            c.spin_until(lambda: state() == target, 120.0, f'state {target}', rig)
        c.spin_until(lambda: len(box) >= 20, 60.0, 'samples once active', rig)
    finally:
        code = rig.stop(signal.SIGINT)
    assert code == 0 and 'Traceback' not in rig.text(), rig.text()


def test_sigterm_is_a_clean_exit(controller, tmp_path):
    rig = Rig(node_cmd() + ['--ros-args', '-p', 'publish_ground_truth:=false'],
              tmp_path / 'node.log')
    try:
        box = []
        controller.node.create_subscription(FluidPressure, 'sensors/p_a', box.append, RELIABLE)
        controller.spin_until(lambda: box, 90.0, 'a sample', rig)
    finally:
        code = rig.stop(signal.SIGTERM)
    assert code == 0 and 'Traceback' not in rig.text(), rig.text()


# ------------------------------------------------------------------ colcon-installed node
def _colcon() -> str:
    exe = Path(sys.executable).parent / 'colcon'
    if exe.exists():
        return str(exe)
    found = shutil.which('colcon')
    if not found:
        pytest.fail('colcon not installed (it is pinned in requirements.txt)')
    return found


def test_colcon_installed_node_runs_with_the_installed_parameter_file(controller, tmp_path):
    """
    Build like test_packaging.py does, then run the installed node.

    install/.../lib/hydro_rig_sim/hydro_rig_node with --params-file
    share/hydro_rig_sim/config/rig.yaml from the sourced workspace.
    """
    src = tmp_path / 'src' / PKG
    src.mkdir(parents=True)
    ignore = shutil.ignore_patterns('__pycache__', '*.pyc', '*.egg-info', '.pytest_cache')
    for name in ('package.xml', 'setup.py', 'setup.cfg', 'resource', 'config', PKG):
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        elif path.exists():
            shutil.copy2(path, src / name)
    env = dict(os.environ)
    env['COLCON_HOME'] = str(tmp_path / 'colcon_home')
    for var in ('COLCON_DEFAULTS_FILE', 'AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH'):
        env.pop(var, None)
    build = subprocess.run(
        [_colcon(), '--log-base', str(tmp_path / 'log'), 'build',
         '--base-paths', str(tmp_path / 'src'), '--build-base', str(tmp_path / 'build'),
         '--install-base', str(tmp_path / 'install'),
         '--event-handlers', 'console_cohesion+', 'desktop_notification-', 'status-',
         'terminal_title-'],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, f'{build.stdout}\n{build.stderr}'
    prefix = tmp_path / 'install' / PKG
    exe = prefix / 'lib' / PKG / 'hydro_rig_node'
    params = prefix / 'share' / PKG / 'config' / 'rig.yaml'
    assert exe.is_file() and params.is_file()
    setup = tmp_path / 'install' / 'local_setup.bash'
    # The sourced workspace must import the installed copy, not the source tree / venv.
    where = subprocess.run(
        ['bash', '-c', f'source {setup} && cd / && {sys.executable} -c '
                       f"'import hydro_rig_sim.ros.node as n; print(n.__file__)'"],
        env=env, capture_output=True, text=True, timeout=60)
    assert where.returncode == 0 and where.stdout.strip().startswith(str(prefix)), where
    rig = Rig(['bash', '-c', f'source {setup} && exec {exe} --ros-args --params-file {params} '
                             f'-p publish_ground_truth:=false -r __ns:=/installed'],
              tmp_path / 'node.log', env=env, cwd='/')
    try:
        box = []
        controller.node.create_subscription(FluidPressure, '/installed/sensors/p_a', box.append,
                                            RELIABLE)
        controller.spin_until(lambda: len(box) >= 5, 90.0, 'samples from the installed node',
                              rig)
        assert box[-1].header.frame_id == 'p_a'
    finally:
        code = rig.stop(signal.SIGINT)
    assert code == 0, rig.text()
    # The Fast DDS profile is package data of the installed copy.
    assert 'Fast DDS writer heartbeat 50 ms, participant announcements every 100 ms ' \
        f'({prefix}' in rig.text(), rig.text()
    assert 'XMLPARSER' not in rig.text()
