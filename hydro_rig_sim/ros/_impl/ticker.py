"""
The node's tick machinery: compute, encode and publish tick k; the real-time thread.

``Ticker`` owns the tick counter k (never reset), the stamps (``base + k*T``), the
last sample, the model-divergence state and the tick thread that paces publication
with ``pacing.run_loop``.  ``step(n)`` runs ticks synchronously instead (tests,
lockstep; ``publish_initial`` publishes lockstep's sample 0 before them).  It reads the
node's ``live`` -- the current (NodeConfig, publishers) pair -- once per tick, so every
tick uses one consistent snapshot.
"""

from __future__ import annotations

import gc
import os
import sys
import threading
import time
from typing import Callable, Optional

from hydro_rig_sim.errors import ModelDivergedError, one_line
from hydro_rig_sim.interface.messages import (cdr_matches_rmw, clock_serialized,
                                              fault_labels_message, stamp_from_ns,
                                              tick_messages, tick_messages_serialized)
from hydro_rig_sim.interface.topics import CLOCK_TOPIC, FAULTS_TOPIC
from rosgraph_msgs.msg import Clock

from .pacing import LagStats, Pacer, run_loop, set_timer_slack_ns

#: GIL switch interval while the tick thread runs (the default 5 ms would let an
#: executor callback delay a tick by up to 5 ms).
SWITCH_INTERVAL_S = 1e-4


class Ticker:
    """Ticks of one emulator, published through the node's publishers."""

    def __init__(self, node, inputs):
        """Tick ``node``'s emulator; each tick first applies the command ``inputs``."""
        self._node, self.emu, self.lock = node, node.emulator, node.lock
        self._inputs, self._log = inputs, node.get_logger()
        self._clock_pub = node.publisher(CLOCK_TOPIC)
        self.fast_cdr = cdr_matches_rmw()
        self.k = 0
        self.stamp_base_ns = 0 if node.config.sim_time else self._ros_now_ns()
        self.lag = LagStats()
        self.last_sample = None
        self.diverged: Optional[str] = None
        self.error: Optional[BaseException] = None
        #: Called with (t0, k0) when the real-time loop anchors its deadlines at tick k0.
        self.on_anchor: Callable[[int, int], None] = lambda t0, k0: None
        self.scheduling = 'normal'
        self.live_view = None     # a live_view.LiveView fed from publish(), or None
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None

    @property
    def running(self) -> bool:
        """Tell whether the real-time tick thread runs."""
        return self._thread is not None

    def stamp_ns(self, k: int) -> int:
        """Return the stamp of tick k [ns]."""
        return self.stamp_base_ns + k * self._node.config.period_ns

    def _ros_now_ns(self) -> int:
        return self._node.get_clock().now().nanoseconds

    # ---------------------------------------------------------------- one tick
    def compute(self, k: int):
        """Advance the emulator one period (tick k) and build its messages."""
        with self.lock:
            sample = None
            for cmd in self._inputs.values():
                cmd.apply()
            if self.diverged is None:
                try:
                    sample = self.emu.tick()
                except ModelDivergedError as exc:
                    self.diverged = one_line(exc)
                    self._log.error(
                        f'{self.diverged}; no samples until the reset service is called')
        return self.encode(k, sample)

    def encode(self, k: int, sample):
        """Build tick k's messages for ``sample`` with the current snapshot."""
        config, pubs = self._node.live
        stamp = self.stamp_ns(k)
        if sample is None:
            messages = []
        elif self.fast_cdr:
            messages = tick_messages_serialized(sample, stamp, config.ambient_pressure,
                                                config.publish_ground_truth)
        else:
            messages = tick_messages(sample, stamp, config.ambient_pressure,
                                     config.publish_ground_truth)
        out = [(pubs[t], m) for t, m in messages]
        labels = getattr(sample, 'fault_labels', None)
        if labels is not None and FAULTS_TOPIC in pubs:      # at every change and 1 Hz
            out.append((pubs[FAULTS_TOPIC], fault_labels_message(labels, stamp)))
        view, live = self.live_view, None
        if view is not None and view.wants(k):   # the live view's decimated ticks, as CDR
            live = (view, messages if self.fast_cdr or sample is None else
                    tick_messages_serialized(sample, stamp, config.ambient_pressure,
                                             config.publish_ground_truth))
        return k, stamp, sample, out, live

    def publish(self, pending) -> int:
        """Publish a built tick (/clock first); return its index."""
        k, stamp, sample, messages, live = pending
        if self._clock_pub is not None:
            if self.fast_cdr:
                self._clock_pub.publish(clock_serialized(stamp))
            else:
                self._clock_pub.publish(Clock(clock=stamp_from_ns(stamp)))
        for pub, msg in messages:
            pub.publish(msg)
        if live is not None:
            live[0].offer(stamp, live[1])   # a deque append: never waits for a client
        labels = getattr(sample, 'fault_labels', None)
        if labels is not None and self.live_view is not None:
            self.live_view.offer_faults(stamp, labels)      # every label set, not decimated
        self.k = k
        if sample is not None:
            self.last_sample = sample
        return k

    def publish_initial(self) -> None:
        """Publish sample 0, the state at tick k (0 on a fresh node) without advancing."""
        with self.lock:
            sample = self.emu.initial_sample()
        self.publish(self.encode(self.k, sample))

    def step(self, n: int = 1) -> None:
        """Run n ticks now, in the calling thread (only while the tick thread is not running)."""
        if self._thread is not None:
            raise RuntimeError('step() while the real-time loop runs')
        for _ in range(n):
            self.publish(self.compute(self.k + 1))
            self._node.housekeeping(time.monotonic_ns())

    # ------------------------------------------------------------ the thread
    def start(self) -> None:
        """Start the real-time tick thread (idempotent)."""
        if self._thread is not None:
            return
        if sys.getswitchinterval() > SWITCH_INTERVAL_S:
            sys.setswitchinterval(SWITCH_INTERVAL_S)
        # A full garbage collection walks every object (rclpy, numpy, numba: ~130k,
        # 25-30 ms) and would stall a tick; objects alive now are start-up state, so move
        # them out of the collector's reach.  Per-tick garbage is freed by refcounting.
        gc.collect()
        gc.freeze()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name='hydro_rig_tick', daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the tick thread and wait for it (at most ``timeout`` s)."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)

    def _run(self):
        set_timer_slack_ns(1)
        cfg = self._node.config
        rtf = cfg.real_time_factor      # 1 unless publish_clock (config.py)
        pacer = Pacer(cfg.period_ns, scale=rtf or 1.0, paced=rtf != 0.0)
        try:
            if pacer.paced and cfg.realtime_priority > 0:
                self._set_realtime_priority(cfg.realtime_priority)
            k0 = self.k
            pending = self.compute(k0 + 1)
            # Anchor the deadlines (and the wall-clock stamps) only now, after the first
            # tick's one-off costs; the first tick is re-stamped.
            t0 = pacer.anchor(k0)
            if not cfg.publish_clock:
                self.stamp_base_ns = self._ros_now_ns() - k0 * cfg.period_ns
                pending = self.encode(k0 + 1, pending[2])
            self.on_anchor(t0, k0)
            if self._clock_pub is not None:   # sim time at start (0 on a fresh node)
                self._clock_pub.publish(Clock(clock=stamp_from_ns(self.stamp_ns(k0))))
            run_loop(pacer, pending, self.publish, self.compute, self._node.housekeeping,
                     self._stop.is_set, self.lag)
        except BaseException as exc:  # noqa: B902 - the thread must not die silently
            if self._node.context.ok() and not self._stop.is_set():
                self.error = exc
                self._log.error(f'tick thread stopped: {one_line(exc)}')
                if self._node.on_fatal is not None:
                    self._node.on_fatal(exc)

    def _set_realtime_priority(self, priority: int) -> None:
        """Use SCHED_FIFO for the tick thread only (Linux; needs CAP_SYS_NICE or rtprio)."""
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (OSError, AttributeError) as exc:
            self._log.warning(
                f'realtime_priority {priority}: SCHED_FIFO not permitted '
                f'({getattr(exc, "strerror", None) or exc}); the tick thread runs with normal '
                f'scheduling (grant it with an rtprio limit, see limits.conf(5))')
            return
        self.scheduling = f'SCHED_FIFO {priority}'
        self._log.info(f'tick thread: {self.scheduling}')
