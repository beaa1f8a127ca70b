"""
Where dataset cases run: in this process, a local process pool, or a Dask cluster.

``CaseExecutor(jobs, scheduler)`` is a context manager; ``run(fn, cases, out, on_row,
on_lost)`` calls ``fn(case, out)`` for every case (the executor knows nothing of what ``fn``
does) and, in this process as each finishes, ``on_row(row)`` with what ``fn`` returned, or
``on_lost(case, error)`` when no result came back (a worker died, the scheduler went away,
the task was cancelled).

* ``scheduler=None``: ``jobs`` processes (``ProcessPoolExecutor``, spawn), or this process
  when ``jobs == 1``. Workers ignore SIGINT (the terminal sends it to the whole group; this
  process decides);
* ``scheduler='local'``: a ``dask.distributed.LocalCluster`` of ``jobs`` single-threaded
  worker processes on 127.0.0.1 (no dashboard);
* ``scheduler='tcp://HOST:PORT'``: the workers of that running Dask scheduler. They need this
  package installed (same version) and the output folder at the same path (shared storage).
  Entering the context connects, so an unreachable scheduler is refused before anything is
  created. A worker lost mid-case is retried by Dask on another worker (``allowed-failures``).

``stop_on_signals()``: inside it SIGINT and SIGTERM raise :class:`Interrupted` in the main
thread (once; later signals are ignored until it exits). ``run`` then cancels what is pending,
ends its worker processes (process pool: terminated; LocalCluster: closed) and re-raises, so
that nothing writes into the output afterwards. Tasks already running on a remote scheduler's
workers cannot be stopped from here and may still publish their case.
"""

from __future__ import annotations

from concurrent.futures import as_completed, ProcessPoolExecutor
from contextlib import contextmanager, suppress
import logging
import os
import signal
import threading
from typing import Callable, Sequence

from hydro_rig_sim.errors import BagError, one_line

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Whether worker processes are being spawned, and a signal that arrived meanwhile (_spawning).
_SPAWNING = {'active': False, 'signal': None}
#: dask config from the environment: the LocalCluster workers log nothing below CRITICAL.
_WORKER_LOG_VAR = 'DASK_LOGGING__DISTRIBUTED'


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived during a run (a BaseException: ``except Exception`` misses it)."""

    def __init__(self, signum: int):
        """Remember which signal arrived."""
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def stop_on_signals():
    """Turn the first SIGINT/SIGTERM into :class:`Interrupted` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        for sig in _SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
        if _SPAWNING['active']:
            _SPAWNING['signal'] = signum      # raised when the spawns are done (_spawning)
            return
        raise Interrupted(signum)

    previous = {sig: signal.signal(sig, handler) for sig in _SIGNALS}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@contextmanager
def _spawning():
    """
    Spawn worker processes inside: SIGINT ignored, SIGTERM deferred (main thread only).

    The workers inherit the ignored SIGINT across exec, so a Ctrl-C to the process group
    during their start-up prints no KeyboardInterrupt of theirs; this process decides. A SIGINT
    to this process in the moments of the spawns is lost. A SIGTERM there (stop_on_signals)
    raises Interrupted when the block ends: raised inside a spawn, between starting a worker
    and writing its preparation data to it, it left the worker to die on "EOFError: Ran out of
    input" with a traceback on the shared stderr.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    _SPAWNING.update(active=True, signal=None)
    try:
        yield
    finally:
        _SPAWNING['active'] = False
        if _SPAWNING['signal'] is None:    # else both stay ignored, as stop_on_signals does
            signal.signal(signal.SIGINT, previous)
    if _SPAWNING['signal'] is not None:
        raise Interrupted(_SPAWNING['signal'])


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _one_line(err: BaseException) -> str:
    return one_line(f'{type(err).__name__}: {err}')


def lost_reason(err: BaseException) -> str:
    """Return a short one-line reason for a case without result (Dask's texts run to lines)."""
    reason = getattr(err, 'reason', None)        # FutureCancelledError: why it was cancelled
    if reason:
        return f'{type(err).__name__}: {reason}'
    text = _one_line(err)
    return text if len(text) <= 200 else text[:197] + '...'


def _silence(prefix: str) -> dict:
    """
    Raise the ``prefix`` loggers above CRITICAL; return their levels to restore.

    distributed logs a traceback when the client is closed while it reconnects to a lost
    scheduler; the run reports each lost case in one line instead.
    """
    names = [prefix] + [n for n in logging.Logger.manager.loggerDict
                        if n.startswith(prefix + '.')]
    saved = {}
    for name in names:
        logger = logging.getLogger(name)
        saved[logger] = logger.level
        logger.setLevel(logging.CRITICAL + 1)
    return saved


def _deliver(finished, case_of, on_row, on_lost) -> None:
    """Hand each finished future's row to ``on_row``, or its case and error to ``on_lost``."""
    for fut in finished:
        try:
            row = fut.result()
        except Exception as err:  # noqa: BLE001 - a dead worker, lost scheduler, cancelled
            on_lost(case_of(fut), err)
        else:
            on_row(row)


class CaseExecutor:
    """Run a function over cases (see the module doc)."""

    def __init__(self, jobs: int, scheduler: str | None = None):
        """``jobs`` workers; ``scheduler``: None, ``'local'`` or ``'tcp://HOST:PORT'``."""
        self.jobs = max(1, int(jobs))
        self.scheduler = scheduler
        self._client = None
        self._cluster = None
        self._quiet_logs = {}

    def __enter__(self):
        """Connect to (or start) the Dask scheduler; a one-line BagError if that fails."""
        if not self.scheduler:
            return self
        import dask
        from distributed import Client, LocalCluster

        self._quiet_logs = _silence('distributed')
        try:
            if self.scheduler == 'local':
                # the worker processes read their log levels from the environment
                saved = os.environ.get(_WORKER_LOG_VAR)
                os.environ[_WORKER_LOG_VAR] = 'critical'
                try:
                    with _spawning():
                        self._cluster = LocalCluster(n_workers=self.jobs, threads_per_worker=1,
                                                     processes=True, host='127.0.0.1',
                                                     dashboard_address=None)
                finally:
                    if saved is None:
                        os.environ.pop(_WORKER_LOG_VAR, None)
                    else:
                        os.environ[_WORKER_LOG_VAR] = saved
                self._client = Client(self._cluster)
            else:
                timeout = dask.config.get('distributed.comm.timeouts.connect')
                self._client = Client(self.scheduler, timeout=timeout)
        except (OSError, TimeoutError) as err:
            self.__exit__()
            raise BagError(f'--scheduler {self.scheduler}: cannot connect ({_one_line(err)})'
                           ) from None
        except BaseException:       # Interrupted: the with-statement will not call __exit__
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc):
        """Close the client and the LocalCluster; errors of a dead scheduler are ignored."""
        client, cluster, self._client, self._cluster = self._client, self._cluster, None, None
        for closing in (client, cluster):
            if closing is not None:
                with suppress(Exception):     # the scheduler may be gone already
                    closing.close(timeout=10)
        for logger, level in self._quiet_logs.items():
            logger.setLevel(level)
        self._quiet_logs = {}

    def run(self, fn: Callable, cases: Sequence, out: str, on_row: Callable[[dict], None],
            on_lost: Callable[[object, BaseException], None]) -> None:
        """Call ``fn(case, out)`` for every case (see the module doc)."""
        if not cases:
            return
        if self._client is not None:
            self._run_dask(fn, cases, out, on_row, on_lost)
        elif self.jobs == 1:
            for case in cases:
                on_row(fn(case, out))
        else:
            self._run_pool(fn, cases, out, on_row, on_lost)

    def _run_pool(self, fn, cases, out, on_row, on_lost) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context('spawn')
        before = set(multiprocessing.active_children())
        pool = None
        try:
            with _spawning():
                pool = ProcessPoolExecutor(max_workers=min(self.jobs, len(cases)),
                                           mp_context=ctx, initializer=_worker_init)
                futures = {pool.submit(fn, case, out): case for case in cases}   # spawns
            _deliver(as_completed(futures), futures.get, on_row, on_lost)
        except BaseException:
            if pool is not None:
                pool.shutdown(wait=False, cancel_futures=True)
            workers = set(multiprocessing.active_children()) - before
            for proc in workers:
                proc.terminate()
            for proc in workers:
                proc.join(10)
                if proc.is_alive():
                    proc.kill()
                    proc.join(10)
            raise
        pool.shutdown(wait=True)

    def _run_dask(self, fn, cases, out, on_row, on_lost) -> None:
        from distributed import as_completed as dask_completed

        futures = self._client.map(fn, list(cases), out=out, pure=False)
        by_key = {f.key: case for f, case in zip(futures, cases)}
        try:
            _deliver(dask_completed(futures), lambda fut: by_key[fut.key], on_row, on_lost)
        except BaseException:
            with suppress(Exception):         # the scheduler may be gone
                self._client.cancel(futures, force=True)
            self.__exit__()       # a LocalCluster's workers end here: nothing writes later
            raise
