"""
Absolute-deadline pacing of the tick loop and its lag statistics (no ROS).

Tick k of a run anchored at monotonic instant ``t0`` with tick ``k0`` is due at
``t0 + (k - k0) * period / scale`` (``scale`` = real-time factor, 1 for wall-clock
pacing).  Deadlines are absolute: sleeps never accumulate, a late tick does not shift
the following ones, and a loop that fell behind runs the missed ticks at once
(catch-up).  A tick counts as *missed* when its publication ended more than one
(scaled) period after its deadline.

The clock and the sleep function are injectable, so the loop is tested with a
simulated clock (test/test_pacing.py) and driven by CLOCK_MONOTONIC in the node.
"""

from __future__ import annotations

from contextlib import suppress
import ctypes
from dataclasses import dataclass
import gc
import math
import time
from typing import Any, Callable, List, Optional, Tuple

#: Wake this long before a deadline and spin the rest (sleep overshoot is ~40 us
#: median on a typical VM; the spin costs ~5 % CPU at 1 kHz).
SPIN_NS = 80_000
#: Longest single sleep, so a stop request is honoured promptly at low rates.
MAX_SLEEP_NS = 50_000_000
#: Histogram of publication lags: 5 us bins up to 100 ms (+ overflow bin).
LAG_BIN_NS = 5_000
LAG_BINS = 20_000


class LagStats:
    """Publication lag (publish end - deadline) per tick, in ns: whole run and window."""

    def __init__(self):
        """Start with no samples."""
        self.hist = [0] * (LAG_BINS + 1)
        self.count = 0
        self.max_ns = 0
        self.missed = 0
        self.window: List[int] = []
        self.window_missed = 0

    def add(self, lag_ns: int, missed: bool) -> None:
        """Record one tick's lag and whether it was missed."""
        self.hist[min(max(lag_ns, 0) // LAG_BIN_NS, LAG_BINS)] += 1
        self.count += 1
        if lag_ns > self.max_ns:
            self.max_ns = lag_ns
        self.window.append(lag_ns)
        if missed:
            self.missed += 1
            self.window_missed += 1

    def quantile_ns(self, q: float) -> float:
        """Return the quantile over the whole run from the histogram (upper bin edge)."""
        if not self.count:
            return math.nan
        target = q * self.count
        acc = 0
        for i, n in enumerate(self.hist):
            acc += n
            if acc >= target and n:
                return float(min((i + 1) * LAG_BIN_NS, self.max_ns))
        return float(self.max_ns)

    def take_window(self) -> Tuple[List[int], int]:
        """Return (sorted lags, missed ticks) since the last call and start a new window."""
        window, missed = sorted(self.window), self.window_missed
        self.window, self.window_missed = [], 0
        return window, missed


@dataclass
class Pacer:
    """
    Deadlines of a paced run and the wait for them.

    ``scale`` is the real-time factor (> 0); ``paced=False`` runs as fast as possible
    (no waits, no lag statistics).  ``clock`` returns monotonic ns, ``sleep`` takes
    seconds.
    """

    period_ns: int
    scale: float = 1.0
    paced: bool = True
    clock: Callable[[], int] = time.monotonic_ns
    sleep: Callable[[float], Any] = time.sleep
    spin_ns: int = SPIN_NS
    max_sleep_ns: int = MAX_SLEEP_NS
    t0: int = 0
    k0: int = 0

    def anchor(self, k0: int) -> int:
        """Make tick ``k0`` due now; return the anchor instant ``t0``."""
        self.t0, self.k0 = self.clock(), k0
        return self.t0

    def deadline_ns(self, k: int) -> int:
        """Return the monotonic instant at which tick k is due."""
        if self.scale == 1.0:
            return self.t0 + (k - self.k0) * self.period_ns
        return self.t0 + int((k - self.k0) * self.period_ns / self.scale)

    def wait(self, deadline: int, stopped: Callable[[], bool]) -> bool:
        """Sleep until shortly before ``deadline``, spin the rest; False if stopped meanwhile."""
        if not self.paced:
            return not stopped()
        clock = self.clock
        while True:
            remaining = deadline - clock()
            if remaining <= self.spin_ns:
                break
            self.sleep(min(remaining - self.spin_ns, self.max_sleep_ns) * 1e-9)
            if stopped():
                return False
        while clock() < deadline:
            pass
        return True


def run_loop(pacer: Pacer, first: Any, publish: Callable[[Any], int],
             compute: Callable[[int], Any], after: Callable[[int], None],
             stopped: Callable[[], bool], lag: Optional[LagStats] = None) -> None:
    """
    Publish ``first`` (tick ``pacer.k0 + 1``) and each next tick at its deadline.

    ``publish(pending)`` publishes a built tick and returns its index k;
    ``compute(k)`` builds tick k right after tick k-1 was published (so only the
    publication waits for the deadline); ``after(now_ns)`` is housekeeping after each
    publication.  Returns when ``stopped()``; exceptions propagate.
    """
    pending, k = first, pacer.k0 + 1
    clock = pacer.clock
    while not stopped():
        deadline = pacer.deadline_ns(k)
        if not pacer.wait(deadline, stopped):
            return
        k = publish(pending)
        now = clock()
        if pacer.paced and lag is not None:
            delay = now - deadline
            lag.add(delay, delay > pacer.period_ns / pacer.scale)   # missed (module doc)
        after(now)
        k += 1
        pending = compute(k)


def set_timer_slack_ns(ns: int) -> None:
    """Tighten sleep wake-ups for the calling thread (Linux prctl); best effort."""
    with suppress(OSError, AttributeError):
        ctypes.CDLL(None).prctl(29, int(ns), 0, 0, 0)  # PR_SET_TIMERSLACK


class GcStats:
    """
    Garbage-collector pauses per generation (gc.callbacks), for the diagnostics window.

    Evidence for stall hunting: a tick lag that coincides with a generation-2 pause is the
    collector's; one without is not.
    """

    def __init__(self, clock: Callable[[], int] = time.perf_counter_ns):
        """Count nothing yet; call ``install()`` to start."""
        self._clock = clock
        self._t0 = 0
        self.collections = [0, 0, 0]
        self.max_pause_ns = [0, 0, 0]
        self.window_max_pause_ns = 0
        self.window_gen2 = 0

    def __call__(self, phase: str, info: dict) -> None:
        """Record one gc callback (``start`` / ``stop``)."""
        if phase == 'start':
            self._t0 = self._clock()
            return
        gen = min(int(info.get('generation', 0)), 2)
        pause = self._clock() - self._t0
        self.collections[gen] += 1
        self.max_pause_ns[gen] = max(self.max_pause_ns[gen], pause)
        self.window_max_pause_ns = max(self.window_max_pause_ns, pause)
        if gen == 2:
            self.window_gen2 += 1

    def install(self) -> None:
        """Register with the collector (idempotent)."""
        if self not in gc.callbacks:
            gc.callbacks.append(self)

    def uninstall(self) -> None:
        """Unregister from the collector."""
        if self in gc.callbacks:
            gc.callbacks.remove(self)

    def take_window(self) -> Tuple[int, int]:
        """Return (longest pause [ns], generation-2 collections) since the last call."""
        out = (self.window_max_pause_ns, self.window_gen2)
        self.window_max_pause_ns, self.window_gen2 = 0, 0
        return out
