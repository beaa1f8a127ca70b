"""
Lockstep mode of the node: discovery, sample 0, the barrier, the ``step`` service, the guard.

With ``lockstep:=true`` the node never advances on the wall clock.  It is its own time
source (``/clock`` and stamps k*T from 0) and, once ``begin()`` is called (doc/lockstep.md):

1. waits until discovery is complete (:class:`Discovery`): every ``lockstep.wait_for``
   topic has a matched publisher, and each of the node's sample publishers (and ``/clock``)
   has matched at least as many subscriptions as the ROS graph shows on its topic (those
   of QoS-compatible profiles), both holding with no change of those counts for
   ``SETTLE_S`` -- so a controller's or a recorder's subscription that exists gets sample 0;
2. publishes sample 0: the initial state at t = 0, stamp 0, ``/clock`` 0;
3. computes tick k+1 once every listed topic has delivered a message since sample k
   (hydro_rig_sim/lockstep_barrier.py: one message per topic per tick, in order, so a message
   published before sample 0 is the command for tick 1) -- the tick runs right in the
   subscription callback that completes the barrier;

and also ticks when the ``step`` service (std_srvs/Trigger) is called
(``lockstep.steps_per_call`` ticks, answered once published; in wall-clock mode it answers
success=false), or when the ``lockstep.timeout`` guard (wall seconds, 0 = off, else at least
``LOCKSTEP_TIMEOUT_MIN``) expires while the barrier waits: the tick runs on the commands in force,
is counted in /diagnostics (WARN) and logged, naming the silent topic, at most once a second.
During discovery the guard publishes sample 0 instead, naming what was missing.  With an
empty ``lockstep.wait_for`` only the ``step`` service advances: its first call publishes
sample 0 before its ticks (the caller's subscriptions exist by then).  The step loop checks
the context before each tick, so a shutdown (a signal) ends a long call, and the reply then
says how many ticks ran (success=false).

Everything runs in the executor's thread (no tick thread), so a run is deterministic: the
same parameters, seed and controller give bit-identical samples.  The in-process test
harness (hydro_rig_sim/testing) drives ``start()`` and ``tick()`` itself, with the same
:class:`Discovery` and ``barrier``.
"""

from __future__ import annotations

import time
from typing import Callable, Dict, List, Optional, Tuple

from hydro_rig_sim.interface.topics import CLOCK_TOPIC
from hydro_rig_sim.lockstep_barrier import LockstepBarrier
from hydro_rig_sim.ros._impl.rate_limit import RateLimitedLog
from hydro_rig_sim.units import NS_PER_S
from rclpy.clock import Clock, ClockType
from rclpy.qos import qos_check_compatible, QoSCompatibility, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

#: Longest period of the guard's check timer [s].
GUARD_CHECK_MAX_S = 0.05
DIAGNOSTICS_TIMER_S = 1.0
#: Discovery counts as complete once its conditions held, with no change on the rig's
#: topics (publishers of the waited-for topics, subscriptions and matches of its sample
#: topics), this long [s].
SETTLE_S = 0.5
#: Period of the discovery check before sample 0 [s].
DISCOVERY_CHECK_S = 0.01
#: After this long without sample 0 [s], log once what discovery waits for.
DISCOVERY_REPORT_S = 5.0
#: QoS of the command subscriptions in lockstep: reliable keep-last 10, so no barrier
#: message is dropped (controllers must publish reliable, rclpy's default).
RELIABLE_COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class Discovery:
    """Whether the graph around the rig node has settled (step 1 of the protocol)."""

    def __init__(self, node, topics: Callable[[], Tuple[str, ...]], settle_s: float = SETTLE_S):
        """Check ``node``'s subscriptions of ``topics()`` and its sample publishers."""
        self._node, self._topics = node, topics
        self.settle_s = settle_s
        self._since_ns: Optional[int] = None
        self._last: Optional[tuple] = None

    def waiting_for(self) -> str:
        """Return what discovery still waits for, as text for a log line or a timeout."""
        return '; '.join(self._survey()[0]) or 'the graph to settle'

    def _survey(self) -> Tuple[List[str], tuple]:
        """Return (what is pending, the counts seen: a change restarts the settle window)."""
        node, out, counts = self._node, [], []
        subs = {s.topic_name: s for s in node.subscriptions}
        for topic in self._topics():
            name = node.resolve_topic_name(topic)
            sub = subs.get(name)
            if sub is not None:
                publishers = sub.get_publisher_count()
                counts.append(publishers)
                if publishers == 0:
                    out.append(f'a publisher on {name}')
        for pub in self._sample_publishers():
            expected = self.subscriptions_to_match(pub)
            matched = pub.get_subscription_count()
            counts += [expected, matched]
            if matched < expected:
                out.append(f'{pub.topic_name} to match the subscriptions on the graph '
                           f'({matched} of {expected})')
        return out, tuple(counts)

    def subscriptions_to_match(self, publisher) -> int:
        """
        Count the subscriptions the graph shows on ``publisher``'s topic that it can match.

        Judged against what the graph shows for the publisher itself, i.e. what DDS offers:
        its type, and its QoS (``publisher.qos_profile`` is the request, whose 0 deadline and
        lease mean "infinite" and whose system-default liveliness means automatic, and
        ``qos_check_compatible`` reads those as incompatible with every subscription).
        Until the graph shows the publisher, every subscription counts.
        """
        node = self._node
        me = (node.get_name(), node.get_namespace())
        offered = [i for i in node.get_publishers_info_by_topic(publisher.topic_name)
                   if (i.node_name, i.node_namespace) == me]
        return sum(1 for info in node.get_subscriptions_info_by_topic(publisher.topic_name)
                   if not offered or (info.topic_type == offered[0].topic_type
                                      and qos_check_compatible(offered[0].qos_profile,
                                                               info.qos_profile)[0]
                                      != QoSCompatibility.ERROR))

    def _sample_publishers(self):
        node = self._node
        pubs = [node.publisher(t) for t in node.publisher_topics] + [node.publisher(CLOCK_TOPIC)]
        return [p for p in pubs if p is not None]

    def settled(self, now_ns: Optional[int] = None) -> bool:
        """Return True once nothing was pending, with the same counts, for the window."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        pending, counts = self._survey()
        if pending or counts != self._last:
            self._since_ns, self._last = None, counts
            if pending:
                return False
        if self._since_ns is None:
            self._since_ns = now_ns
        return now_ns - self._since_ns >= self.settle_s * NS_PER_S


class LockstepDriver:
    """Advance a node's Ticker by the lockstep rules."""

    def __init__(self, node, ticker):
        """Create the ``step`` service on ``node`` (in both modes) and the barrier."""
        cfg = node.config
        self.enabled = cfg.lockstep
        self.barrier = LockstepBarrier(cfg.lockstep_wait_for if cfg.lockstep else ())
        self.discovery = Discovery(node, lambda: self.barrier.topics)
        self._node, self._ticker = node, ticker
        self._timeout_ns = int(round(cfg.lockstep_timeout * NS_PER_S))
        self._inputs: Dict[str, Callable] = {}
        self._auto = self._paused = False
        self._waiting_since_ns = time.monotonic_ns()
        self._window_timeouts = 0
        self._report = RateLimitedLog(node.get_logger().warning)
        self._dropped_reported = 0
        self._discovery_reported = False
        self._timers = []
        self._discovery_timer = None
        self._service = node.create_service(Trigger, 'step', self._on_step)

    @property
    def started(self) -> bool:
        """Tell whether sample 0 is published."""
        return self.barrier.started

    # ------------------------------------------------------------ protocol
    def begin(self) -> None:
        """Advance on the barrier and the guard from now on (the node process, not a harness)."""
        if not self.enabled:
            raise RuntimeError('lockstep driver started without lockstep:=true')
        self._auto, self._paused = True, False
        self._waiting_since_ns = time.monotonic_ns()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if not self.started and self.barrier.topics:   # else: sample 0 with the first step call
            self._discovery_timer = self._node.create_timer(
                DISCOVERY_CHECK_S, self._check_discovery, clock=steady)
            self._timers.append(self._discovery_timer)
        if self.barrier.topics and self._timeout_ns > 0:
            period = min(self._timeout_ns / NS_PER_S / 4.0, GUARD_CHECK_MAX_S)
            self._timers.append(self._node.create_timer(period, self._check_guard, clock=steady))
        self._timers.append(self._node.create_timer(
            DIAGNOSTICS_TIMER_S, self._housekeeping, clock=steady))

    def pause(self) -> None:
        """Stop advancing (node stopped, lifecycle deactivate) until ``begin()`` again."""
        self._auto, self._paused = False, True
        for timer in self._timers:
            self._node.destroy_timer(timer)
        self._timers, self._discovery_timer = [], None

    def wrap(self, command_input):
        """Return the subscription callback: apply the command if it is for the next tick."""
        topic = command_input.topic
        self._inputs[topic] = command_input

        def callback(msg):
            if self.barrier.offer(topic, msg):
                command_input(msg)
                if self._auto:
                    self._advance()
        return callback

    def _advance(self) -> None:
        """Tick while the barrier holds (kept messages may complete the next one at once)."""
        while self._auto and self.barrier.topics and self.barrier.satisfied():
            if not self.tick()[0]:
                return

    def start(self) -> None:
        """Publish sample 0 (the state at t = 0, stamp 0, /clock 0) unless it is out."""
        if self.started:
            return
        try:
            self._ticker.publish_initial()
        except Exception:  # noqa: B902 - publishing fails once SIGINT shut the context down
            if self._node.context.ok():
                raise
            return
        self.barrier.start()
        self._waiting_since_ns = time.monotonic_ns()
        if self._discovery_timer is not None:
            self._node.destroy_timer(self._discovery_timer)
            self._timers.remove(self._discovery_timer)
            self._discovery_timer = None
        if self._auto:
            self._advance()       # messages from before sample 0 may complete tick 1

    def tick(self, timed_out: bool = False) -> Tuple[bool, object]:
        """
        Compute and publish the next tick now (sample 0 first if it is not out).

        Returns (published, its TickSample or None if the model diverged).
        """
        self.start()
        try:
            self._ticker.step(1)
        except Exception:  # noqa: B902 - publishing fails once SIGINT shut the context down
            if self._node.context.ok():
                raise
            return False, None
        for topic, message in self.barrier.published(timed_out):
            self._inputs[topic](message)
        self._waiting_since_ns = time.monotonic_ns()
        if self.barrier.dropped > self._dropped_reported:
            self._report('lockstep: a controller runs ahead of the rig (more than one message '
                         'per sample): the oldest kept commands were dropped')
            self._dropped_reported = self.barrier.dropped
        return True, self._ticker.last_sample

    # ----------------------------------------------------- discovery, guard
    def _check_discovery(self) -> None:
        if self.started or self.discovery.settled():
            self.start()
            return
        waited = time.monotonic_ns() - self._waiting_since_ns
        if not self._discovery_reported and waited >= DISCOVERY_REPORT_S * NS_PER_S:
            self._discovery_reported = True
            self._node.get_logger().info(
                f'lockstep: sample 0 waits for {self.discovery.waiting_for()} '
                '(start the controller, see doc/lockstep.md)')
        if self.barrier.topics and self._timeout_ns > 0 and waited >= self._timeout_ns:
            self._window_timeouts += 1
            self.barrier.timeouts += 1
            self._report(f'lockstep timeout: discovery waited '
                         f'{self._timeout_ns / NS_PER_S:g} s for {self.discovery.waiting_for()}; '
                         'published sample 0 anyway')
            self.start()

    def _check_guard(self) -> None:
        now = time.monotonic_ns()
        if not self.started or now - self._waiting_since_ns < self._timeout_ns:
            return
        missing = ', '.join(self.barrier.missing())
        self._window_timeouts += 1
        self.tick(timed_out=True)
        self._report(f'lockstep timeout: no message on {missing} within '
                     f'{self._timeout_ns / NS_PER_S:g} s; advanced to tick {self._ticker.k} '
                     'with the commands in force')
        self._advance()       # messages kept for later ticks may complete the next one

    def timeouts(self) -> Tuple[int, int]:
        """Return (timeouts in the diagnostics window, total) and start a new window."""
        window, self._window_timeouts = self._window_timeouts, 0
        return window, self.barrier.timeouts

    def _housekeeping(self) -> None:
        self._node.housekeeping(time.monotonic_ns())   # diagnostics while waiting

    # ------------------------------------------------------------- service
    def _on_step(self, request, response):
        refusal = ('not in lockstep mode: the node runs on the wall clock (start it with '
                   '-p lockstep:=true)' if not self.enabled else
                   'the node is stopped or inactive: no ticks (activate it first)'
                   if self._paused else None)
        if refusal is not None:
            response.success, response.message = False, refusal
            return response
        n = self._node.config.lockstep_steps_per_call
        k0 = self._ticker.k
        ok = self._node.context.ok
        for _ in range(n):
            if not ok():            # shut down (a signal) inside a long call: stop here
                break
            self.tick()
        k = self._ticker.k
        done = k - k0
        t = f'tick {k}, t={k * self._node.config.period_ns / NS_PER_S:.6f} s'
        response.success = done == n
        response.message = (f'advanced {n} tick(s) to {t}' if done == n else
                            f'interrupted by shutdown: advanced {done} of {n} tick(s), to {t}')
        return response

    def destroy(self) -> None:
        """Destroy the timers and the ``step`` service (lifecycle cleanup)."""
        self.pause()
        self._node.destroy_service(self._service)
