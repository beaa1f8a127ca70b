"""
RigEmulator: one tick = commands -> valves -> plant -> sensors.

The ROS-free tick shared by the node and every offline output (hydro_rig_sim.run), so all
produce the same samples for the same seed and parameters. Tick k advances the
model from (k-1)T to kT with the commands in force at the start of the tick
(a command takes effect at the next tick after it arrives).

The command rule is here once: a command from a topic that is not finite is refused, one out
of range is clamped to ``command_limits``; a scenario's profile is played clamped the same way
(``command_schedule`` gives the commands of the coming ticks as arrays, the same bits), and a
scenario whose PRV setpoint is above ``p_prv_max`` everywhere is refused at construction.
"""
from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Mapping

from hydro_rig_sim.constants import check_command, command_limits, INPUTS
from hydro_rig_sim.errors import ModelDivergedError
from hydro_rig_sim.faults import Fault, FaultInjector, HEALTHY, label_statuses
from hydro_rig_sim.model import Rig, RigParameters
from hydro_rig_sim.model.rig import default_initial_state
from hydro_rig_sim.scenarios import load_scenario, Scenario
from hydro_rig_sim.scenarios.scenario import prv_range_warnings
from hydro_rig_sim.sensors import default_sensor_parameters, SensorBank, SensorParameters
import numpy as np

_PROFILE = {'prv': 'prv_setpoint', 'bdcv': 'bdcv_command'}    # scenario field of each input


@dataclass(frozen=True)
class TickSample:
    index: int         # tick count since start/reset (0: the initial state)
    stamp_ns: int      # index * period, simulation time [ns]
    truth: dict        # model/state.py GROUND_TRUTH (SI, gauge), force [N], contact
    sensors: dict      # name -> reading (SI, gauge) or None when not due
    variances: dict    # name -> sensor noise variance (SI^2)
    stamps: dict | None = None        # name -> measurement stamp [ns] if not stamp_ns (delay)
    fault_labels: tuple | None = None  # ground_truth/faults content when due this tick

    def stamp_of(self, name: str) -> int:
        """Return the measurement stamp [ns] of ``name``'s reading (default: the tick's)."""
        return self.stamp_ns if not self.stamps else self.stamps.get(name, self.stamp_ns)


class RigEmulator:
    def __init__(self, rig_params: RigParameters | None = None,
                 sensor_params: dict[str, SensorParameters] | None = None,
                 sample_rate_hz: float = 1000.0, seed: int = 0,
                 scenario: Scenario | None = None,
                 initial_prv_setpoint: float = 0.0, initial_bdcv_command: float = 1.0):
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ValueError(f'sample_rate_hz: must be > 0 (got {sample_rate_hz})')
        self.period_ns = round(1e9 / sample_rate_hz)
        self.period = self.period_ns * 1e-9
        self.scenario = scenario
        params = rig_params or RigParameters.defaults()
        if scenario is not None:
            prv_range_warnings(scenario, params.p_prv_max)    # ScenarioError if never reachable
        self._initial = (scenario.initial_state(params) if scenario
                         else default_initial_state(params))
        self.rig = Rig(params, self._initial)
        self.sensors = SensorBank(sensor_params or default_sensor_parameters(), sample_rate_hz,
                                  seed)
        self._faults = FaultInjector(scenario.faults if scenario else (), seed, self.period_ns)
        self._defaults = {'prv': float(initial_prv_setpoint), 'bdcv': float(initial_bdcv_command)}
        for name, value in self._defaults.items():
            reason = check_command(name, value, params.p_prv_max)[1]
            if reason:
                raise ValueError(f'{name}.initial: {reason}')
        self.reset()

    # -- commands -------------------------------------------------------------
    def command_prv(self, value: float) -> str | None:
        """PRV outlet pressure setpoint [Pa gauge]; returns None or why it was changed/refused."""
        return self._command('prv', value)

    def command_bdcv(self, value: float) -> str | None:
        """BDCV spool command [-1, 1]; returns None or why it was changed/refused."""
        return self._command('bdcv', value)

    def _limits(self, name):
        return command_limits(name, self.rig.params.p_prv_max)

    def _clamped(self, name: str, value: float) -> float:
        """Return ``value`` clamped to the limits of input ``name``."""
        low, high = self._limits(name)
        return min(max(value, low), high)

    def command_schedule(self, n: int) -> tuple:
        """
        Return (PRV setpoint, BDCV command) arrays of the next ``n`` ticks.

        What ``tick`` would apply if no command arrives meanwhile: the scenario's profile at
        each tick start, clamped (as ``_clamped``: the same bits), or the command in force.
        """
        t = (self.index + np.arange(n, dtype=np.int64)) * int(self.period_ns) * 1e-9
        out = []
        for name in INPUTS:
            if self._from_scenario[name]:
                low, high = self._limits(name)
                values = getattr(self.scenario, _PROFILE[name])(t)
                out.append(np.minimum(np.maximum(values, low), high))
            else:
                out.append(np.full(n, self._commands[name]))
        return tuple(out)

    def _command(self, name, value):
        value, reason = check_command(name, float(value), self.rig.params.p_prv_max)
        if value is None:
            return reason
        self._commands[name] = value
        self._from_scenario[name] = False
        self.last_command_time_s[name] = self.t
        return reason

    @property
    def command_sources(self) -> dict:
        """Per input: 'scenario' (played profile), 'topic' (a command arrived) or 'default'."""
        return {name: 'scenario' if self._from_scenario[name]
                else 'topic' if self.last_command_time_s[name] is not None else 'default'
                for name in INPUTS}

    @property
    def prv_setpoint(self) -> float:
        return self._commands['prv']

    @property
    def bdcv_command(self) -> float:
        return self._commands['bdcv']

    # -- time -----------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.index * self.period_ns * 1e-9

    def ticks_in(self, duration: float) -> int:
        """Return the number of ticks in ``duration`` simulated seconds (nearest)."""
        return int(round(duration * 1e9 / self.period_ns))

    def reset(self) -> None:
        """Back to the initial state, default commands, scenario playback, sensor streams."""
        self.rig.reset(self._initial)
        self.sensors.reset()
        self.index = 0
        self._commands = dict(self._defaults)
        self._from_scenario = {name: self.scenario is not None for name in INPUTS}
        self.last_command_time_s = dict.fromkeys(INPUTS)
        self._faults.reset()
        self._plant_faults = HEALTHY
        self._stuck_spool = None
        self.rig.set_fault_terms()

    # -- faults ---------------------------------------------------------------
    @property
    def faults(self) -> tuple:
        """Return the configured faults of the scenario (hydro_rig_sim.faults.Fault)."""
        return self._faults.faults

    @property
    def active_faults(self) -> tuple:
        """Return the ids of the faults active now (the /diagnostics fault hook)."""
        return tuple(s.id for s in self.fault_status() if s.active)

    def inject_fault(self, fault) -> Fault:
        """
        Add a fault at run time, its ``start`` counted from now (the last tick's time).

        ``fault`` is a validated Fault (``faults.read_faults``); it acts and is labelled like
        a scheduled one.  Returns the fault as scheduled (absolute times).  Raises
        ScenarioError for an id in use or past MAX_FAULTS.  ``reset`` forgets it.
        """
        scheduled = dataclasses.replace(fault, start=fault.start + self.t)
        self._faults.inject(scheduled)
        return scheduled

    def clear_injected_faults(self) -> tuple:
        """End every fault injected at run time now; return their ids."""
        return self._faults.end_injected(self.t)

    @property
    def injected_faults(self) -> tuple:
        """Return the ids of the faults injected at run time (since the last reset)."""
        return self._faults.injected

    def fault_status(self) -> tuple:
        """Return per configured fault now: id, target, kind, active, magnitude (FaultStatus)."""
        return self._faults.status(self.t)

    def fault_labels(self) -> tuple:
        """Return the ground_truth/faults DiagnosticArray content now as plain data."""
        return label_statuses(self.fault_status())

    def _apply_plant_faults(self, t0, p_set, u_cmd):
        pf = self._faults.plant(t0)
        if pf != self._plant_faults:
            params = self.rig.params
            terms = {'leak_ab': pf.internal_leakage, 'leak_at': pf.external_leakage_a,
                     'leak_bt': pf.external_leakage_b}
            if pf.friction != 1.0:
                terms.update(c4=params.c4 * pf.friction, c5=params.c5 * pf.friction)
            self.rig.set_fault_terms(**terms)
            self._plant_faults = pf
        if pf.spool_stuck:
            if self._stuck_spool is None:
                self._stuck_spool = self.rig.state.spool
            u_cmd = self._stuck_spool
        else:
            self._stuck_spool = None
        return p_set * pf.supply, u_cmd

    def set_rig_parameters(self, params: RigParameters) -> None:
        """Change the live parameters; the commands in force are re-clamped to new limits."""
        self.rig.set_parameters(params)
        for name in INPUTS:
            self._commands[name] = self._clamped(name, self._commands[name])

    def warm_up(self) -> None:
        """
        Compile what a tick runs (numba kernels, from their cache when warm) by ticking a copy.

        The node calls it before it logs 'ready', so that its first tick is not the one that
        compiles (about 14 s with a cold cache).  This emulator is left exactly as it was.
        """
        try:
            copy.deepcopy(self).tick()
        except ModelDivergedError:
            pass        # the real first tick reports it

    def tick(self) -> TickSample:
        t0 = self.t
        for name in INPUTS:
            if self._from_scenario[name]:
                self._commands[name] = self._clamped(name, getattr(self.scenario,
                                                                   _PROFILE[name]).at(t0))
        p_set, u_cmd = self._commands['prv'], self._commands['bdcv']
        if self._faults.plant_faults:
            p_set, u_cmd = self._apply_plant_faults(t0, p_set, u_cmd)
        self.rig.advance(self.period, p_set, u_cmd)
        self.index += 1
        return self._sample()

    def initial_sample(self) -> TickSample:
        """
        Return sample 0: the state at t = 0 measured by the sensors, without advancing.

        Only before the first tick since construction or reset.  It is a real measurement
        (the sensor filters start at the initial state, one noise draw per sensor), so the
        sensor streams of ticks 1, 2, ... follow it (the lockstep node publishes it).
        """
        if self.index != 0:
            raise RuntimeError(f'initial_sample: only before tick 1 (at tick {self.index})')
        return self._sample()

    def _sample(self) -> TickSample:
        """Measure the current state: the TickSample of tick ``index``."""
        truth = self.rig.state.truth(force=self.rig.net_force, contact=self.rig.contact)
        readings = self.sensors.sample(self.index, truth)
        variances = {name: self.sensors.variance(name) for name in readings}
        stamp = self.index * self.period_ns
        if not self._faults.faults:
            return TickSample(self.index, stamp, truth, readings, variances)
        ranges = {n: (p.range_min, p.range_max) for n, p in self.sensors.parameters.items()}
        readings, stamps = self._faults.apply_sensors(self.index, stamp, readings, ranges)
        labels = self.fault_labels() if self._faults.labels_due(stamp) else None
        return TickSample(self.index, stamp, truth, readings, variances, stamps, labels)


def make_emulator(scenario: Scenario | str | Path | None = 'paper', seed: int = 0, *,
                  parameters: Mapping[str, float] | RigParameters | None = None,
                  sensor_parameters: Mapping[str, SensorParameters] | None = None,
                  sample_rate_hz: float = 1000.0, **initial_commands) -> RigEmulator:
    """
    Build a ``RigEmulator`` the way the node does.

    From: scenario (name, YAML path or object; None: no scenario), rig parameters (an object,
    or overrides by paper symbol / own name, see ``RigParameters.from_mapping``), sensor
    parameters (merged over ``default_sensor_parameters()``), seed, and the node's
    ``initial_prv_setpoint`` / ``initial_bdcv_command``.
    """
    sc = load_scenario(str(scenario)) if isinstance(scenario, (str, Path)) else scenario
    params = (parameters if isinstance(parameters, RigParameters)
              else RigParameters.from_mapping(dict(parameters or {})))
    sensors = dict(default_sensor_parameters())
    sensors.update(sensor_parameters or {})
    return RigEmulator(params, sensors, sample_rate_hz=sample_rate_hz, seed=int(seed),
                       scenario=sc, **initial_commands)
