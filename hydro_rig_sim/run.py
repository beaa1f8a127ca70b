"""
One way to run a scenario: :func:`run` produces the arrays every offline output writes.

A run takes a :class:`~hydro_rig_sim.emulator.RigEmulator` (``emulator.make_emulator``) and
``n`` ticks and returns :class:`RunArrays`, by one of two strategies:

* ``'batch'``: the compiled loop (``integrator.run_samples``) over the emulator's own command
  schedule (``RigEmulator.command_schedule``) from its state and contact, the same calls to
  ``advance`` as ``RigEmulator.tick``, hence the same states to the bit; then the sensors over
  the whole run (``sensors.batch.sample_run``, the same seeded streams);
* ``'ticks'``: ``RigEmulator.tick`` one tick at a time, needed when plant faults change the
  model between ticks, sensor faults delay or drop readings, the emulator has ticked already,
  or a consumer (``on_tick``: the /diagnostics of a bag) needs every tick's emulator.

``'auto'`` takes the batch strategy unless :func:`batch_reason` names why not. Both give the
same arrays. The sinks (``simulation.write_csv``, ``bags.parquet``, ``bags.offline``) only
write what a run produced.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

from hydro_rig_sim.model import Impact
from hydro_rig_sim.model.integrator import OK, run_samples
from hydro_rig_sim.model.piston import hydraulic_force
from hydro_rig_sim.model.plant import Coefficients
from hydro_rig_sim.model.rig import divergence_error
from hydro_rig_sim.model.state import (CSV_COLUMNS, EVENT_COLUMNS, N_COLUMNS,
                                       SAMPLE_COLUMNS as COLUMNS)
from hydro_rig_sim.sensors.batch import sample_run
import numpy as np

#: Most impacts a batch run keeps (the tick strategy keeps every one).
MAX_IMPACTS = 100_000
STRATEGIES = ('auto', 'batch', 'ticks')


@dataclass
class RunArrays:
    """Everything a run produces; tick k (1..n) is sample row k and tick row k - 1."""

    start_ns: int              # stamp of sample row 0 (the start) [ns]
    stamps_ns: np.ndarray      # (n,) int64 stamps of ticks 1..n, k * period_ns
    samples: np.ndarray        # (n + 1, N_COLUMNS): COLUMNS (model/state.py); row 0 the start
    force: np.ndarray          # (n + 1,) net hydraulic force on the piston [N]
    prv_setpoint: np.ndarray   # (n,) command applied on tick k [Pa gauge]
    bdcv_command: np.ndarray   # (n,) [-]
    sensors: dict              # name -> (tick rows where a reading is due, readings)
    variances: dict            # name -> sensor noise variance (SI^2)
    faults: dict               # fault id -> (n + 1,) int8, 1 = active at that sample instant
    impacts: list              # model.Impact

    @property
    def times(self) -> np.ndarray:
        """Return the sample instants [s] (n + 1,), from the stamps."""
        return np.concatenate(([self.start_ns], self.stamps_ns)) * 1e-9

    def column(self, name: str) -> np.ndarray:
        """Return the samples' column ``name`` (one of COLUMNS, or its CSV name)."""
        i = CSV_COLUMNS.index(name) if name in CSV_COLUMNS else COLUMNS.index(name)
        return self.samples[:, i]


def batch_reason(emu, sensors: bool = True) -> Optional[str]:
    """Why the batch strategy cannot run this emulator (None: it can)."""
    if emu.index != 0:
        return 'the emulator has ticked already'
    if any(f.target == 'plant' for f in emu.faults):
        return 'plant faults'
    if sensors and emu.faults:
        return 'sensor faults'
    return None


def run(emu, n_ticks: int, *, sensors: bool = True, strategy: str = 'auto',
        on_tick: Optional[Callable] = None) -> RunArrays:
    """
    Run ``n_ticks`` ticks of ``emu`` (see the module doc); ``sensors=False`` skips them.

    ``on_tick(emu, sample)`` is called after every tick (tick strategy). ValueError for a
    strategy the case cannot take; ModelDivergedError as the tick raises it.
    """
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy: must be one of {', '.join(STRATEGIES)} (got {strategy!r})")
    reason = 'a consumer needs every tick' if on_tick else batch_reason(emu, sensors)
    if strategy == 'batch' and reason:
        raise ValueError(f'batch strategy not possible: {reason}')
    arrays = (_ticks(emu, n_ticks, sensors, on_tick) if strategy == 'ticks' or reason
              else _batch(emu, n_ticks, sensors))
    arrays.faults = {f.id: np.array([f.active(float(t)) for t in arrays.times], dtype=np.int8)
                     for f in emu.faults}
    return arrays


def _batch(emu, n: int, sensors: bool) -> RunArrays:
    rig, params = emu.rig, emu.rig.params
    coeffs = Coefficients.from_parameters(params)
    p_set, u_cmd = emu.command_schedule(n)
    samples = np.zeros((n + 1, N_COLUMNS))
    events = np.zeros((MAX_IMPACTS, EVENT_COLUMNS))
    period = float(emu.period)
    _, n_events, status, rows = run_samples(rig.raw_state, int(rig.contact), period, p_set,
                                            u_cmd, coeffs, params.dt, samples, events)
    if status != OK:
        k = rows - 1
        raise divergence_error(k * period, period, p_set[k], u_cmd[k])
    force = hydraulic_force(samples[:, COLUMNS.index('p_a')], samples[:, COLUMNS.index('p_b')],
                            params.B_A, params.B_B)
    bank = emu.sensors
    readings, variances = {}, {}
    if sensors:
        truth = {name: samples[1:, COLUMNS.index(name)] for name in bank.names}
        readings = sample_run(bank.parameters, bank.tick_rate_hz, bank.seed, truth)
        variances = {name: bank.variance(name) for name in bank.names}
    stamps = np.arange(1, n + 1, dtype=np.int64) * int(emu.period_ns)
    impacts = [Impact(*map(float, row)) for row in events[:min(n_events, MAX_IMPACTS)]]
    return RunArrays(0, stamps, samples, force, p_set, u_cmd, readings, variances, {}, impacts)


def _ticks(emu, n: int, sensors: bool, on_tick) -> RunArrays:
    samples = np.zeros((n + 1, N_COLUMNS))
    force = np.zeros(n + 1)
    p_set, u_cmd = np.zeros(n), np.zeros(n)
    stamps = np.zeros(n, dtype=np.int64)
    due = {name: [] for name in emu.sensors.names}
    values = {name: [] for name in emu.sensors.names}
    variances = {name: emu.sensors.variance(name) for name in emu.sensors.names}
    period, start_ns = float(emu.period), emu.index * emu.period_ns
    first_impact = len(emu.rig.impacts)

    def store(k):
        emu.rig.write_sample(samples[k], k * period)
        force[k] = emu.rig.net_force

    store(0)
    for k in range(1, n + 1):
        sample = emu.tick()
        store(k)
        stamps[k - 1] = sample.stamp_ns
        p_set[k - 1], u_cmd[k - 1] = emu.prv_setpoint, emu.bdcv_command
        if sensors:
            for name, value in sample.sensors.items():
                if value is not None:
                    due[name].append(k - 1)
                    values[name].append(value)
        if on_tick is not None:
            on_tick(emu, sample)
    readings = ({name: (np.array(due[name], dtype=np.int64), np.array(values[name], dtype=float))
                 for name in due} if sensors else {})
    return RunArrays(start_ns, stamps, samples, force, p_set, u_cmd, readings,
                     variances if sensors else {}, {}, list(emu.rig.impacts[first_impact:]))
