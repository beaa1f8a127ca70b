"""
RigHarness: the rig node in lockstep, in-process, and the user's nodes in one executor.

A test builds one (the ``hydro_rig`` fixture does), adds the nodes under test with
``add_node(node, wait_for=(...))`` and advances simulated time with ``step``/``run_for``.
The protocol is the node's over DDS (doc/lockstep.md): the first ``step`` (or ``start``)
waits until discovery is complete and publishes sample 0, the initial state at t = 0
(stamp 0, /clock 0); before each tick k+1 the executor runs the user's callbacks until every
waited-for command topic has delivered a message since sample k was published (the lockstep
barrier, hydro_rig_sim/lockstep_barrier.py; without waited-for topics: until no callback is ready).
So a purely reactive controller (it answers each sample) needs no start-up code; a message
it publishes before sample 0 is the command for tick 1.  ``trace()`` holds ticks 1, 2, ...
(stamps k*T); sample 0 is ``truth`` before the first tick.

Every wait has a wall-clock timeout (``timeout``, s) and raises :class:`HarnessTimeout`
naming what did not arrive (and a user node on another rclpy context or domain); an
exception in any callback propagates out of ``step`` (the executor re-raises it), so the
test fails.
"""

from __future__ import annotations

from pathlib import Path
import time
from typing import Any, Dict, Iterable, List, Optional

from hydro_rig_sim.constants import SENSOR_NAMES
from hydro_rig_sim.lockstep_barrier import check_wait_for
from hydro_rig_sim.model.state import CSV_COLUMNS, SAMPLED
from hydro_rig_sim.ros.config import spec
from hydro_rig_sim.ros.node import HydroRigNode, NODE_NAME
from hydro_rig_sim.rosbag.reading import AMBIENT_KEY
from hydro_rig_sim.testing.bag_capture import RunCapture
import numpy as np
from rclpy.executors import SingleThreadedExecutor, TimeoutException
from rclpy.parameter import Parameter
from std_msgs.msg import Empty

#: Default wall-clock limit of every wait [s].
DEFAULT_TIMEOUT = 10.0
#: Hidden topic (leading underscore) of the harness' drain sentinel (EventsExecutor).
SENTINEL_TOPIC = '_hydro_rig_harness_sentinel'
#: Slice of one executor wait while a condition is pending [s].
_WAIT_SLICE = 0.05


def _make_executor(context, kind: str):
    """Return the harness' executor: 'events' (rclpy's EventsExecutor) or 'single'."""
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:   # an rclpy without it: the classic executor
            kind = 'single'
        else:
            return EventsExecutor(context=context)
    if kind != 'single':
        raise ValueError(f"executor: 'events' or 'single' (got {kind!r})")
    return SingleThreadedExecutor(context=context)


class HarnessTimeout(AssertionError):
    """A wait of the harness ran out of wall-clock time (names what did not arrive)."""


def rig_parameter_values(scenario: Optional[str] = None, params: Optional[Dict] = None,
                         sensors: Optional[Dict] = None, seed: int = 0,
                         sample_rate_hz: float = 1000.0, ground_truth: bool = True,
                         node_params: Optional[Dict] = None) -> Dict[str, Any]:
    """
    Map the ``hydro_rig`` marker's arguments to the rig node's ROS parameters.

    ``params``: RigParameters names as ``hydro_rig params`` prints them (``plant.<name>``);
    ``sensors``: ``{sensor: {field: value}}`` (``sensors.<sensor>.<field>``);
    ``node_params``: any further node parameters by their full names.
    """
    values: Dict[str, Any] = {
        'seed': int(seed), 'sample_rate_hz': float(sample_rate_hz),
        'publish_ground_truth': bool(ground_truth), 'scenario': scenario or '',
        'lockstep': True}
    for name, value in (params or {}).items():
        values[f'plant.{name}'] = value
    for sensor, fields in (sensors or {}).items():
        if sensor not in SENSOR_NAMES:
            raise ValueError(
                f'sensors: unknown sensor {sensor!r} (known: {", ".join(SENSOR_NAMES)})')
        if not isinstance(fields, dict):
            raise ValueError(f'sensors.{sensor}: must be a dict {{field: value}}')
        for field, value in fields.items():
            values[f'sensors.{sensor}.{field}'] = value
    values.update(node_params or {})
    return values


def _as_parameter(name: str, value: Any) -> Parameter:
    """Return a live change as a Parameter; an int for a double parameter (`m=20`) as a double."""
    declared = spec(name)     # None: rclpy's own (use_sim_time, qos_overrides.*)
    if declared and type(declared.default) is float and type(value) is int:
        value = float(value)   # at start-up the node takes an int for a double itself
    return Parameter(name, value=value)


def _unmatched(rig, user_node) -> List[str]:
    """List ``user_node``'s topics of the ``rig`` node not matched yet (empty: discovered)."""
    rig_subs = {s.topic_name for s in rig.subscriptions}
    rig_pubs = {p.topic_name for p in rig.publishers}
    missing = []
    for pub in user_node.publishers:
        if pub.topic_name in rig_subs and pub.get_subscription_count() == 0:
            missing.append(f'publisher on {pub.topic_name} not matched')
    for sub in user_node.subscriptions:
        if sub.topic_name in rig_pubs and sub.get_publisher_count() == 0:
            missing.append(f'subscription on {sub.topic_name} not matched')
    return missing


class RigHarness:
    """The rig node in lockstep, paused at t = 0, and an executor for the user's nodes."""

    def __init__(self, context, scenario: Optional[str] = None, params: Optional[Dict] = None,
                 sensors: Optional[Dict] = None, seed: int = 0, sample_rate_hz: float = 1000.0,
                 namespace: str = '/', ground_truth: bool = True,
                 timeout: float = DEFAULT_TIMEOUT, node_params: Optional[Dict] = None,
                 executor: str = 'events'):
        """Create the rig node on ``context`` (a ``hydro_rig`` marker's arguments)."""
        if not timeout > 0:
            raise ValueError(f'timeout: must be > 0 s (got {timeout})')
        self.context = context
        self.timeout = float(timeout)
        overrides = rig_parameter_values(scenario, params, sensors, seed, sample_rate_hz,
                                         ground_truth, node_params)
        self.node = HydroRigNode(
            NODE_NAME, context=context, namespace=namespace, start_parameter_services=False,
            parameter_overrides=[Parameter(n, value=v) for n, v in overrides.items()])
        self._lockstep = self.node.lockstep     # the harness drives it: no tick thread
        self._capture = RunCapture(self.node)   # save_bag: the run as a rosbag2 bag
        self.executor = _make_executor(context, executor)
        self.executor.add_node(self.node)
        self._events = not isinstance(self.executor, SingleThreadedExecutor)
        self._drained = False
        self._sentinel = None
        self._user_nodes: List[Any] = []
        if self._events:   # a hidden topic: its message is delivered after the tick's samples
            self._sentinel = self.node.create_publisher(Empty, SENTINEL_TOPIC, 10)
            self.node.create_subscription(Empty, SENTINEL_TOPIC, self._on_sentinel, 10)
            self.spin_until(lambda: self._sentinel.get_subscription_count() > 0,
                            'the harness sentinel subscription to match')
        self._rows: List[tuple] = []
        self._truth: Optional[Dict[str, float]] = None
        self._closed = False

    # ------------------------------------------------------------------ nodes
    def add_node(self, node, wait_for: Iterable[str] = ()) -> None:
        """
        Spin ``node`` in the harness' executor; the rig waits for its ``wait_for`` topics.

        ``wait_for``: the command topics (``prv/command``, ``bdcv/command``, relative to the
        rig's namespace) that ``node`` publishes once per sample.  Returns once the node's
        publishers and subscriptions on rig topics are matched (discovery done).  Added after
        sample 0, the node's topics count from the next sample on.
        """
        topics = check_wait_for(wait_for)
        self.executor.add_node(node)
        self._user_nodes.append(node)
        self._lockstep.barrier.add(topics)
        self.spin_until(lambda: not _unmatched(self.node, node),
                        lambda: f'discovery of node {node.get_name()!r}: '
                        + '; '.join(_unmatched(self.node, node)))

    # ------------------------------------------------------------------- time
    @property
    def t(self) -> float:
        """Return the simulation time of the last published tick [s] (k*T, on across resets)."""
        return self.node.tick_count * self.node.period_ns * 1e-9

    def start(self) -> None:
        """
        Wait until discovery is complete, then publish sample 0 (``step`` does it first).

        Complete: every waited-for topic has a matched publisher and the rig's publishers
        have matched every subscription the graph shows on their topics, for the settle
        window (ros/lockstep.py ``Discovery``; the wait may take ``timeout`` plus that
        window).  Sample 0 is the initial state at t = 0, stamp 0, and /clock 0.  Idempotent.
        """
        if self._lockstep.started:
            return
        discovery = self._lockstep.discovery
        self.spin_until(discovery.settled,
                        lambda: f'discovery before sample 0: {discovery.waiting_for()}',
                        timeout=self.timeout + discovery.settle_s)
        self._lockstep.start()

    def step(self, n: int = 1) -> None:
        """
        Advance ``n`` ticks, each once the barrier holds; return after the answers to the last.

        The first call starts the run (:meth:`start`: discovery, sample 0).  Before tick k+1
        the executor runs the user's callbacks until every waited-for topic has delivered a
        message since sample k was published; after the last tick, until the answers to it
        have arrived (or, without waited-for topics, until no callback is ready).
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f'step: n must be a whole number >= 0 (got {n!r})')
        if n:
            self.start()
        for _ in range(int(n)):
            self._wait_barrier()
            if self._lockstep.tick()[1] is not None:
                state, contact = self._rig_state()
                self._truth = state.truth(contact=contact)
                stamp_ns = self.node.stamp_ns(self.node.tick_count)   # on across reset
                self._rows.append((stamp_ns,) + tuple(getattr(state, n) for n in SAMPLED))
        if n:
            self._wait_barrier()

    def _wait_barrier(self) -> None:
        barrier = self._lockstep.barrier
        if barrier.topics:
            self.spin_until(barrier.satisfied, lambda: self._barrier_text(barrier))
        else:
            self._drain()

    def run_for(self, seconds: float) -> None:
        """Advance by ``seconds`` of simulated time (rounded to whole ticks)."""
        if not (isinstance(seconds, (int, float)) and np.isfinite(seconds) and seconds >= 0):
            raise ValueError(f'run_for: seconds must be finite and >= 0 (got {seconds!r})')
        self.step(int(round(seconds * 1e9 / self.node.period_ns)))

    def _barrier_text(self, barrier) -> str:
        missing = ', '.join(barrier.missing())
        return (f'a message on {missing} since sample {self.node.tick_count} '
                f'(t={self.t:.6f} s) was published (lockstep barrier: the node given '
                f'wait_for answers every sample with one message on each topic)')

    def _context_hint(self) -> str:
        """Name the user nodes on another rclpy context than the harness, and the fix."""
        hints = []
        for node in self._user_nodes:
            if node.context is self.context:
                continue
            try:
                where = (f'domain {node.context.get_domain_id()}, the harness is on domain '
                         f'{self.context.get_domain_id()}')
            except Exception:  # noqa: B902 - a context already shut down has no domain
                where = 'not initialised or shut down'
            hints.append(f'node {node.get_name()!r} is on another rclpy context than the '
                         f'harness ({where}): create it with context=hydro_rig.context')
        return ''.join(f'; {h}' for h in hints)

    # -------------------------------------------------------------- executor
    def spin_until(self, condition, what, timeout: Optional[float] = None) -> None:
        """Spin the executor until ``condition()``; raise HarnessTimeout naming ``what``."""
        limit = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + limit
        while not condition():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                text = what() if callable(what) else what
                raise HarnessTimeout(f'hydro_rig: timed out after {limit:g} s waiting for '
                                     f'{text}{self._context_hint()}')
            # A constant timeout keeps the executor's generator of ready callbacks (a new
            # argument would rebuild it and wait again).
            self.executor.spin_once(timeout_sec=_WAIT_SLICE)

    def _on_sentinel(self, _msg) -> None:
        self._drained = True

    def _drain(self) -> None:
        """Run every callback that is ready now (exceptions propagate)."""
        executor = self.executor
        if self._events:   # events run in arrival order: the sentinel comes after them
            self._drained = False
            self._sentinel.publish(Empty())
            self.spin_until(lambda: self._drained, 'the executor to run the ready callbacks')
            return
        while True:
            try:
                handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=0.0)
            except TimeoutException:
                return
            handler()
            exc = handler.exception()
            if exc is not None:
                raise exc

    # ------------------------------------------------------------------ state
    def _rig_state(self):
        """Return the rig's current state and contact mode."""
        rig = self.node.emulator.rig
        return rig.state, int(rig.contact)

    @property
    def truth(self) -> Dict[str, float]:
        """Return the latest ground truth: x, v, p_a, p_b, p_prv [Pa gauge], q_a, q_b, contact."""
        if self._truth is None:
            state, contact = self._rig_state()
            return state.truth(contact=contact)
        return dict(self._truth)

    def trace(self) -> Dict[str, np.ndarray]:
        """
        Ground truth of every tick since start or reset, by the CSV's column names.

        ``t`` is each tick's stamp [s], k*T: like ``.t`` and the stamps it continues across
        ``reset()`` (the state restarts, time does not).
        """
        data = np.array(self._rows, dtype=np.float64).reshape(-1, len(CSV_COLUMNS))
        out = {name: data[:, i].copy() for i, name in enumerate(CSV_COLUMNS)}
        out['t'] = np.array([row[0] for row in self._rows], dtype=np.int64) * 1e-9
        return out

    # --------------------------------------------------------------- commands
    def command(self, prv: Optional[float] = None, bdcv: Optional[float] = None) -> None:
        """Set a command as if published on ``prv/command`` / ``bdcv/command`` (next tick)."""
        for name, value in (('prv', prv), ('bdcv', bdcv)):
            if value is not None:
                self._capture.command(name, float(value))
                self.node.apply_command(name, float(value))   # as the topic callback

    def reset(self) -> None:
        """Back to the initial state (as the ``reset`` service); trace and bag restart."""
        self.node.reset()
        self._capture.clear()
        self._rows = []
        self._truth = None

    def set_parameters(self, **values) -> None:
        """
        Set rig parameters at run time: plant names (``tau_prv=0.03``) or node names.

        Sensor fields as ``sensors__p_a__bias=1e3`` (``__`` stands for ``.``).  A refused
        value raises ValueError with the node's reason.
        """
        known = set(self.node.list_parameters([], 0).names)
        params = []
        for key, value in values.items():
            name = key.replace('__', '.')
            if name not in known and f'plant.{name}' in known:
                name = f'plant.{name}'
            if name not in known:
                raise ValueError(f'set_parameters: unknown rig parameter {key!r}')
            params.append(_as_parameter(name, value))
        for param, result in zip(params, self.node.set_parameters(params)):
            if not result.successful:
                raise ValueError(f'set_parameters: {param.name}: {result.reason}')
        self._capture.attach()   # e.g. ground-truth publishers created by the change

    def save_bag(self, path) -> Path:
        """
        Write the run since start or the last reset as a new rosbag2 (v9, MCAP) bag ``path``.

        Every message of the rig's topics, logged at its tick's simulation time, and every
        command the rig received on ``prv/command`` / ``bdcv/command`` (``command()`` values
        included), logged at the time of the last published tick.  Returns ``path``.
        """
        cfg = self.node.config
        return self._capture.save(path, {
            'hydro_rig_sim.scenario': cfg.scenario, 'hydro_rig_sim.seed': str(cfg.seed),
            'hydro_rig_sim.sample_rate_hz': repr(cfg.sample_rate_hz),
            AMBIENT_KEY: repr(float(cfg.ambient_pressure)),
            'hydro_rig_sim.namespace': self.node.get_namespace()})

    # ---------------------------------------------------------------- cleanup
    def close(self) -> None:
        """Remove and destroy every node, shut the executor down (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for node in self._user_nodes:
            self.executor.remove_node(node)
        self.executor.remove_node(self.node)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
