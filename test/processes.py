"""
The tests' child processes: the node's command line, a process logging to a file, Dask.

``node_cmd()`` is the installed ``hydro_rig_node`` (``python -m hydro_rig_sim.ros.app`` where
the scripts are not installed).  A test ends a child it started with the testing API's
``hydro_rig_sim.testing.process.stop_process`` (a signal, a bounded wait, SIGKILL when the wait
runs out).  ``start_dask()`` starts a Dask scheduler and workers on loopback
(test_bags_scaleout, test_bags_dataset_faults).
"""

import os
from pathlib import Path
import socket
import subprocess
import sys
import sysconfig

BIN = Path(sys.executable).parent


def node_cmd():
    """Return the command line that starts the node (no arguments yet)."""
    script = Path(sysconfig.get_path('scripts')) / 'hydro_rig_node'
    if script.is_file():
        return [str(script)]
    return [sys.executable, '-m', 'hydro_rig_sim.ros.app']


def free_port():
    """Return a TCP port free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class LoggedProcess:
    """A child process writing stdout and stderr to one log file."""

    def __init__(self, cmd, log: Path, env=None, cwd=None):
        """Start ``cmd``; its output goes to ``log``."""
        self.log = log
        with open(log, 'wb') as out:
            self.proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env,
                                         cwd=cwd)

    def text(self) -> str:
        """Return the log so far."""
        return self.log.read_text(errors='replace')


def start_dask(logs: Path, workers=1):
    """
    Start ``dask scheduler`` and one ``dask worker`` of ``workers`` processes on loopback.

    Return (scheduler address, [scheduler, worker]); their logs go to ``logs``.
    """
    port = free_port()
    address = f'tcp://127.0.0.1:{port}'
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    no_dashboard = ['--no-dashboard', '--dashboard-address', '127.0.0.1:0']
    procs = [subprocess.Popen([str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1',
                               '--port', str(port), *no_dashboard],
                              stdout=open(logs / 'scheduler.log', 'w'), stderr=subprocess.STDOUT,
                              env=env)]
    procs.append(subprocess.Popen([str(BIN / 'dask'), 'worker', address, '--host', '127.0.0.1',
                                   '--nworkers', str(workers), '--nthreads', '1',
                                   *no_dashboard],
                                  stdout=open(logs / 'worker.log', 'w'),
                                  stderr=subprocess.STDOUT, env=env))
    return address, procs


def stop_dask(procs):
    """Terminate the processes of start_dask (all at once, the worker first); kill after 30 s."""
    for p in procs[::-1]:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
