"""
The console's time and playback control: Foxglove's playback bar drives a lockstep rig.

In lockstep (``lockstep:=true``) the rig advances only when told, so the playback bar can
drive it; every action runs in the node's executor thread (console.ExecutorQueue), where
the lockstep driver ticks, and uses the driver's public methods (``tick``, ``pause``,
``begin``):

* play at speed s: without ``lockstep.wait_for`` topics a steady-clock timer advances the
  rig at s times real time (at most ``MAX_CATCH_UP`` ticks per timer call: a rig that
  cannot keep up runs slower, it never bursts); with a barrier the controller sets the
  pace, so play resumes the barrier (and the guard) and the speed is not applied;
* pause holds: no tick at all (the barrier and the guard are paused too; the ROS ``step``
  service answers false while held: use the console's ``step``);
* step (the ``step`` service, console_services.py) advances n ticks, held or not;
* a seek forward advances to the requested time; the rig cannot go back in time.

The state sent back is the rig's simulation time and status.  In wall-clock mode the rig is
live: every request is answered Playing, at the node's real-time factor, with a status
message saying that playback control does not apply.
"""

from __future__ import annotations

from contextlib import suppress
import math
import time
from typing import Callable

from foxglove.websocket import PlaybackCommand, PlaybackState, PlaybackStatus
from rclpy.clock import Clock, ClockType

#: Playback speeds accepted [-] (a request outside is clamped).
SPEED_RANGE = (0.01, 100.0)
#: Most ticks one play-timer call runs (the rest of a backlog is dropped, not burst).
MAX_CATCH_UP = 1000
#: Most ticks one seek advances (as lockstep.steps_per_call).
MAX_SEEK_TICKS = 1_000_000
_TIMER_PERIOD_RANGE_S = (1e-3, 0.05)


class PlaybackError(ValueError):
    """A playback request that cannot be honoured (its message says why)."""


class Playback:
    """Play, pause, step and seek a lockstep rig (see the module docstring)."""

    def __init__(self, node, queue, status: Callable[[str, str], None]):
        """Control ``node``; ``status(text, level)`` tells the clients."""
        self._node, self._queue, self._status = node, queue, status
        cfg = node.config
        self.server = None
        self.lockstep = cfg.lockstep
        self._barrier = bool(cfg.lockstep_wait_for)
        self.speed = 1.0
        self.playing = self.lockstep and self._barrier     # the barrier drives from start
        self._timer = None
        self._origin = (0, 0)         # (steady ns, ticks run) of the play timer

    # ------------------------------------------------------------ state
    def state(self, request_id=None, did_seek: bool = False) -> PlaybackState:
        """Return the playback state now (at the time of the last tick)."""
        node = self._node
        now = int(node.stamp_ns(node.tick_count))
        if not self.lockstep:     # (real_time_factor is 1 unless publish_clock: config.py)
            speed = node.config.real_time_factor
            return PlaybackState(PlaybackStatus.Playing, now, float(speed), False, request_id)
        status = PlaybackStatus.Playing if self.playing else PlaybackStatus.Paused
        return PlaybackState(status, now, float(self.speed), did_seek, request_id)

    def broadcast(self) -> None:
        """Send the state to every client (after a change not asked by a request)."""
        if self.server is not None:
            with suppress(Exception):         # a stopped server: nobody to tell
                self.server.broadcast_playback_state(self.state())

    # ------------------------------------------------------------ requests
    def request(self, request) -> PlaybackState:
        """Answer a playback control request: called in an SDK thread, run in the executor."""
        return self._queue.call(lambda: self._handle(request))

    def _handle(self, request) -> PlaybackState:
        if not self.lockstep:
            self._status('the rig runs on the wall clock: it is live, playback control does '
                         'not apply (start it with -p lockstep:=true to pause and step)', 'info')
            return self.state(request.request_id)
        did_seek = False
        try:
            self._check_active()
            if request.seek_time is not None:
                did_seek = self.seek(int(request.seek_time))
            if request.playback_command == PlaybackCommand.Pause:
                self.pause()
            else:
                self.play(request.playback_speed)
        except PlaybackError as exc:
            self._status(str(exc), 'warning')
        return self.state(request.request_id, did_seek)

    def _check_active(self) -> None:
        if not self._node.active:
            raise PlaybackError('the node is not active: no ticks (activate it first)')

    def pause(self) -> None:
        """Hold the rig: no tick until play or step."""
        self._stop_timer()
        if self.playing:
            self._node.lockstep.pause()
        self.playing = False

    def play(self, speed: float) -> None:
        """Run the rig: at ``speed`` x real time (no barrier) or as the barrier drives."""
        speed = float(speed) if isinstance(speed, (int, float)) else math.nan
        if not math.isfinite(speed) or speed <= 0:
            raise PlaybackError(f'playback speed {speed!r}: must be a finite speed > 0')
        self.speed = min(max(speed, SPEED_RANGE[0]), SPEED_RANGE[1])
        if not self.playing:
            lockstep = self._node.lockstep
            lockstep.pause()          # (idempotent) then begin: one set of timers
            lockstep.begin()
            self.playing = True
        if self._barrier:
            self._status('lockstep with a barrier: the controller sets the pace, the playback '
                         'speed is not applied', 'info')
            return
        self._stop_timer()
        period_s = self._node.period_ns / 1e9 / self.speed
        period_s = min(max(period_s, _TIMER_PERIOD_RANGE_S[0]), _TIMER_PERIOD_RANGE_S[1])
        self._origin = (time.monotonic_ns(), 0)
        self._timer = self._node.create_timer(period_s, self._on_timer,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    def step(self, n: int) -> str:
        """Advance ``n`` ticks now (executor thread); return the reply text."""
        if not self.lockstep:
            raise PlaybackError('step: not in lockstep mode: the rig runs on the wall clock '
                                '(start it with -p lockstep:=true)')
        self._check_active()
        lockstep = self._node.lockstep
        for _ in range(n):
            lockstep.tick()
        self.broadcast()
        k = self._node.tick_count
        return f'advanced {n} tick(s) to tick {k}, t={k * self._node.period_ns / 1e9:.6f} s'

    def seek(self, target_ns: int) -> bool:
        """Advance to ``target_ns`` (forward only); return True if the rig moved."""
        node = self._node
        now = node.stamp_ns(node.tick_count)
        if target_ns <= now:
            raise PlaybackError(f'seek to t={target_ns / 1e9:.6f} s: the rig is at '
                                f't={now / 1e9:.6f} s and cannot go back in time')
        n = min(-(-(target_ns - now) // node.period_ns), MAX_SEEK_TICKS)
        self.step(int(n))
        return True

    # ------------------------------------------------------------ the timer
    def _on_timer(self) -> None:
        start_ns, done = self._origin
        due = int((time.monotonic_ns() - start_ns) * self.speed / self._node.period_ns) - done
        n = min(due, MAX_CATCH_UP)
        lockstep = self._node.lockstep
        for _ in range(max(n, 0)):
            lockstep.tick()
        self._origin = (start_ns, done + n) if due <= MAX_CATCH_UP else (
            time.monotonic_ns(), 0)

    def _stop_timer(self) -> None:
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None

    def close(self) -> None:
        """Stop the play timer."""
        self._stop_timer()
