"""
Live recorder: ``hydro_rig record`` - a small ``ros2 bag record`` for the rig's topics.

* Topics (record_topics.py): by default every topic of the rig's table in ``--namespace``
  (default ``/``), the command topics included; or the topics given (relative names resolve
  in ``--namespace``).  Table topics are subscribed at start-up with the table's types and
  QoS, before the rig node exists: started first, the recorder is on the graph when a lockstep
  rig checks its subscriptions, and the rig waits for them before sample 0, so the bag holds
  every sample from the first.  Other topics are discovered (up to ``--wait`` seconds).
  A topic enters the bag with its first message (with the QoS its publishers offer then).
* Subscriptions are ``raw=True`` (the serialized CDR bytes go to the bag unchanged), keep-last
  ``--queue-depth`` (default 10000 per topic) so a busy writer never makes DDS drop samples;
  callbacks only enqueue, the bag is written by the main thread, the executor spins in its
  own thread.  At the stop, what the subscriptions hold that no callback took yet is taken
  and written too (a reliable reader acknowledges a message before its callback runs).
* Bag time = reception time: the node clock when the subscription callback runs (system time;
  with ``use_sim_time`` the /clock time, like ``ros2 bag record``).  With ``use_sim_time``,
  messages that arrive before the first /clock are logged at its time (a lockstep rig's
  /clock 0 precedes sample 0).  ``--duration`` counts from the first message (sim time:
  from the first /clock).
* Ctrl-C / SIGTERM / ``--duration`` end the recording cleanly (summary + metadata.yaml).
  A killed process leaves ``<bag>_0.mcap`` readable up to the last closed chunk (a chunk is
  closed at least once a second) and no metadata.yaml: repair with ``hydro_rig record
  --recover DIR`` (or Jazzy's ``ros2 bag reindex DIR -s mcap``).
"""

from __future__ import annotations

import collections
from contextlib import suppress
from dataclasses import dataclass, KW_ONLY
import os
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Callable, Sequence, TextIO

from hydro_rig_sim.errors import BagError
from hydro_rig_sim.interface.dds_profile import node_profile
from hydro_rig_sim.interface.topics import CLOCK_TOPIC, msg_class
from hydro_rig_sim.rosbag.writer import BagWriter, check_output_dir

from .continuity import CLOCK, sample_stamp_ns
from .record_topics import bag_topic, discovered, plan_topics, subscription_qos

DEFAULT_QUEUE_DEPTH = 10000
FLUSH_PERIOD_S = 1.0
PROGRESS_PERIOD_S = 0.5


@dataclass
class RecordResult:
    path: Path
    counts: dict[str, int]
    elapsed_s: float
    bytes: int  # noqa: A003 (public result field, read by cli/bags.py and benchmarks)
    stopped_by: str             # "duration" | "signal" | "shutdown"

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


class _Stop(Exception):
    pass


def _short(topic: str, ns_prefix: str) -> str:
    if ns_prefix and topic.startswith(ns_prefix + '/'):
        return topic[len(ns_prefix) + 1:]
    return topic


@dataclass(eq=False)
class Recorder:
    """Record the rig's topics into a new rosbag2 v9 MCAP bag (subscribed at start-up)."""

    out_dir: Path | str
    topics: Sequence[str] = ()
    _: KW_ONLY
    duration: float | None = None
    wait: float = 10.0
    namespace: str | None = None
    use_sim_time: bool = False
    queue_depth: int = DEFAULT_QUEUE_DEPTH
    progress: TextIO | None = sys.stderr
    install_signal_handlers: bool = True

    def __post_init__(self) -> None:
        """Take the folder as a Path, the topics as a list, wait and depth as numbers."""
        self.out_dir = Path(self.out_dir)
        self.topics = list(self.topics)
        self.wait = float(self.wait)
        self.queue_depth = int(self.queue_depth)
        self._stop_reason: str | None = None
        self._wake = threading.Event()
        self._first_clock_ns: int | None = None
        self.on_started: Callable[[Recorder], None] | None = None  # for tests / embedding

    # ------------------------------------------------------------------------------------
    def stop(self, reason: str = 'signal') -> None:
        """Ask a running :meth:`run` to finish the bag (thread- and signal-safe)."""
        if self._stop_reason is None:
            self._stop_reason = reason
        self._wake.set()

    def run(self) -> RecordResult:
        if self.duration is not None and not self.duration > 0:
            raise BagError(f'--duration must be > 0 s (got {self.duration})')
        check_output_dir(self.out_dir)          # fail before touching ROS
        old_handlers = {}
        if self.install_signal_handlers and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                old_handlers[sig] = signal.signal(sig, lambda *_: self.stop('signal'))
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        context = rclpy.Context()
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        try:
            return self._run(context)
        finally:
            with suppress(Exception):
                context.try_shutdown()
            for sig, handler in old_handlers.items():
                signal.signal(sig, handler)

    # ------------------------------------------------------------------------------------
    def _publishers(self, node, topic: str) -> list:
        return [i for i in node.get_publishers_info_by_topic(topic)
                if not (i.node_name == node.get_name()
                        and i.node_namespace == node.get_namespace())]

    def _discover(self, node, topics) -> list:
        """Return ``topics`` with type and QoS once each has a publisher (else BagError)."""
        deadline = time.monotonic() + self.wait
        while not all(self._publishers(node, t.name) for t in topics):
            if self._stop_reason is not None:
                raise _Stop()
            if time.monotonic() >= deadline:
                missing = [t.name for t in topics if not self._publishers(node, t.name)]
                more = f' (and {len(missing) - 1} more)' if len(missing) > 1 else ''
                raise BagError(f'topic {missing[0]} has no publisher after {self.wait:g} s{more}')
            self._wake.wait(0.05)
        return [discovered(t, self._publishers(node, t.name)) for t in topics]

    def _subscribe(self, node, topic, append, now_ns):
        """Subscribe ``topic`` raw; the callback enqueues (topic, bag time, CDR bytes)."""
        # Bag time = the node clock when the callback runs, as in ros2 bag record (DDS'
        # received_timestamp is not monotonic per topic with Fast DDS, so not used).
        def callback(data, name=topic.name):
            append((name, now_ns(), data))
        return node.create_subscription(msg_class(topic.msgtype), topic.name, callback,
                                        subscription_qos(topic, self.queue_depth), raw=True)

    def _on_clock(self, data) -> None:
        if self._first_clock_ns is None:
            self._first_clock_ns = sample_stamp_ns(CLOCK, data)

    def _run(self, context) -> RecordResult:
        from rclpy.node import Node
        from rclpy.parameter import Parameter

        # the participant announces every 100 ms, so that a lockstep rig started after the
        # recorder finds its subscriptions before sample 0 (doc/recording.md)
        with node_profile():
            node = Node(f'hydro_rig_recorder_{os.getpid()}', context=context,
                        start_parameter_services=False,
                        parameter_overrides=[Parameter('use_sim_time', value=self.use_sim_time)])
        executor = _record_executor(context)
        queue: collections.deque = collections.deque()
        clock = node.get_clock()
        now_ns = (lambda: clock.now().nanoseconds) if self.use_sim_time else time.time_ns
        plan = plan_topics(self.topics, self.namespace)
        known = [t for t in plan if t.known]
        subs = [self._subscribe(node, t, queue.append, now_ns) for t in known]
        clock_subs = []
        if self.use_sim_time:   # the first /clock: where sim-time bag time and --duration start
            clock_subs.append(node.create_subscription(
                msg_class(CLOCK), CLOCK_TOPIC, self._on_clock, subscription_qos(
                    next(t for t in plan_topics() if t.name == CLOCK_TOPIC), 10), raw=True))
        executor.add_node(node)
        spin_error: list = []

        def spin():
            try:
                while context.ok() and self._stop_reason is None:
                    executor.spin_once(timeout_sec=0.1)
            except Exception as err:  # noqa: BLE001
                if self._stop_reason is None:
                    spin_error.append(err)
                    self.stop('error')

        spinner = threading.Thread(target=spin, name='hydro_rig_record_spin', daemon=True)
        spinner.start()
        try:
            try:
                found = self._discover(node, [t for t in plan if not t.known])
            except _Stop:
                raise BagError('interrupted before recording started; no bag written') from None
            subs += [self._subscribe(node, t, queue.append, now_ns) for t in found]
            topics = {t.name: t for t in known + found}     # names are unique (plan_topics)
            recorded = list(zip(subs, topics))              # (subscription, its topic)
            return self._record(node, queue, topics, now_ns, spinner, spin_error,
                                lambda: _take_rest(recorded, queue.append, now_ns))
        finally:
            self.stop('shutdown')
            spinner.join(timeout=5.0)
            for sub in subs + clock_subs:
                node.destroy_subscription(sub)
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()

    def _record(self, node, queue, topics, now_ns, spinner, spin_error,
                take_rest) -> RecordResult:
        meta = {
            'hydro_rig_sim.writer': 'record',
            'hydro_rig_sim.clock': 'sim' if self.use_sim_time else 'receive (system)',
            'hydro_rig_sim.ros_domain_id': os.environ.get('ROS_DOMAIN_ID', '0'),
        }
        bag = BagWriter(self.out_dir, [], custom_data=meta)
        bag.open()
        conns: dict = {}
        skipped: set = set()
        use_sim = self.use_sim_time
        popleft, write = queue.popleft, bag.write_conn

        def drain(n: int) -> None:
            floor = self._first_clock_ns or 0
            for _ in range(n):
                topic, t, data = popleft()
                conn = conns.get(topic)
                if conn is None:
                    if topic in skipped:
                        continue
                    try:
                        bag.add_topic(bag_topic(topics[topic], self._publishers(node, topic)))
                    except BagError as err:     # e.g. a publisher's type hash is not Jazzy's
                        skipped.add(topic)
                        print(f'hydro_rig record: {err}; not recorded', file=sys.stderr)
                        continue
                    conn = conns[topic] = bag.connection(topic)
                write(conn, topic, max(t, floor), data)

        try:
            start_wall = time.monotonic()
            first_wall, warned = None, False
            if self.on_started is not None:
                self.on_started(self)
            last_flush = last_progress = time.monotonic()
            names = list(topics)
            ns_prefix = names[0].rsplit('/', 2)[0] if names and names[0].count('/') > 2 else ''
            while True:
                # sim time: hold messages until the first /clock gives their bag time
                n = len(queue) if not use_sim or self._first_clock_ns is not None else 0
                drain(n)
                now = time.monotonic()
                if use_sim and self._first_clock_ns is None and not warned \
                        and now - start_wall > self.wait:
                    warned = True
                    print(f'hydro_rig record: use_sim_time: no message on {CLOCK_TOPIC} within '
                          f'{self.wait:g} s; messages are held until the first', file=sys.stderr)
                if first_wall is None and bag.counts:
                    first_wall = now
                if self.duration is not None:
                    if use_sim:
                        elapsed = (0.0 if self._first_clock_ns is None
                                   else (now_ns() - self._first_clock_ns) / 1e9)
                    else:
                        elapsed = 0.0 if first_wall is None else now - first_wall
                    if elapsed >= self.duration:
                        self.stop('duration')
                if self._stop_reason is not None:
                    break
                if now - last_flush >= FLUSH_PERIOD_S:
                    bag.flush()
                    last_flush = now
                if self.progress is not None and now - last_progress >= PROGRESS_PERIOD_S:
                    self._print_progress(now - start_wall, bag, ns_prefix, final=False)
                    last_progress = now
                if not n:
                    self._wake.wait(0.005)
            reason = self._stop_reason
            spinner.join(timeout=5.0)
            # messages already taken by callbacks are still queued; messages DDS received
            # (and acknowledged) that no callback took yet are still in the subscriptions
            if not spinner.is_alive():
                take_rest()
            drain(len(queue))
            if spin_error:
                raise BagError(f'executor failed: {spin_error[0]}')
            elapsed = time.monotonic() - start_wall
            bag.close()
        except BaseException:
            bag.abort()
            raise
        if self.progress is not None:
            self._print_progress(elapsed, bag, ns_prefix, final=True)
        size = sum(p.stat().st_size for p in self.out_dir.iterdir())
        return RecordResult(self.out_dir, dict(bag.counts), elapsed, size, reason)

    def _print_progress(self, elapsed: float, bag: BagWriter, ns_prefix: str, final: bool) -> None:
        """
        Progress: elapsed, MB written, messages per topic.

        On a terminal a block (one line per topic) redrawn in place; otherwise (log file, pipe)
        one line every 5 s and a final one.
        """
        stream = self.progress
        head = (f'{"recorded" if final else "recording"} {self.out_dir}: {elapsed:.1f} s, '
                f'{bag.bytes_written / 1e6:.2f} MB, {sum(bag.counts.values())} messages')
        tty = hasattr(stream, 'isatty') and stream.isatty()
        if tty:
            width = max(len(t) for t in bag.counts) if bag.counts else 0
            lines = [head] + [f'  {t:<{width}} {c:>9}' for t, c in bag.counts.items()]
            prev = getattr(self, '_tty_lines', 0)
            out = (f'\x1b[{prev}F' if prev else '') + ''.join(f'\x1b[K{ln}\n' for ln in lines)
            stream.write(out)
            self._tty_lines = len(lines)
        elif final or int(elapsed / 5.0) != getattr(self, '_last_plain', -1):
            self._last_plain = int(elapsed / 5.0)
            per = ', '.join(f'{_short(t, ns_prefix)} {c}' for t, c in bag.counts.items())
            stream.write(f'{head} ({per})\n')
        stream.flush()


def _take_rest(subs, append, now_ns) -> None:
    """
    Enqueue what ``subs`` ((subscription, topic) pairs) still hold, as their callbacks would.

    Called once the executor stopped spinning, so nothing else takes from them.
    A reliable reader acknowledges a message when DDS stores it, before the executor calls
    the callback: without this, messages acknowledged just before the stop were lost.
    """
    for sub, name in subs:
        while True:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                break
            append((name, now_ns(), taken[0]))


def _record_executor(context):
    """
    Return rclpy's C++ EventsExecutor when available, else SingleThreadedExecutor.

    EventsExecutor takes about 3x less CPU per message than the Python
    SingleThreadedExecutor. ``HYDRO_RIG_RECORD_EXECUTOR=single`` forces the latter.
    """
    from rclpy.executors import SingleThreadedExecutor

    if os.environ.get('HYDRO_RIG_RECORD_EXECUTOR', 'events') != 'single':
        with suppress(ImportError, AttributeError, RuntimeError):
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def record(out_dir: Path | str, topics: Sequence[str] = (), **kwargs) -> RecordResult:
    """Record: convenience wrapper for ``Recorder(out_dir, topics, **kwargs).run()``."""
    return Recorder(out_dir, topics, **kwargs).run()
