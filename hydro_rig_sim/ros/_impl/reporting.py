"""
The node's reports: /diagnostics once a second and the one-line status log.

``Reporter`` keeps the diagnostics window (its start on CLOCK_MONOTONIC and the tick index
then; the real-time factor achieved over the last one) and the status line's schedule.
``housekeeping(now_ns)`` publishes what is due; the node calls it after each tick and from
lockstep's timer.  ``anchor(t0, k0)`` starts both anew when the real-time loop anchors its
deadlines (the ticker's ``on_anchor``).
"""

from __future__ import annotations

import math
import time
from typing import Dict, Optional

from hydro_rig_sim.interface import diagnostics as D
from hydro_rig_sim.interface.topics import DIAGNOSTICS_TOPIC
from hydro_rig_sim.model import Contact
from hydro_rig_sim.units import NS_PER_S
import rclpy

DIAGNOSTICS_PERIOD_NS = NS_PER_S


class Reporter:
    """/diagnostics and the status line of a configured node and its ticker."""

    def __init__(self, node, ticker, inputs: Dict[str, object], gc_stats):
        """Report on ``node``'s emulator, ``ticker``, command ``inputs`` and GC pauses."""
        self._node, self._ticker, self._inputs, self._gc = node, ticker, inputs, gc_stats
        self.rmw = rclpy.get_rmw_implementation_identifier()
        self._window = (time.monotonic_ns(), 0)     # (start [ns], tick index then)
        self._status_ns = time.monotonic_ns()
        self._rtf_achieved = math.nan

    def anchor(self, t0: int, k0: int) -> None:
        """Start the diagnostics window and the status schedule at t0 (tick k0)."""
        self._window = (t0, k0)
        self._status_ns = t0

    def housekeeping(self, now_ns: int) -> None:
        """Publish /diagnostics and the status line when due."""
        if now_ns - self._window[0] >= DIAGNOSTICS_PERIOD_NS:
            self.publish(now_ns)
        period = self._node.config.status_period_ns
        if period > 0 and now_ns - self._status_ns >= period:
            # Fixed schedule (no drift); re-anchor after a stall or a period change.
            self._status_ns += period
            if now_ns - self._status_ns >= period:
                self._status_ns = now_ns
            sim_time_s = self._ticker.k * self._node.config.period_ns / NS_PER_S
            self._node.get_logger().info(
                D.status_line(self._ticker.last_sample, sim_time_s, self._rtf_achieved))

    def snapshot(self, now_ns: Optional[int] = None) -> D.DiagnosticsSnapshot:
        """Return the figures of the window since the last call (and start a new window)."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        node, ticker, cfg = self._node, self._ticker, self._node.config
        last_ns, last_k = self._window
        k = ticker.k
        self._window = (now_ns, k)
        ticks = k - last_k
        if now_ns > last_ns:
            self._rtf_achieved = ticks * cfg.period_ns / (now_ns - last_ns)
        target = 0.0 if cfg.lockstep else cfg.real_time_factor   # lockstep: no speed target
        timing = D.timing_figures(
            ticker.lag, self._gc, self._rtf_achieved, target, ticks, ticker.scheduling,
            node.lockstep.timeouts() if cfg.lockstep else (None, None))
        refused, clamped = map(sum, zip(*(cmd.take_window() for cmd in self._inputs.values())))
        s = ticker.last_sample
        contact = Contact(s.truth['contact']).name if s is not None else 'unknown'
        extra = {'sim_time_s': f'{k * cfg.period_ns / NS_PER_S:.6f}', 'rmw': self.rmw,
                 'publish_encoding': 'preserialized CDR' if ticker.fast_cdr else 'message objects'}
        if ticker.live_view is not None:
            extra['foxglove_live_view'] = ticker.live_view.status()
        with node.lock:
            return D.emulator_snapshot(
                node.emulator, node.get_fully_qualified_name(), contact,
                'sim (/clock)' if cfg.sim_time else 'wall', diverged=ticker.diverged,
                commands_refused_window=refused, commands_clamped_window=clamped,
                timing=timing, extra=extra)

    def publish(self, now_ns: Optional[int] = None) -> None:
        """Publish one /diagnostics message for the window since the last one."""
        array = D.build_array(self.snapshot(now_ns), self._ticker.stamp_ns(self._ticker.k))
        self._node.publisher(DIAGNOSTICS_TOPIC).publish(array)
