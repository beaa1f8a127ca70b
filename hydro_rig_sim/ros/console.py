"""
The rig console: operate the node from Foxglove (``-p foxglove.port:=N``).

The live view (live_view.py) serves the samples; the console adds to the same server

* ClientPublish: a client advertises ``prv/command`` / ``bdcv/command`` (json
  ``{"data": x}`` or cdr std_msgs/Float64) and publishes; each message is handed to the
  node's executor thread and takes the path of a ROS command message
  (``node.command_message``: the same validation, clamping, diagnostics counts and, in
  lockstep, the same barrier);
* Parameters: console_params.py (the node's own ROS parameters);
* Services ``reset``, ``step``, ``inject_fault``, ``clear_faults``: console_services.py;
* PlaybackControl: console_playback.py.

Threads: the SDK calls the listener from its own threads.  Nothing there touches the node:
work goes through ``ExecutorQueue`` (a guard condition of the node), so it runs in the
executor thread like every ROS callback; replies wait for it (``call``, with a timeout).
Every complaint about a client goes to the clients as a status message and to the node's
log through the one rate limiter (_impl/rate_limit.py), as do the SDK's own log records.
"""

from __future__ import annotations

import collections
import concurrent.futures
from contextlib import suppress
import ipaddress
import json
import logging
import math
import socket
import time
from typing import Callable, Dict, Tuple

from foxglove import StatusLevel
from foxglove.websocket import Capability, ServerListener
from hydro_rig_sim.errors import one_line
from hydro_rig_sim.interface.messages import float64_serialized
from hydro_rig_sim.interface.topics import COMMAND_TOPICS, DIAGNOSTIC_ARRAY, FAULTS_TOPIC

from ._impl.rate_limit import RateLimitedLog
from .console_params import ParameterBridge
from .console_playback import Playback
from .console_services import console_services, ConsoleError
from .live_view import LiveView, LiveViewError, sample_channels, SUBPROTOCOL

#: Jobs the executor queue holds before it refuses more (a client flood is dropped, counted).
QUEUE_LIMIT = 10_000
#: Longest run of console jobs per executor wake-up while the tick thread runs [s]
#: (a fraction of a 1 kHz period; a longer job still runs, the next waits for a kick).
JOB_BUDGET_S = 300e-6
#: How long a reply waits for the executor thread [s].
CALL_TIMEOUT_S = 10.0
#: Largest command message accepted from a client [bytes] (a Float64 is 12 bytes of CDR).
MAX_COMMAND_BYTES = 4096
#: Encodings a client may publish commands in (serverInfo ``supportedEncodings``).
ENCODINGS = ('json', 'cdr')
FLOAT64_SCHEMAS = ('', 'std_msgs/msg/Float64', 'std_msgs/Float64')
#: Server time range advertised with PlaybackControl [ns] (the SDK needs one; a live rig
#: has no end).
TIME_RANGE = (0, 2 ** 62)
_SDK_LOGGERS = ('foxglove', 'foxglove_py')


class ExecutorQueue:
    """
    Run callables in the node's executor thread (through a guard condition).

    While the real-time tick thread runs (``deferred()`` true), a posted job does not wake
    the executor at once: the tick thread ``kick``s it right after each publication, and one
    wake-up runs jobs for at most ``JOB_BUDGET_S``.  The jobs then fill the slack between a
    publication and the next deadline instead of contending with the publication for the
    GIL (each rclpy publish releases it; a busy executor thread would take it each time).
    """

    def __init__(self, node, warn: Callable[[str], None], limit: int = QUEUE_LIMIT):
        """Create the guard condition on ``node``."""
        self._node, self._limit = node, limit
        self._jobs: collections.deque = collections.deque()
        self._log = RateLimitedLog(warn)
        self.dropped = 0
        self.closed = False
        self.deferred: Callable[[], bool] = lambda: False
        self._waiting = set()       # futures of ``call``s not answered yet
        self._guard = node.create_guard_condition(self._run)

    def post(self, job: Callable[[], object]) -> bool:
        """Queue ``job`` (any thread); False if the queue is full or closed (counted)."""
        if self.closed or len(self._jobs) >= self._limit:
            self.dropped += 1
            self._log(f'Foxglove console: {self.dropped} client requests dropped '
                      f'(the executor queue holds {self._limit})')
            return False
        self._jobs.append(job)
        # (appended before the test: a tick thread that stops now kicks it on its way out)
        return self.deferred() or self._trigger()

    def kick(self) -> None:
        """Wake the executor for the queued jobs (the tick thread, after a publication)."""
        if self._jobs and not self.closed:
            self._trigger()

    def _trigger(self) -> bool:
        try:
            self._guard.trigger()
        except Exception:  # noqa: B902 - destroyed by a concurrent close: the job is dropped
            return False
        return True

    def call(self, fn: Callable[[], object], timeout: float = CALL_TIMEOUT_S):
        """Run ``fn`` in the executor thread and return its result (or raise its error)."""
        future: concurrent.futures.Future = concurrent.futures.Future()

        def job():
            if future.set_running_or_notify_cancel():
                try:
                    future.set_result(fn())
                except BaseException as exc:  # noqa: B902 - handed to the caller
                    future.set_exception(exc)
        self._waiting.add(future)
        try:
            if not self.post(job):
                raise ConsoleError('the node is busy or shutting down: request dropped')
            return future.result(timeout)
        except concurrent.futures.TimeoutError:
            future.cancel()
            raise ConsoleError(f'the node did not answer within {timeout:g} s') from None
        except concurrent.futures.CancelledError:
            raise ConsoleError('the node is shutting down: request dropped') from None
        finally:
            self._waiting.discard(future)

    def _run(self) -> None:
        end = time.perf_counter() + JOB_BUDGET_S
        for _ in range(len(self._jobs)):   # what is queued now; later jobs re-trigger
            try:
                job = self._jobs.popleft()
            except IndexError:
                return
            try:
                job()
            except Exception as exc:  # noqa: B902 - one bad request must not stop the others
                self._log(f'Foxglove console: request failed: {exc}')
            if time.perf_counter() > end and self._jobs:
                if not self.deferred():     # the rest at the next kick, or now
                    self._trigger()
                return

    def close(self) -> None:
        """Refuse new jobs, drop the queued ones (their callers get an error), destroy."""
        self.closed = True
        self._jobs.clear()
        for future in list(self._waiting):     # their callers answer at once, not on timeout
            future.cancel()
        self._node.destroy_guard_condition(self._guard)


class SdkLogBridge(logging.Handler):
    """Route the SDK's log records (invalid client frames...) through the rate limiter."""

    def __init__(self, warn: Callable[[str], None]):
        """Forward WARNING and above to ``warn``, at most one line a second."""
        super().__init__(logging.WARNING)
        self._log = RateLimitedLog(warn)

    def emit(self, record: logging.LogRecord) -> None:
        """Log one record (rate-limited)."""
        try:
            text = one_line(record.getMessage())[:300]
        except Exception:  # noqa: B902 - a bad record must not raise into the SDK
            text = record.name
        self._log(f'Foxglove: {text}')

    def install(self) -> None:
        """Attach to the SDK's loggers (and keep their records off the root handlers)."""
        for name in _SDK_LOGGERS:
            logger = logging.getLogger(name)
            logger.addHandler(self)
            logger.propagate = False

    def uninstall(self) -> None:
        """Detach (the last bridge gone, the loggers propagate again)."""
        for name in _SDK_LOGGERS:
            logger = logging.getLogger(name)
            logger.removeHandler(self)
            if not logger.handlers:
                logger.propagate = True


def is_loopback(host: str) -> bool:
    """Tell whether every address ``host`` names is a loopback address (False if unknown)."""
    with suppress(ValueError):
        return ipaddress.ip_address(host).is_loopback
    try:
        infos = socket.getaddrinfo(host, None)
    except (OSError, UnicodeError):
        return False
    return bool(infos) and all(ipaddress.ip_address(i[4][0].split('%')[0]).is_loopback
                               for i in infos)


def check_host(host: str, allow_remote: bool) -> None:
    """Refuse a host that is not loopback unless ``foxglove.allow_remote`` is true."""
    if allow_remote or is_loopback(host):
        return
    try:
        socket.getaddrinfo(host, None)
    except (OSError, UnicodeError):
        return      # not an address at all: the server's start-up error names it
    raise LiveViewError(f'foxglove.host: {host!r} is not a loopback address and the console '
                        'has no authentication; set foxglove.allow_remote:=true to let other '
                        'hosts operate the rig')


def json_command(data: bytes) -> float:
    """Return ``x`` of a JSON command ``{"data": x}``; raise ValueError saying what is wrong."""
    try:
        msg = json.loads(bytes(data))
    except (ValueError, RecursionError) as exc:
        raise ValueError(f'not JSON ({one_line(exc)[:80]})') from None
    value = msg.get('data') if isinstance(msg, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError('not a std_msgs/Float64 in JSON: {"data": <number>} expected')
    try:
        return float(value)     # NaN, inf: refused downstream as not finite
    except OverflowError:       # an integer beyond float range
        return math.inf


class ConsoleListener(ServerListener):
    """
    The SDK's ServerListener: client channels, parameters and playback.

    The callbacks not written here are ServerListener's no-ops: subscriptions (the SDK sends
    subscribed channels itself), parameter subscriptions (every change is published; the SDK
    filters by subscription) and the connection graph (not offered).
    """

    def __init__(self, console: 'Console'):
        """Serve ``console``."""
        self._c = console
        self._channels: Dict[Tuple[int, int], Tuple[str, str]] = {}

    # ---------------------------------------------------------- client publish
    def on_client_advertise(self, client, channel) -> None:
        """Accept a channel on a command topic in a supported encoding; refuse others."""
        c = self._c
        try:
            name = c.command_names.get(channel.topic)
            if name is None:
                c.complain(f'client channel {channel.topic!r}: unknown topic (publish '
                           f'{" or ".join(COMMAND_TOPICS.values())})')
            elif channel.encoding not in ENCODINGS:
                c.complain(f'client channel {channel.topic!r}: encoding {channel.encoding!r} '
                           f'not supported (use {" or ".join(ENCODINGS)})')
            elif (channel.schema_name or '') not in FLOAT64_SCHEMAS:
                c.complain(f'client channel {channel.topic!r}: schema {channel.schema_name!r}'
                           ' is not std_msgs/msg/Float64')
            else:
                self._channels[(client.id, channel.id)] = (name, channel.encoding)
                if c.node.config.lockstep:    # a controller: sample 0 need not wait for DDS
                    c.queue.post(c.start_lockstep)
        except Exception as exc:  # noqa: B902 - never raise into the SDK
            c.complain(f'client channel: {exc}')

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        """Forget a client channel."""
        self._channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        """Hand one client command to the executor thread (ROS command path)."""
        c = self._c
        entry = self._channels.get((client.id, client_channel_id))
        if entry is None:
            c.complain(f'message on client channel {client_channel_id}: not advertised, or '
                       'not a command channel: ignored')
            return
        name, encoding = entry
        try:
            if len(data) > MAX_COMMAND_BYTES:
                raise ValueError(f'{len(data)} bytes, more than {MAX_COMMAND_BYTES}')
            cdr = float64_serialized(json_command(data)) if encoding == 'json' else bytes(data)
        except ValueError as exc:
            reason = str(exc)
            c.queue.post(lambda: c.node.refuse_command(name, f'from Foxglove: {reason}'))
            return
        c.queue.post(lambda: c.node.command_message(name, cdr))

    # ---------------------------------------------------------- parameters
    def on_get_parameters(self, client, param_names, request_id=None):
        """Return the node's parameters (all when ``param_names`` is empty)."""
        return self._c.guard(lambda: self._c.params.get(list(param_names)), [])

    def on_set_parameters(self, client, parameters, request_id=None):
        """Set through the node's parameter API; return the values now in force."""
        return self._c.guard(lambda: self._c.params.set(list(parameters)), [])

    # ---------------------------------------------------------- playback
    def on_playback_control_request(self, request):
        """Play, pause or seek (lockstep); in wall-clock mode report that the rig is live."""
        return self._c.guard(lambda: self._c.playback.request(request), None)


class Console:
    """The live view plus the console's listener, services and playback on one server."""

    def __init__(self, node, config):
        """Start serving ``node`` as ``config`` asks and log where; LiveViewError if it cannot."""
        check_host(config.foxglove_host, config.foxglove_allow_remote)
        self.node = node
        warn = node.get_logger().warning
        self._log = RateLimitedLog(warn)
        self.command_names = {alias: name for name, topic in COMMAND_TOPICS.items()
                              for alias in (topic, '/' + topic, node.resolve_topic_name(topic))}
        self.queue = ExecutorQueue(node, warn)
        self.params = ParameterBridge(node, self.queue, self.status)
        self.playback = Playback(node, self.queue, self.status)
        self._bridge = SdkLogBridge(warn)
        self._bridge.install()
        self.view = None
        try:
            self.view = LiveView(
                sample_channels(node.resolve_topic_name), sample_rate_hz=config.sample_rate_hz,
                rate_hz=config.foxglove_rate_hz, host=config.foxglove_host,
                port=config.foxglove_port, name=node.get_fully_qualified_name(),
                server_options={
                    'capabilities': [Capability.ClientPublish, Capability.Parameters,
                                     Capability.Services, Capability.PlaybackControl],
                    'server_listener': ConsoleListener(self),
                    'supported_encodings': list(ENCODINGS),
                    'services': console_services(self), 'playback_time_range': TIME_RANGE},
                fault_channel=(node.resolve_topic_name(FAULTS_TOPIC), DIAGNOSTIC_ARRAY,
                               encode_fault_labels))
        except BaseException:
            self.close()
            raise
        server = self.view.server
        self.params.server = self.playback.server = server
        self._post_set = self.params.on_ros_change
        node.add_post_set_parameters_callback(self._post_set)
        node.get_logger().info(
            f'Foxglove console: ws://{config.foxglove_host}:{server.port} '
            f'({len(self.view.topics())} topics at {self.view.rate_hz:g} Hz, subprotocol '
            f'{SUBPROTOCOL}); no authentication: whoever reaches this address can command the '
            'valves, set parameters, reset and inject faults')

    def start_lockstep(self) -> None:
        """Publish lockstep sample 0 now if it is not out (a client will command the rig)."""
        if self.node.active:
            self.node.lockstep.start()

    def status(self, text: str, level: str = 'warning') -> None:
        """Send ``text`` to the clients as a status message (no-op before the server runs)."""
        if self.view is not None:
            levels = {'info': StatusLevel.Info, 'warning': StatusLevel.Warning,
                      'error': StatusLevel.Error}
            self.view.server.publish_status(text, levels[level], None)

    def complain(self, text: str) -> None:
        """Tell the clients (status) and the node's log (rate-limited) about a bad request."""
        self.status(text, 'warning')
        self._log(f'Foxglove console: {text}')

    def guard(self, fn, default):
        """Run a listener body; a failure becomes an error status and ``default``."""
        try:
            return fn()
        except Exception as exc:  # noqa: B902 - never raise into the SDK
            self.status(one_line(exc), 'error')
            self._log(f'Foxglove console: {exc}')
            return default

    def close(self) -> None:
        """Stop the server (the port is free afterwards), the queue and the log bridge."""
        if getattr(self, '_post_set', None) is not None:
            self.node.remove_post_set_parameters_callback(self._post_set)
            self._post_set = None
        self.playback.close()
        if not self.queue.closed:
            self.queue.close()
        if self.view is not None:
            self.view.close()
        self._bridge.uninstall()


def encode_fault_labels(labels, stamp_ns: int) -> bytes:
    """Return the CDR of the ground_truth/faults DiagnosticArray of ``labels``."""
    from hydro_rig_sim.interface.messages import fault_labels_message
    from rclpy.serialization import serialize_message

    return serialize_message(fault_labels_message(labels, stamp_ns))
