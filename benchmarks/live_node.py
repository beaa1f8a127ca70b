"""
The node process of the live benchmarks (bench_node, bench_console, bench_flood, soak).

Each of them runs ``hydro_rig_node`` as a child process and measures it from outside: its CPU
time from /proc, the benchmark's own executor spun while the node must stay alive, the wait
for the node's first /diagnostics, and the stop at the end.  Not a benchmark itself.
"""

import os
import signal
import time

from hydro_rig_sim.testing.process import stop_process


def proc_cpu_s(pid: int) -> float:
    """Return the user + system CPU time of process ``pid`` so far [s] (Linux /proc)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _stderr_tail(proc) -> str:
    return proc.stderr.read()[-2000:] if proc.stderr is not None else ''


def spin_for(executor, proc, seconds: float, name: str = 'node') -> None:
    """Spin ``executor`` for ``seconds`` of wall time; RuntimeError once ``proc`` has exited."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f'{name} exited {proc.returncode}: {_stderr_tail(proc)}')
        executor.spin_once(timeout_sec=0.05)


def wait_for_diagnostics(executor, proc, diags: list, timeout: float,
                         name: str = 'node') -> None:
    """
    Spin until ``diags`` (filled by the benchmark's /diagnostics callback) is not empty.

    The node's first /diagnostics follows its numba cache load and DDS discovery; after
    ``timeout`` s without one, stop the node and raise RuntimeError with its stderr.
    """
    deadline = time.monotonic() + timeout
    while not diags and time.monotonic() < deadline:
        spin_for(executor, proc, 0.2, name)
    if not diags:
        stop(proc)
        raise RuntimeError(f'no /diagnostics from the {name} within {timeout:g} s: '
                           f'{_stderr_tail(proc)}')


def stop(proc, sig=signal.SIGTERM, timeout: float = 10.0) -> None:
    """Send ``sig`` to ``proc`` if it still runs; SIGKILL it after ``timeout`` s."""
    stop_process(proc, sig, timeout)
