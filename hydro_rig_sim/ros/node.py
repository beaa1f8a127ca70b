"""``hydro_rig`` ROS 2 node: the rig emulator (RigEmulator) in real time.

Interface (all names relative to the node namespace, see topics.py):
  subscribes  prv/command, bdcv/command            std_msgs/Float64, best effort
  publishes   sensors/*, ground_truth/*            one sample per tick, reliable keep-last 10
              /diagnostics (1 Hz), /clock (publish_clock only)
  service     reset                                std_srvs/Trigger
Parameters: params.py (config/rig.yaml lists them all).

Timing
------
A dedicated tick thread owns the emulator's tick loop; the executor (any, in
another thread) only services command subscriptions, the reset service and
parameter requests, which hand their work to the tick thread through a lock.

Tick k represents the plant at instant k*T (T = 1/sample_rate_hz) and
integrates (k-1)T -> kT with the commands in force at (k-1)T (a command takes
effect at the next tick after it arrives).  The loop computes tick k right
after it published tick k-1, then waits for the absolute deadline
``t0 + k*T/real_time_factor`` on CLOCK_MONOTONIC (sleep until shortly before it,
then a short spin) and publishes the already-built messages: the lag between a
sample's instant and its publication is only the wake-up jitter plus the
publish calls.  Deadlines never accumulate sleeps; when the loop is behind it
runs the missed ticks at once (catch-up) and counts a tick as *missed* when its
publication ended more than one period after its instant.

Stamps: without publish_clock, the node clock (ROS time) read at start + k*T,
exactly periodic; with publish_clock, simulation time k*T (0 at start), also
published on /clock before the tick's samples.  A reset restores the
emulator's initial state but time (stamps, /clock) continues.
"""
from __future__ import annotations

import ctypes
import gc
import math
import os
import sys
import threading
import time
from typing import Any, Dict, List, Optional, Tuple

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos_overriding_options import QoSOverridingOptions
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from hydro_rig_sim.emulator import RigEmulator
from hydro_rig_sim.errors import HydroRigError, ModelDivergedError, ParameterError
from hydro_rig_sim.model import Contact
from hydro_rig_sim.scenarios import load_scenario
from hydro_rig_sim.sensors import SensorParameters

from . import params as P
from .messages import clock_serialized, tick_messages, tick_messages_serialized
from .topics import (CLOCK_TOPIC, COMMAND_TOPICS, DIAGNOSTICS_TOPIC, SENSOR_NAMES, TOPICS,
                     TOPICS_BY_NAME, msg_class, qos_profile)

NODE_NAME = "hydro_rig"
_NS = 1_000_000_000

#: Wake this long before a deadline and spin the rest (sleep overshoot is ~40 us
#: median on a typical VM; the spin costs ~5 % CPU at 1 kHz).
SPIN_NS = 80_000
#: Longest single sleep, so stop() is honoured promptly at low rates.
MAX_SLEEP_NS = 50_000_000
#: GIL switch interval while the tick thread runs (default 5 ms would let an
#: executor callback delay a tick by up to 5 ms).
SWITCH_INTERVAL_S = 1e-4
#: Histogram of publication lags: 5 us bins up to 100 ms (+ overflow bin).
LAG_BIN_NS = 5_000
LAG_BINS = 20_000
DIAGNOSTICS_PERIOD_NS = _NS
COMMAND_LOG_PERIOD_NS = _NS


class LagStats:
    """Publication lag (publish end - sample instant) per tick, in ns."""

    def __init__(self):
        self.hist = [0] * (LAG_BINS + 1)
        self.count = 0
        self.max_ns = 0
        self.missed = 0
        self.window: List[int] = []
        self.window_missed = 0

    def add(self, lag_ns: int, missed: bool):
        self.hist[min(max(lag_ns, 0) // LAG_BIN_NS, LAG_BINS)] += 1
        self.count += 1
        if lag_ns > self.max_ns:
            self.max_ns = lag_ns
        self.window.append(lag_ns)
        if missed:
            self.missed += 1
            self.window_missed += 1

    def quantile_ns(self, q: float) -> float:
        """Quantile over the whole run from the histogram (upper bin edge)."""
        if not self.count:
            return math.nan
        target = q * self.count
        acc = 0
        for i, n in enumerate(self.hist):
            acc += n
            if acc >= target and n:
                return min((i + 1) * LAG_BIN_NS, self.max_ns)
        return float(self.max_ns)

    def take_window(self) -> Tuple[List[int], int]:
        window, missed = sorted(self.window), self.window_missed
        self.window, self.window_missed = [], 0
        return window, missed


def _quantile(sorted_values: List[int], q: float) -> float:
    if not sorted_values:
        return math.nan
    return float(sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))])


def _set_timer_slack_ns(ns: int) -> None:
    """Tighter sleep wake-ups for the calling thread (Linux prctl); best effort."""
    try:
        ctypes.CDLL(None).prctl(29, int(ns), 0, 0, 0)  # PR_SET_TIMERSLACK
    except (OSError, AttributeError):
        pass


class HydroRigNode(Node):
    """The rig emulator node.  ``start()`` runs the real-time tick thread;
    without it, ``step(n)`` runs ticks synchronously (tests, manual stepping)."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        try:
            self._configure()
        except BaseException:
            self.destroy_node()
            raise

    # ------------------------------------------------------------ configuration
    def _configure(self):
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._thread_error: Optional[BaseException] = None
        #: Called (from the tick thread) if the tick loop dies; main() shuts rclpy down.
        self.on_fatal = None
        self._declare_parameters()
        cfg = self._cfg
        self._period_ns = P.period_ns(cfg["sample_rate_hz"])
        if not cfg["publish_clock"] and cfg["real_time_factor"] != 1.0:
            raise ParameterError(
                f"real_time_factor: must be 1.0 unless publish_clock is true "
                f"(got {cfg['real_time_factor']:g})")
        scenario = None
        if cfg["scenario"]:
            try:
                scenario = load_scenario(cfg["scenario"])
            except HydroRigError as exc:
                raise ParameterError(f"scenario: {_one_line(exc)}") from None
        if cfg["prv.initial_setpoint"] > self._rig_params.p_prv_max:
            raise ParameterError(
                f"prv.initial_setpoint: must be within [0, plant.p_prv_max="
                f"{self._rig_params.p_prv_max:g}] Pa (got {cfg['prv.initial_setpoint']:g})")
        try:
            self._emu = RigEmulator(
                self._rig_params, dict(self._sensor_params), sample_rate_hz=cfg["sample_rate_hz"],
                seed=cfg["seed"], scenario=scenario,
                initial_prv_setpoint=cfg["prv.initial_setpoint"],
                initial_bdcv_command=cfg["bdcv.initial_command"])
        except (HydroRigError, ValueError) as exc:
            raise ParameterError(_one_line(exc)) from None
        self._scenario_name = scenario.name if scenario else ""
        self._ambient = cfg["ambient_pressure"]
        self._ground_truth = cfg["publish_ground_truth"]
        self._status_period_ns = int(cfg["status_period"] * _NS)
        self._publish_clock = cfg["publish_clock"]
        self._rtf = cfg["real_time_factor"]
        self._rt_priority = cfg["realtime_priority"]
        self._scheduling = "normal"
        self._rmw = rclpy.get_rmw_implementation_identifier()

        # Time: tick counter k (never reset), stamps = base + k*T.
        self._k = 0
        self._stamp_base_ns = 0 if self._publish_clock else self.get_clock().now().nanoseconds
        self._lag = LagStats()
        self._last_sample = None
        self._diverged: Optional[str] = None
        self._command_log: Dict[str, Tuple[int, int]] = {}   # input -> (last log ns, suppressed)
        self._diag_last = (time.monotonic_ns(), 0)
        self._status_last_ns = time.monotonic_ns()
        self._rtf_achieved = math.nan

        # Publishers (reliable keep-last 10, overridable with qos_overrides.<topic>.publisher.*).
        self._pubs: Dict[str, Any] = {}
        for spec in TOPICS:
            if spec.direction != "pub" or spec.group not in ("sensor", "diagnostics"):
                continue
            self._make_publisher(spec.name)
        if self._ground_truth:
            self._make_ground_truth_publishers()
        self._clock_pub = self._make_publisher(CLOCK_TOPIC) if self._publish_clock else None
        self._diag_pub = self._pubs[DIAGNOSTICS_TOPIC]
        self._fast_cdr = _cdr_matches_rmw()

        # Commands (best effort: matches reliable and best-effort publishers).
        self._subs = [
            self.create_subscription(
                Float64, COMMAND_TOPICS[name], self._command_callback(name),
                qos_profile(TOPICS_BY_NAME[COMMAND_TOPICS[name]].qos),
                qos_overriding_options=QoSOverridingOptions.with_default_policies())
            for name in ("prv", "bdcv")]
        self._reset_srv = self.create_service(Trigger, "reset", self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        clock = f"sim time x{self._rtf:g}" if self._publish_clock else "wall clock"
        self.get_logger().info(
            f"rig emulator ready: {cfg['sample_rate_hz']:g} Hz, {clock}, "
            f"scenario {self._scenario_name or 'none'}, ground truth "
            f"{'on' if self._ground_truth else 'off'}, rmw {self._rmw}")

    def _make_publisher(self, topic: str):
        spec = TOPICS_BY_NAME[topic]
        pub = self.create_publisher(
            msg_class(spec.type), spec.name, qos_profile(spec.qos),
            qos_overriding_options=QoSOverridingOptions.with_default_policies())
        self._pubs[topic] = pub
        return pub

    def _make_ground_truth_publishers(self):
        for spec in TOPICS:
            if spec.group == "ground_truth" and spec.name not in self._pubs:
                self._make_publisher(spec.name)

    def _declare_parameters(self):
        specs = P.parameter_specs()
        self._specs = {s.name: s for s in specs}
        self._coerce_integer_overrides()
        self._check_unknown_overrides()
        for spec in specs:
            try:
                self.declare_parameter(spec.name, spec.default, P.descriptor(spec))
            except InvalidParameterTypeException:
                raise ParameterError(
                    f"{spec.name}: must be of type {spec.type_name} "
                    f"({_override_repr(self, spec.name)} given)") from None
            except (InvalidParameterValueException, ParameterException) as exc:
                raise ParameterError(self._explain_refusal(spec, exc)) from None
        cfg = {s.name: self.get_parameter(s.name).value for s in specs}
        for spec in specs:
            reason = P.check_range(spec, cfg[spec.name])
            if reason:
                raise ParameterError(reason)
        self._rig_params = P.rig_parameters(
            {s.name: cfg[s.name] for s in specs if s.group == "plant"})
        self._sensor_params: Dict[str, SensorParameters] = {}
        for sensor in SENSOR_NAMES:
            fields = {s.field: cfg[s.name] for s in specs if s.sensor == sensor}
            self._sensor_params[sensor] = P.sensor_parameters(sensor, fields)
        self._cfg = cfg

    def _coerce_integer_overrides(self):
        """`-p plant.m:=20` (YAML integer) for a double parameter: accept as 20.0."""
        overrides = getattr(self, "_parameter_overrides", None)
        if not isinstance(overrides, dict):
            return
        for name, spec in self._specs.items():
            given = overrides.get(name)
            if (given is not None and isinstance(spec.default, float)
                    and given.type_ == Parameter.Type.INTEGER):
                overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(given.value))

    def _check_unknown_overrides(self):
        """A misspelt plant./sensors./prv./bdcv. parameter is an error, not silently ignored."""
        overrides = getattr(self, "_parameter_overrides", None)
        if not isinstance(overrides, dict):
            return
        prefixes = (P.PLANT_PREFIX, P.SENSOR_PREFIX, "prv.", "bdcv.")
        for name in sorted(overrides):
            if name.startswith(prefixes) and name not in self._specs:
                group = name.split(".")[0] + "."
                known = sorted(n[len(group):] for n in self._specs if n.startswith(group))
                raise ParameterError(
                    f"{name}: unknown parameter (known {group}*: {', '.join(known)})")

    def _explain_refusal(self, spec: P.ParamSpec, exc: Exception) -> str:
        value = self._parameter_overrides.get(spec.name)
        value = value.value if value is not None else spec.default
        if spec.group == "plant":
            try:
                P.rig_parameters({spec.name: value})
            except ParameterError as core:
                return str(core)
        elif spec.group == "sensor":
            try:
                P.sensor_parameters(spec.sensor, {spec.field: value})
            except ParameterError as core:
                return str(core)
        reason = P.check_range(spec, value)
        return reason or f"{spec.name}: {_one_line(exc)}"

    # --------------------------------------------------------------- run-time
    def _on_set_parameters(self, parameters: List[Parameter]) -> SetParametersResult:
        plant: Dict[str, Any] = {}
        sensors: Dict[str, Dict[str, Any]] = {}
        node: Dict[str, Any] = {}
        for param in parameters:
            spec = self._specs.get(param.name)
            if spec is None:
                continue  # use_sim_time, qos_overrides.* (read-only): rclpy's business
            if spec.read_only:   # rclpy refuses these before calling us; belt and braces
                return SetParametersResult(
                    successful=False, reason=f"{spec.name}: read-only at run time")
            reason = P.check_range(spec, param.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            if spec.group == "plant":
                plant[spec.field] = param.value
            elif spec.group == "sensor":
                sensors.setdefault(spec.sensor, {})[spec.field] = param.value
            else:
                node[spec.name] = param.value
        try:
            new_rig = P.rig_parameters(plant, base=self._rig_params) if plant else None
            new_sensors = {s: P.sensor_parameters(s, f, base=self._sensor_params[s])
                           for s, f in sensors.items()}
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self._lock:
            try:
                if new_rig is not None:
                    self._emu.set_rig_parameters(new_rig)
                for sensor, sp in new_sensors.items():
                    self._emu.sensors.set_parameters(sensor, sp)
            except (HydroRigError, ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=_one_line(exc))
            if new_rig is not None:
                self._rig_params = new_rig
            self._sensor_params.update(new_sensors)
            if "ambient_pressure" in node:
                self._ambient = float(node["ambient_pressure"])
            if "publish_ground_truth" in node:
                self._ground_truth = bool(node["publish_ground_truth"])
                if self._ground_truth:
                    self._make_ground_truth_publishers()
            if "status_period" in node:
                self._status_period_ns = int(node["status_period"] * _NS)
        return SetParametersResult(successful=True)

    def _command_callback(self, name: str):
        command = self._emu.command_prv if name == "prv" else self._emu.command_bdcv
        topic = COMMAND_TOPICS[name]

        def callback(msg: Float64):
            with self._lock:
                reason = command(msg.data)
            if reason:
                self._log_command_reason(name, f"{topic}: {reason}")
        return callback

    def _log_command_reason(self, name: str, text: str):
        """At most one log line per input per second (a flood of NaNs stays readable)."""
        now = time.monotonic_ns()
        last, suppressed = self._command_log.get(name, (None, 0))
        if last is None or now - last >= COMMAND_LOG_PERIOD_NS:
            more = f" ({suppressed} more since the last report)" if suppressed else ""
            self.get_logger().warning(text + more)
            self._command_log[name] = (now, 0)
        else:
            self._command_log[name] = (last, suppressed + 1)

    def _on_reset(self, request, response):
        with self._lock:
            self._emu.reset()
            self._diverged = None
            prv, bdcv = self._emu.prv_setpoint, self._emu.bdcv_command
        response.success = True
        response.message = (
            f"reset to the initial state of scenario {self._scenario_name or 'none'}; "
            f"commands prv={prv:g} Pa, bdcv={bdcv:g}; effective from the next tick")
        self.get_logger().info(response.message)
        return response

    # ---------------------------------------------------------------- ticking
    @property
    def period_ns(self) -> int:
        return self._period_ns

    @property
    def tick_count(self) -> int:
        """Ticks published since start."""
        return self._k

    @property
    def emulator(self) -> RigEmulator:
        return self._emu

    @property
    def lag_stats(self) -> LagStats:
        return self._lag

    def stamp_ns(self, k: int) -> int:
        return self._stamp_base_ns + k * self._period_ns

    def _compute(self, k: int):
        """Tick k: advance the emulator one period and build its messages."""
        with self._lock:
            sample = None
            if self._diverged is None:
                try:
                    sample = self._emu.tick()
                except ModelDivergedError as exc:
                    self._diverged = _one_line(exc)
                    self.get_logger().error(
                        f"{self._diverged}; no samples until the reset service is called")
        return self._encode(k, sample)

    def _encode(self, k: int, sample):
        stamp = self.stamp_ns(k)
        ambient, ground_truth = self._ambient, self._ground_truth
        if sample is None:
            messages = []
        elif self._fast_cdr:
            messages = tick_messages_serialized(sample, stamp, ambient, ground_truth)
        else:
            messages = tick_messages(sample, stamp, ambient, ground_truth)
        return k, stamp, sample, [(self._pubs[t], m) for t, m in messages]

    def _publish(self, pending):
        k, stamp, sample, messages = pending
        if self._clock_pub is not None:
            if self._fast_cdr:
                self._clock_pub.publish(clock_serialized(stamp))
            else:
                sec, nanosec = divmod(stamp, _NS)
                self._clock_pub.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))
        for pub, msg in messages:
            pub.publish(msg)
        self._k = k
        if sample is not None:
            self._last_sample = sample

    def step(self, n: int = 1) -> None:
        """Run n ticks now, in the calling thread (only while the tick thread is not running)."""
        if self._thread is not None:
            raise RuntimeError("step() while the real-time loop runs")
        for _ in range(n):
            self._publish(self._compute(self._k + 1))
            self._housekeeping(time.monotonic_ns())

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
        self._thread = threading.Thread(target=self._run, name="hydro_rig_tick", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)

    def destroy_node(self):
        self.stop()
        return super().destroy_node()

    def _run(self):
        _set_timer_slack_ns(1)
        stop = self._stop
        monotonic_ns = time.monotonic_ns
        period = self._period_ns
        paced = not (self._publish_clock and self._rtf == 0.0)
        scale = 1.0 if not self._publish_clock else (self._rtf or 1.0)
        try:
            if paced and self._rt_priority > 0:
                self._set_realtime_priority(self._rt_priority)
            k0 = self._k
            pending = self._compute(k0 + 1)
            # Anchor the deadlines (and the wall-clock stamps) only now, after the first
            # tick's one-off costs; the first tick is re-stamped.
            t0 = monotonic_ns()
            if not self._publish_clock:
                # Stamps are node clock at start + k*T.
                self._stamp_base_ns = self.get_clock().now().nanoseconds - k0 * period
                pending = self._encode(k0 + 1, pending[2])
            self._diag_last = (t0, k0)
            self._status_last_ns = t0
            if self._clock_pub is not None:   # sim time at start (0 on a fresh node)
                self._clock_pub.publish(Clock(clock=_time(self.stamp_ns(k0))))
            while not stop.is_set():
                k = pending[0]
                if scale == 1.0:
                    deadline = t0 + (k - k0) * period
                else:
                    deadline = t0 + int((k - k0) * period / scale)
                if paced:
                    while True:
                        remaining = deadline - monotonic_ns()
                        if remaining <= SPIN_NS:
                            break
                        time.sleep(min(remaining - SPIN_NS, MAX_SLEEP_NS) * 1e-9)
                        if stop.is_set():
                            return
                    while monotonic_ns() < deadline:
                        pass
                self._publish(pending)
                now = monotonic_ns()
                if paced:
                    lag = now - deadline
                    self._lag.add(lag, lag > period / scale)
                self._housekeeping(now)
                pending = self._compute(k + 1)
        except BaseException as exc:  # noqa: B902 - the thread must not die silently
            if self.context.ok() and not stop.is_set():
                self._thread_error = exc
                self.get_logger().error(f"tick thread stopped: {_one_line(exc)}")
                if self.on_fatal is not None:
                    self.on_fatal(exc)

    def _set_realtime_priority(self, priority: int) -> None:
        """SCHED_FIFO for the tick thread only (Linux; needs CAP_SYS_NICE or an rtprio limit)."""
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (OSError, AttributeError) as exc:
            self.get_logger().warning(
                f"realtime_priority {priority}: SCHED_FIFO not permitted "
                f"({getattr(exc, 'strerror', None) or exc}); the tick thread runs with normal "
                f"scheduling (grant it with an rtprio limit, see limits.conf(5))")
            return
        self._scheduling = f"SCHED_FIFO {priority}"
        self.get_logger().info(f"tick thread: {self._scheduling}")

    # ---------------------------------------------------------- housekeeping
    def _housekeeping(self, now_ns: int):
        if now_ns - self._diag_last[0] >= DIAGNOSTICS_PERIOD_NS:
            self.publish_diagnostics(now_ns)
        period = self._status_period_ns
        if period > 0 and now_ns - self._status_last_ns >= period:
            # Fixed schedule (no drift); re-anchor after a stall or a period change.
            self._status_last_ns += period
            if now_ns - self._status_last_ns >= period:
                self._status_last_ns = now_ns
            self.get_logger().info(self.status_line())

    def status_line(self) -> str:
        s = self._last_sample
        sim_t = self._k * self._period_ns / _NS
        rtf = self._rtf_achieved
        if s is None:
            return f"t={sim_t:.3f} s  (no sample)  rtf={rtf:.2f}"
        tr = s.truth
        return (f"t={sim_t:8.3f} s  x={tr['x'] * 1e3:7.2f} mm  P_A={tr['p_a'] / 1e5:7.2f} bar  "
                f"P_B={tr['p_b'] / 1e5:7.2f} bar  contact={Contact(tr['contact']).name}  "
                f"rtf={rtf:.2f}")

    def diagnostics_status(self, now_ns: Optional[int] = None) -> DiagnosticStatus:
        """Build the DiagnosticStatus for the window since the last call."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        last_ns, last_k = self._diag_last
        self._diag_last = (now_ns, self._k)
        elapsed = now_ns - last_ns
        if elapsed > 0:
            self._rtf_achieved = (self._k - last_k) * self._period_ns / elapsed
        window, window_missed = self._lag.take_window()
        with self._lock:
            emu = self._emu
            sim_t = emu.t
            ages = {}
            for name in ("prv", "bdcv"):
                t_cmd = emu.last_command_time_s.get(name)
                ages[name] = "never" if t_cmd is None else f"{max(sim_t - t_cmd, 0.0):.3f}"
            prv, bdcv = emu.prv_setpoint, emu.bdcv_command
            sources = emu.command_sources
            diverged = self._diverged
        s = self._last_sample
        contact = Contact(s.truth["contact"]).name if s is not None else "unknown"
        target = self._rtf if self._publish_clock else 1.0
        level, message = DiagnosticStatus.OK, "running"
        if diverged:
            level, message = DiagnosticStatus.ERROR, f"model diverged: {diverged}"
        elif window_missed:
            level, message = DiagnosticStatus.WARN, f"{window_missed} ticks missed in the last window"
        elif target > 0 and self._rtf_achieved < 0.95 * target:
            level, message = DiagnosticStatus.WARN, "behind real time"
        us = 1e-3
        values = {
            "real_time_factor": f"{self._rtf_achieved:.4f}",
            "real_time_factor_target": "max" if target == 0 else f"{target:g}",
            "sim_time_s": f"{self._k * self._period_ns / _NS:.6f}",
            "emulator_time_s": f"{sim_t:.6f}",
            "ticks": str(self._k),
            "ticks_missed": str(self._lag.missed),
            "ticks_missed_window": str(window_missed),
            "lag_median_us_window": f"{_quantile(window, 0.5) * us:.1f}",
            "lag_p99_us_window": f"{_quantile(window, 0.99) * us:.1f}",
            "lag_max_us_window": f"{(window[-1] if window else math.nan) * us:.1f}",
            "lag_median_us_total": f"{self._lag.quantile_ns(0.5) * us:.1f}",
            "lag_p99_us_total": f"{self._lag.quantile_ns(0.99) * us:.1f}",
            "lag_max_us_total": f"{self._lag.max_ns * us:.1f}",
            "lag_samples_total": str(self._lag.count),
            "contact": contact,
            "prv_command_age_s": ages["prv"],
            "bdcv_command_age_s": ages["bdcv"],
            "prv_setpoint_pa": f"{prv:.1f}",
            "bdcv_command": f"{bdcv:.4f}",
            "prv_source": sources["prv"],
            "bdcv_source": sources["bdcv"],
            "scenario": self._scenario_name or "none",
            "sample_rate_hz": f"{_NS / self._period_ns:g}",
            "clock": "sim (/clock)" if self._publish_clock else "wall",
            "rmw": self._rmw,
            "tick_thread_scheduling": self._scheduling,
            "publish_encoding": "preserialized CDR" if self._fast_cdr else "message objects",
        }
        return DiagnosticStatus(
            level=level, name=f"{self.get_fully_qualified_name()}: emulator", message=message,
            hardware_id="hydro_rig_sim", values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def publish_diagnostics(self, now_ns: Optional[int] = None) -> None:
        status = self.diagnostics_status(now_ns)
        sec, nanosec = divmod(self.stamp_ns(self._k), _NS)
        array = DiagnosticArray(status=[status])
        array.header.stamp = Time(sec=sec, nanosec=nanosec)
        self._diag_pub.publish(array)


def _cdr_matches_rmw() -> bool:
    """True if messages.tick_messages_serialized gives what this RMW's serializer gives.

    Checked once at start-up on a probe sample (same encapsulation, same length,
    deserializes to the same messages); otherwise the node publishes message objects.
    """
    from types import SimpleNamespace

    from rclpy.serialization import deserialize_message, serialize_message
    values = {"p_a": 1.5e6, "p_b": -2.5e4, "p_prv": 1.1e6, "q_a": 1.25e-4, "q_b": -3.5e-5,
              "x": 0.125, "v": -0.25, "force": 1234.5, "contact": 0}
    probe = SimpleNamespace(index=7, stamp_ns=7_000_000, truth=values,
                            sensors={n: values[n] for n in SENSOR_NAMES},
                            variances={n: 4.0 for n in SENSOR_NAMES})
    stamp = 1_234_567_890_123_456_789
    try:
        for (topic, msg), (_, data) in zip(tick_messages(probe, stamp, 101325.0, True),
                                           tick_messages_serialized(probe, stamp, 101325.0, True)):
            ref = serialize_message(msg)
            back = deserialize_message(data, type(msg))
            if ref[:4] != data[:4] or len(ref) != len(data) or back != msg:
                return False
        clock = Clock(clock=Time(sec=stamp // _NS, nanosec=stamp % _NS))
        return serialize_message(clock) == clock_serialized(stamp)
    except Exception:  # noqa: B902 - any failure: use the generic path
        return False


def _time(stamp_ns: int) -> Time:
    sec, nanosec = divmod(stamp_ns, _NS)
    return Time(sec=sec, nanosec=nanosec)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _override_repr(node: Node, name: str) -> str:
    given = getattr(node, "_parameter_overrides", {}).get(name)
    if given is None:
        return "a wrong type"
    return f"{given.type_.name.lower()} {given.value!r}"


def _fail(exc: BaseException, code: int = 2) -> int:
    """One-line error on stderr (no traceback), exit code."""
    text = _one_line(exc)
    if type(exc).__name__ == "UnknownROSArgsError":
        text = f"unknown ROS arguments {text}"
    print(f"hydro_rig_node: error: {text}", file=sys.stderr)
    return code


def main(args=None) -> int:
    """``hydro_rig_node [--ros-args ...]``: run the rig until Ctrl-C / SIGTERM."""
    try:
        rclpy.init(args=args)
    except Exception as exc:  # malformed --ros-args
        return _fail(exc)
    node = None
    try:
        node = HydroRigNode()
        node.on_fatal = lambda exc: rclpy.try_shutdown()
        node.start()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as exc:   # bad parameter at start-up
        return _fail(exc)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if node is not None and node._thread_error is not None:   # the tick loop died
        return _fail(node._thread_error, 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
