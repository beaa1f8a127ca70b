"""
RigProcess: ``hydro_rig_node`` in a child process on a given ROS domain (no launch).

Used by the ``hydro_rig_process`` fixture for end-to-end tests over real DDS.  The node gets
its parameters from a ROS 2 parameter file written to the test's tmp_path; stdout and stderr
go to files there.  ``stop()`` sends SIGINT (as Ctrl-C) and waits; ``check()`` fails the test
if the exit code is not the expected one or stderr holds a traceback or an error log line.
:func:`stop_process` is that stop for any child process a test started (``subprocess.Popen``).
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Dict, Iterable, Optional

from hydro_rig_sim.lockstep_barrier import check_wait_for
from hydro_rig_sim.testing.harness import rig_parameter_values
from hydro_rig_sim.testing.isolated_dds import (DISCOVERY_RANGE, DISCOVERY_RANGE_VAR,
                                                DOMAIN_ID_VAR)
import yaml

#: Log line the node prints once it is ready (its publishers and subscriptions exist).
READY_TEXT = 'rig emulator ready'
#: Wall-clock limits [s]: start-up (numba may compile on a cold cache), SIGINT to exit.
START_TIMEOUT = 60.0
STOP_TIMEOUT = 15.0


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGINT,
                 timeout: float = STOP_TIMEOUT) -> bool:
    """
    Stop a child process: send ``sig`` if it still runs, wait, SIGKILL it after ``timeout`` s.

    Return True if it exited by itself (its code is ``proc.returncode``), False if it had to
    be killed.  A process that has already exited is only reaped.
    """
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        proc.wait(timeout)
        return True
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return False


class RigProcessError(AssertionError):
    """The child rig process did not start, did not stop or reported an error."""


class RigProcess:
    """``hydro_rig_node`` as a child process, configured like the ``hydro_rig`` marker."""

    def __init__(self, domain_id: int, workdir, scenario: Optional[str] = None,
                 params: Optional[Dict] = None, sensors: Optional[Dict] = None, seed: int = 0,
                 sample_rate_hz: float = 1000.0, namespace: str = '/',
                 ground_truth: bool = True, lockstep: bool = True,
                 wait_for: Iterable[str] = (), node_params: Optional[Dict] = None):
        """Prepare (not start) the node; ``workdir`` receives the parameter and log files."""
        self.domain_id = int(domain_id)
        self.namespace = namespace
        self.workdir = Path(workdir)
        values = rig_parameter_values(scenario, params, sensors, seed, sample_rate_hz,
                                      ground_truth, None)
        values['lockstep'] = bool(lockstep)
        topics = list(check_wait_for(wait_for))
        if topics:   # an empty array has no type in a parameter file
            values['lockstep.wait_for'] = topics
        values.update(node_params or {})
        self.parameters = values
        self.params_file = self.workdir / 'hydro_rig_params.yaml'
        self.stdout_path = self.workdir / 'hydro_rig_node.stdout'
        self.stderr_path = self.workdir / 'hydro_rig_node.stderr'
        #: Exit code check() expects (0 after SIGINT).
        self.expected_returncode = 0
        self.process: Optional[subprocess.Popen] = None
        self.returncode: Optional[int] = None

    @property
    def command(self) -> list:
        """Return the child's command line."""
        cmd = [sys.executable, '-m', 'hydro_rig_sim.ros.app', '--ros-args',
               '--params-file', str(self.params_file)]
        if self.namespace not in ('', '/'):
            cmd += ['-r', f'__ns:={self.namespace}']
        return cmd

    def start(self, timeout: float = START_TIMEOUT) -> None:
        """Start the node and wait until it logged that it is ready."""
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.params_file.write_text(
            yaml.safe_dump({'/**': {'ros__parameters': self.parameters}}, sort_keys=True))
        env = dict(os.environ)
        env[DISCOVERY_RANGE_VAR] = DISCOVERY_RANGE
        env[DOMAIN_ID_VAR] = str(self.domain_id)
        env.setdefault('PYTHONUNBUFFERED', '1')
        with open(self.stdout_path, 'wb') as out, open(self.stderr_path, 'wb') as err:
            self.process = subprocess.Popen(self.command, stdout=out, stderr=err, env=env,
                                            stdin=subprocess.DEVNULL)
        deadline = time.monotonic() + timeout
        while READY_TEXT not in self.stderr():
            if self.process.poll() is not None:
                self.returncode = self.process.returncode
                raise RigProcessError(
                    f'hydro_rig_node exited with status {self.returncode} at start-up: '
                    f'{self._last_lines()}')
            if time.monotonic() > deadline:
                self.stop()
                raise RigProcessError(
                    f'hydro_rig_node did not log {READY_TEXT!r} within {timeout:g} s: '
                    f'{self._last_lines()}')
            time.sleep(0.05)   # polling a log file, not synchronising ROS traffic

    def stderr(self) -> str:
        """Return the child's stderr so far."""
        try:
            return self.stderr_path.read_text(errors='replace')
        except FileNotFoundError:
            return ''

    def _last_lines(self, n: int = 5) -> str:
        lines = [line for line in self.stderr().splitlines() if line.strip()]
        return ' | '.join(lines[-n:]) or '(no output on stderr)'

    def stop(self, timeout: float = STOP_TIMEOUT) -> Optional[int]:
        """Send SIGINT and wait for the exit (SIGKILL after ``timeout``); return the code."""
        proc = self.process
        if proc is None or self.returncode is not None:
            return self.returncode
        exited = stop_process(proc, signal.SIGINT, timeout)
        self.returncode = proc.returncode
        if not exited:
            raise RigProcessError(
                f'hydro_rig_node did not exit within {timeout:g} s of SIGINT (killed)')
        return self.returncode

    def check(self) -> None:
        """Raise RigProcessError unless the exit code is expected and stderr is clean."""
        text = self.stderr()
        if self.returncode != self.expected_returncode:
            raise RigProcessError(
                f'hydro_rig_node exited with status {self.returncode} (expected '
                f'{self.expected_returncode}): {self._last_lines()}')
        bad = [line for line in text.splitlines()
               if 'Traceback' in line or '[ERROR]' in line or '[FATAL]' in line]
        if bad and self.expected_returncode == 0:
            raise RigProcessError(f'hydro_rig_node reported errors on stderr: {bad[0]}')
