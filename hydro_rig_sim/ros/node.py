"""
``hydro_rig`` ROS 2 node: the rig emulator (RigEmulator) in real time (modules: ros/__init__.py).

Interface (relative names; see topics.py): subscribes prv/command, bdcv/command; publishes
sensors/*, ground_truth/*, /diagnostics (1 Hz), /clock (publish_clock or lockstep); services
reset and step (lockstep.py; lockstep parameters there).

Public API of HydroRigNode: its members without a leading underscore (what tests, the
console and the lockstep work use; each says what it is).  Hold ``lock`` to touch
``emulator`` while the tick thread runs.

Timing: the tick thread owns the loop (pacing.run_loop); the executor thread services
commands, reset and parameters, handing work over through ``lock``.  Tick k is the plant
at k*T, integrated from (k-1)T with the commands in force then; it is computed right after
tick k-1 was published and published at the absolute deadline t0 + k*T/real_time_factor
(CLOCK_MONOTONIC).  Stamps: node clock at start + k*T, or with publish_clock simulation
time k*T (also on /clock, before the samples).  A reset restores the initial state; time
continues.
"""

from __future__ import annotations

import threading
from typing import Callable, Dict, Optional, Tuple

from hydro_rig_sim import extras
from hydro_rig_sim.emulator import RigEmulator
from hydro_rig_sim.errors import HydroRigError, one_line, ScenarioError
from hydro_rig_sim.faults import read_faults
from hydro_rig_sim.interface.diagnostics import DiagnosticsSnapshot
from hydro_rig_sim.interface.topics import (CLOCK_TOPIC, FAULTS_TOPIC, msg_class, NODE_NAME,
                                            qos_profile, TOPICS, TOPICS_BY_NAME)
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ._impl import param_binding
from ._impl.commands import command_inputs
from ._impl.pacing import GcStats, LagStats
from ._impl.reporting import Reporter
from ._impl.ticker import Ticker
from .config import emulator_for, NodeConfig
from .lockstep import LockstepDriver, RELIABLE_COMMANDS


class HydroRigNode(Node):
    """The rig emulator node; ``start()`` runs the real-time tick thread, ``step(n)`` ticks."""

    def __init__(self, node_name: str = NODE_NAME, *, configure: bool = True, **kwargs):
        """Declare the parameters; with ``configure``, build the emulator and the interface."""
        kwargs.update(param_binding.NODE_KWARGS)
        try:
            super().__init__(node_name, **kwargs)
        except ValueError as exc:      # rclpy could not declare a given value (e.g. [])
            raise param_binding.node_init_error(exc, node_name, kwargs) from None
        try:
            self.lock = threading.RLock()
            #: Called (in the tick thread) with the exception if the tick loop dies.
            self.on_fatal: Optional[Callable[[BaseException], None]] = None
            self._ticker = self._gc = self._lockstep = self._console = None
            self._reporter: Optional[Reporter] = None
            self._live: Tuple[NodeConfig, Dict[str, object]] = (param_binding.declare(self), {})
            self._emu = None
            self.add_on_set_parameters_callback(self._on_set_parameters)
            if configure:
                self._build()
        except BaseException:
            self.destroy_node()
            raise

    # ------------------------------------------------------------ configuration
    def _build(self):
        """Create the emulator, the publishers, subscriptions, service and the ticker."""
        cfg = self._live[0]
        self._emu, self._scenario_name = emulator_for(cfg)
        self._emu.warm_up()     # compile now: 'ready' means ticking, not JIT in tick 1
        self._gc = GcStats()
        self._gc.install()
        # Publishers; (config, publishers) is swapped as one tuple (see _on_set_parameters).
        pubs = {spec.name: self._make_publisher(spec.name) for spec in TOPICS
                if spec.direction == 'pub' and spec.group in ('sensor', 'diagnostics')}
        if self._emu.faults:            # fault labels only when the scenario has faults
            pubs[FAULTS_TOPIC] = self._make_publisher(FAULTS_TOPIC)
        if cfg.publish_ground_truth:
            pubs = self._with_ground_truth(pubs)
        self._clock_pub = self._make_publisher(CLOCK_TOPIC) if cfg.sim_time else None
        self._live = (cfg, pubs)
        self._inputs = command_inputs(self._emu, lambda: self._live[0].rig.p_prv_max,
                                      self.get_logger().warning)
        self._ticker = Ticker(self, self._inputs)
        self._reporter = Reporter(self, self._ticker, self._inputs, self._gc)
        self._ticker.on_anchor = self._reporter.anchor
        self._lockstep = LockstepDriver(self, self._ticker)
        # Commands: best effort (matches reliable and best-effort publishers); reliable in
        # lockstep, so that no barrier message is dropped.
        self._subs = [
            self.create_subscription(
                Float64, cmd.topic, self._lockstep.wrap(cmd),
                RELIABLE_COMMANDS if cfg.lockstep else qos_profile(TOPICS_BY_NAME[cmd.topic].qos),
                qos_overriding_options=QoSOverridingOptions.with_default_policies(), raw=True)
            for cmd in self._inputs.values()]
        self._reset_srv = self.create_service(Trigger, 'reset', self._on_reset)
        if cfg.foxglove_port:   # last: a failure leaves nothing half-built
            extras.require('foxglove')
            from .console import Console
            self._console = Console(self, cfg)
            self._ticker.live_view = self._console.view
            # console jobs wait for the tick thread's slack
            self._console.queue.deferred = lambda: self._ticker.running
        clock = f'sim time x{cfg.real_time_factor:g}' if cfg.publish_clock else 'wall clock'
        if cfg.lockstep:
            waits = ', '.join(self._lockstep.barrier.topics) or 'step calls'   # deduplicated
            clock = f'lockstep (waits for {waits})'
        self.get_logger().info(
            f'rig emulator ready: {cfg.sample_rate_hz:g} Hz, {clock}, '
            f'scenario {self._scenario_name or "none"}, ground truth '
            f'{"on" if cfg.publish_ground_truth else "off"}, rmw {self._reporter.rmw}')

    def _teardown(self):
        """Undo ``_build`` (lifecycle cleanup): no emulator, no publishers, no ticker."""
        if self._emu is None:
            return
        self.stop()
        self._gc.uninstall()
        for pub in list(self._live[1].values()) + [self._clock_pub]:
            if pub is not None:
                self._destroy_publisher(pub)
        for sub in self._subs:
            self.destroy_subscription(sub)
        self.destroy_service(self._reset_srv)
        self._lockstep.destroy()
        self._close_console()       # the port is free for the next configure
        self._live, self._emu, self._clock_pub = (self._live[0], {}), None, None

    _destroy_publisher = Node.destroy_publisher     # lifecycle: its lifecycle publishers

    def _make_publisher(self, topic: str):
        spec = TOPICS_BY_NAME[topic]
        # Lockstep: no default QoS-event handlers on the publishers (one wait-set entity
        # each, waited on every tick); the subscriptions keep theirs.
        events = PublisherEventCallbacks(use_default_callbacks=not self._live[0].lockstep)
        return self.create_publisher(
            msg_class(spec.type), spec.name, qos_profile(spec.qos), event_callbacks=events,
            qos_overriding_options=QoSOverridingOptions.with_default_policies())

    def _with_ground_truth(self, pubs: Dict[str, object]) -> Dict[str, object]:
        """Return a new publisher map including every ground-truth publisher."""
        return {**pubs, **{spec.name: self._make_publisher(spec.name) for spec in TOPICS
                           if spec.group == 'ground_truth' and spec.name not in pubs}}

    # ------------------------------------------------------------- accessors
    @property
    def live(self) -> Tuple[NodeConfig, Dict[str, object]]:
        """Return (config, publishers by relative topic name), swapped as one tuple."""
        return self._live

    @property
    def config(self) -> NodeConfig:
        """Return the current NodeConfig (swapped atomically on each accepted live change)."""
        return self._live[0]

    @property
    def emulator(self) -> RigEmulator:
        """Return the RigEmulator (hold ``lock`` while the tick thread runs)."""
        return self._emu

    @property
    def period_ns(self) -> int:
        """Return the sample period [ns]."""
        return self._live[0].period_ns

    @property
    def tick_count(self) -> int:
        """Return the index k of the last published tick (never reset)."""
        return self._ticker.k

    @property
    def lag_stats(self) -> LagStats:
        """Return the publication lag statistics of the real-time loop."""
        return self._ticker.lag

    @property
    def last_sample(self):
        """Return the last published TickSample (None before the first)."""
        return self._ticker.last_sample

    @property
    def running(self) -> bool:
        """Tell whether the real-time tick thread runs."""
        return self._emu is not None and self._ticker is not None and self._ticker.running

    @property
    def tick_error(self) -> Optional[BaseException]:
        """Return the exception that ended the tick thread, or None."""
        return self._ticker.error if self._ticker is not None else None

    @property
    def publisher_topics(self) -> Tuple[str, ...]:
        """Return the relative names of the topics published now (besides /clock)."""
        return tuple(self._live[1])

    @property
    def command_counts(self) -> Dict[str, Dict[str, int]]:
        """Return {input: {'refused': n, 'clamped': n}} since start."""
        return {name: dict(cmd.counts) for name, cmd in self._inputs.items()}

    def command(self, name: str) -> float:
        """Return the command of input ``name`` in force from the next tick on."""
        pending = self._inputs[name].pending
        current = self._emu.prv_setpoint if name == 'prv' else self._emu.bdcv_command
        return current if pending is None else pending

    def apply_command(self, name: str, value: float) -> None:
        """Handle ``value`` for input ``name`` as a message on its topic (no barrier message)."""
        self._inputs[name](serialize_message(Float64(data=float(value))))

    def command_message(self, name: str, data: bytes) -> None:
        """
        Handle a serialized std_msgs/Float64 for input ``name`` as its subscription does.

        The same validation, clamping, counts and, in lockstep, the barrier (executor thread).
        """
        self._lockstep.wrap(self._inputs[name])(data)

    def refuse_command(self, name: str, reason: str) -> None:
        """Count a command for ``name`` that could not be read (e.g. bad JSON), as refused."""
        self._inputs[name].refuse(reason)

    @property
    def active(self) -> bool:
        """Tell whether the node may tick (configured; a lifecycle node: active)."""
        return self._emu is not None

    def inject_fault(self, spec) -> str:
        """
        Add one fault now and return the reply text.

        ``spec`` is a mapping in the scenario's fault schema, its ``start`` counted from now,
        validated as a scenario's faults are (ScenarioError naming the field at fault);
        labelled on ground_truth/faults like a scheduled fault.
        """
        if not isinstance(spec, dict):
            raise ScenarioError('inject_fault: a fault mapping (id, target, kind, start, ...) '
                                'is needed')
        fault = read_faults([spec], where='inject_fault')[0]
        config, pubs = self._live
        if FAULTS_TOPIC not in pubs:       # the publisher exists before a tick can label
            self._live = (config, {**pubs, FAULTS_TOPIC: self._make_publisher(FAULTS_TOPIC)})
        with self.lock:
            f = self._emu.inject_fault(fault)
        span = f'for {f.duration:g} s' if f.duration is not None else 'open-ended'
        message = (f'fault {f.id}: {f.kind} on {f.target} from t={f.start:.6f} s, {span}; '
                   'labelled on ground_truth/faults')
        self.get_logger().info(message)
        return message

    def clear_faults(self) -> str:
        """End every fault injected at run time now (scheduled faults stay); reply text."""
        with self.lock:
            ids = self._emu.clear_injected_faults()
            t = self._emu.t
        message = (f'ended {len(ids)} injected fault(s) at t={t:.6f} s: {", ".join(ids)}'
                   if ids else 'no injected fault to clear')
        self.get_logger().info(message)
        return message

    @property
    def lockstep(self) -> LockstepDriver:
        """Return the lockstep driver (barrier, step service, guard; see ros/lockstep.py)."""
        return self._lockstep

    def publisher(self, topic: str):
        """Return the publisher of a relative topic name (as in topics.py), or None."""
        if topic == CLOCK_TOPIC:
            return self._clock_pub
        return self._live[1].get(topic)

    def stamp_ns(self, k: int) -> int:
        """Return the stamp of tick k [ns]."""
        return self._ticker.stamp_ns(k)

    # --------------------------------------------------------------- run-time
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        config, pubs = self._live
        new, reason = param_binding.live_update(config, parameters)
        if new is None:
            return SetParametersResult(successful=False, reason=reason)
        if new is config:
            return SetParametersResult(successful=True)
        if self._emu is None:            # not configured yet (lifecycle): values only
            self._live = (new, pubs)
            return SetParametersResult(successful=True)
        if new.publish_ground_truth:     # publishers exist before any tick can use them
            pubs = self._with_ground_truth(pubs)
        with self.lock:
            try:
                if new.rig != config.rig:
                    self._emu.set_rig_parameters(new.rig)
                for sensor, sp in new.sensors.items():
                    if sp != config.sensors[sensor]:
                        self._emu.sensors.set_parameters(sensor, sp)
            except (HydroRigError, ArithmeticError, ValueError, TypeError) as exc:
                self._emu.set_rig_parameters(config.rig)
                for sensor, sp in config.sensors.items():
                    self._emu.sensors.set_parameters(sensor, sp)
                return SetParametersResult(successful=False, reason=one_line(exc))
            self._live = (new, pubs)
        if self._console is not None and new.foxglove_rate_hz != config.foxglove_rate_hz:
            self._console.view.set_rate(new.foxglove_rate_hz)
        return SetParametersResult(successful=True)

    def reset(self) -> str:
        """Restore the emulator's initial state and default commands (time continues)."""
        with self.lock:
            for cmd in self._inputs.values():
                cmd.pending = None
            self._emu.reset()
            self._ticker.diverged = None
            prv, bdcv = self._emu.prv_setpoint, self._emu.bdcv_command
        message = (f'reset to the initial state of scenario {self._scenario_name or "none"}; '
                   f'commands prv={prv:g} Pa, bdcv={bdcv:g}; effective from the next tick')
        self.get_logger().info(message)
        return message

    def _on_reset(self, request, response):
        response.success, response.message = True, self.reset()
        return response

    # ---------------------------------------------------------------- ticking
    def step(self, n: int = 1) -> None:
        """Run n ticks now, in the calling thread (only while the tick thread is not running)."""
        self._ticker.step(n)

    def start(self) -> None:
        """Start the real-time tick thread (idempotent); in lockstep, the lockstep driver."""
        if self.config.lockstep:
            self._lockstep.begin()
        else:
            self._ticker.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the tick thread and wait for it (at most ``timeout`` s); pause lockstep."""
        if self._emu is not None and self._lockstep is not None:
            self._lockstep.pause()
        if self.running:
            self._ticker.stop(timeout)
            if self._console is not None:      # what waited for the tick thread's kick
                self._console.queue.kick()

    def destroy_node(self):
        """Stop the tick thread, then destroy the node."""
        if self._ticker is not None:     # (a failed _build may stop early)
            self.stop()
        if self._gc is not None:
            self._gc.uninstall()
        self._close_console()
        return super().destroy_node()

    def _close_console(self) -> None:
        console, self._console = self._console, None
        if self._ticker is not None:
            self._ticker.live_view = None
        if console is not None:
            console.close()

    # ---------------------------------------------------------- housekeeping
    def housekeeping(self, now_ns: int):
        """Publish /diagnostics and the status line when due (tick thread or lockstep)."""
        if self._console is not None:
            self._console.queue.kick()      # console jobs run in the slack after a tick
        self._reporter.housekeeping(now_ns)

    def diagnostics_snapshot(self, now_ns: Optional[int] = None) -> DiagnosticsSnapshot:
        """Return the figures of the window since the last call (and start a new window)."""
        return self._reporter.snapshot(now_ns)

    def publish_diagnostics(self, now_ns: Optional[int] = None) -> None:
        """Publish one /diagnostics message for the window since the last one."""
        self._reporter.publish(now_ns)
