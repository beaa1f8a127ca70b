"""
One pure builder for the rig's /diagnostics, shared by the live node and the offline bags.

``build_statuses(snapshot)`` maps a ``DiagnosticsSnapshot`` (plain figures, no ROS) to
``diagnostic_msgs/DiagnosticStatus`` messages in the diagnostic_updater convention:
one status per task, named ``<fully qualified node name>: <task>``, each with the
``hardware_id`` of the emulated rig, levels used for what they mean:

* ``emulator`` -- the plant: OK running; ERROR model diverged; WARN an active fault
  (``faults``, filled by the fault hook).
* ``commands`` -- the inputs in force, their sources and ages: WARN when commands were
  refused (non-finite) or clamped in the window.
* ``timing`` -- live runs only (``timing`` None offline): real-time factor, lags, missed
  ticks: WARN missed deadlines / behind real time; STALE no tick in the window
  (stopped, inactive, or waiting for a lockstep step); WARN lockstep timeouts
  (``lockstep_timeouts_window``, filled by the lockstep work).

Figures that a run does not have are left out, never invented: offline bags have no
``timing`` status, so offline and live agree on every key they share.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Dict, List, Optional, Tuple

from hydro_rig_sim.constants import ERROR, HARDWARE_ID, INPUTS, OK, STALE, WARN
from hydro_rig_sim.model import Contact


def quantile(sorted_values: List[int], q: float) -> float:
    """Return the q-quantile of an ascending list (NaN when empty)."""
    if not sorted_values:
        return math.nan
    return float(sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))])


@dataclass(frozen=True)
class TimingFigures:
    """Real-time figures of a live node over the last window and the whole run."""

    real_time_factor: float
    real_time_factor_target: float          # 0 = as fast as possible
    ticks_window: int
    ticks_missed: int
    ticks_missed_window: int
    lag_median_us_window: float
    lag_p99_us_window: float
    lag_max_us_window: float
    lag_median_us_total: float
    lag_p99_us_total: float
    lag_max_us_total: float
    lag_samples_total: int
    scheduling: str = 'normal'
    lockstep_timeouts_window: Optional[int] = None   # hook: the lockstep work fills these
    lockstep_timeouts_total: Optional[int] = None
    gc_pause_max_ms_window: float = 0.0              # stall evidence (pacing.GcStats)
    gc_gen2_window: int = 0
    gc_gen2_total: int = 0


def timing_figures(lag, gc_stats, real_time_factor: float, target: float, ticks_window: int,
                   scheduling: str, lockstep: Tuple[Optional[int], Optional[int]] = (None, None)
                   ) -> TimingFigures:
    """
    Take the window of ``lag`` (pacing.LagStats) and ``gc_stats`` (pacing.GcStats).

    Both start a new window; ``lockstep`` is (window, total) lockstep timeouts or Nones.
    """
    window, window_missed = lag.take_window()
    gc_pause_ns, gc_gen2 = gc_stats.take_window()
    us = 1e-3
    return TimingFigures(
        real_time_factor=real_time_factor, real_time_factor_target=target,
        ticks_window=ticks_window, ticks_missed=lag.missed, ticks_missed_window=window_missed,
        lag_median_us_window=quantile(window, 0.5) * us,
        lag_p99_us_window=quantile(window, 0.99) * us,
        lag_max_us_window=(window[-1] if window else math.nan) * us,
        lag_median_us_total=lag.quantile_ns(0.5) * us, lag_p99_us_total=lag.quantile_ns(0.99) * us,
        lag_max_us_total=lag.max_ns * us, lag_samples_total=lag.count, scheduling=scheduling,
        lockstep_timeouts_window=lockstep[0], lockstep_timeouts_total=lockstep[1],
        gc_pause_max_ms_window=gc_pause_ns * 1e-6, gc_gen2_window=gc_gen2,
        gc_gen2_total=gc_stats.collections[2])


def status_line(sample, sim_time_s: float, real_time_factor: float) -> str:
    """Return the node's one-line status: sim time, x, P_A, P_B, contact, real-time factor."""
    if sample is None:
        return f't={sim_time_s:.3f} s  (no sample)  rtf={real_time_factor:.2f}'
    tr = sample.truth
    return (f't={sim_time_s:8.3f} s  x={tr["x"] * 1e3:7.2f} mm  P_A={tr["p_a"] / 1e5:7.2f} bar  '
            f'P_B={tr["p_b"] / 1e5:7.2f} bar  contact={Contact(tr["contact"]).name}  '
            f'rtf={real_time_factor:.2f}')


@dataclass(frozen=True)
class DiagnosticsSnapshot:
    """What /diagnostics reports, as plain figures."""

    node_name: str                       # fully qualified, e.g. /rig1/hydro_rig
    sim_time_s: float                    # instant of the last published tick
    ticks: int
    contact: str                         # FREE | CAP_0 | CAP_L | STUCK | unknown
    prv_setpoint_pa: float
    bdcv_command: float
    sources: Dict[str, str]              # input -> scenario | topic | default
    command_ages_s: Dict[str, Optional[float]]   # input -> age, None = never commanded
    scenario: str
    sample_rate_hz: float
    clock: str
    diverged: Optional[str] = None
    faults: Tuple[str, ...] = ()         # hook: active faults (the fault work fills it)
    commands_refused_window: int = 0
    commands_clamped_window: int = 0
    message: str = 'running'             # OK message of the emulator task
    timing: Optional[TimingFigures] = None
    extra: Dict[str, str] = field(default_factory=dict)   # more emulator key/values


def _f(value: float, digits: int) -> str:
    return f'{value:.{digits}f}'


def emulator_status(s: DiagnosticsSnapshot) -> Tuple[int, str, Dict[str, str]]:
    """Return level, message and values of the ``emulator`` task."""
    level, message = OK, s.message
    if s.diverged:
        level, message = ERROR, f'model diverged: {s.diverged}'
    elif s.faults:
        level, message = WARN, f'fault active: {", ".join(s.faults)}'
    values = {'emulator_time_s': _f(s.sim_time_s, 6), 'ticks': str(s.ticks),
              'contact': s.contact, 'scenario': s.scenario or 'none',
              'sample_rate_hz': f'{s.sample_rate_hz:g}', 'clock': s.clock,
              'faults': ', '.join(s.faults) or 'none'}
    values.update(s.extra)
    return level, message, values


def commands_status(s: DiagnosticsSnapshot) -> Tuple[int, str, Dict[str, str]]:
    """Return level, message and values of the ``commands`` task."""
    level, message = OK, 'commands in range'
    if s.commands_refused_window or s.commands_clamped_window:
        level = WARN
        message = (f'{s.commands_refused_window} commands refused (not finite), '
                   f'{s.commands_clamped_window} clamped in the last window')
    values = {'prv_setpoint_pa': _f(s.prv_setpoint_pa, 1), 'bdcv_command': _f(s.bdcv_command, 4)}
    for name in INPUTS:
        age = s.command_ages_s.get(name)
        values[f'{name}_source'] = s.sources.get(name, 'default')
        values[f'{name}_command_age_s'] = 'never' if age is None else _f(max(age, 0.0), 3)
    values['commands_refused_window'] = str(s.commands_refused_window)
    values['commands_clamped_window'] = str(s.commands_clamped_window)
    return level, message, values


def timing_status(t: TimingFigures) -> Tuple[int, str, Dict[str, str]]:
    """Return level, message and values of the ``timing`` task."""
    target = t.real_time_factor_target
    level, message = OK, 'on time'
    if t.lockstep_timeouts_window:
        level, message = WARN, f'{t.lockstep_timeouts_window} lockstep timeouts in the window'
    elif t.ticks_window == 0:
        level, message = STALE, 'no tick in the last window'
    elif t.ticks_missed_window:
        level, message = WARN, f'{t.ticks_missed_window} ticks missed in the last window'
    elif target > 0 and not t.real_time_factor >= 0.95 * target:
        level, message = WARN, 'behind real time'
    values = {
        'real_time_factor': _f(t.real_time_factor, 4),
        'real_time_factor_target': 'max' if target == 0 else f'{target:g}',
        'ticks_window': str(t.ticks_window),
        'ticks_missed': str(t.ticks_missed),
        'ticks_missed_window': str(t.ticks_missed_window),
        'lag_median_us_window': _f(t.lag_median_us_window, 1),
        'lag_p99_us_window': _f(t.lag_p99_us_window, 1),
        'lag_max_us_window': _f(t.lag_max_us_window, 1),
        'lag_median_us_total': _f(t.lag_median_us_total, 1),
        'lag_p99_us_total': _f(t.lag_p99_us_total, 1),
        'lag_max_us_total': _f(t.lag_max_us_total, 1),
        'lag_samples_total': str(t.lag_samples_total),
        'tick_thread_scheduling': t.scheduling,
        'gc_pause_max_ms_window': _f(t.gc_pause_max_ms_window, 2),
        'gc_gen2_collections_window': str(t.gc_gen2_window),
        'gc_gen2_collections_total': str(t.gc_gen2_total),
    }
    if t.lockstep_timeouts_total is not None:
        values['lockstep_timeouts_total'] = str(t.lockstep_timeouts_total)
        values['lockstep_timeouts_window'] = str(t.lockstep_timeouts_window or 0)
    return level, message, values


def build_statuses(snapshot: DiagnosticsSnapshot) -> List:
    """Return the DiagnosticStatus list of one /diagnostics message (emulator task first)."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    tasks = [('emulator', emulator_status(snapshot)), ('commands', commands_status(snapshot))]
    if snapshot.timing is not None:
        tasks.append(('timing', timing_status(snapshot.timing)))
    return [DiagnosticStatus(level=bytes([level]), name=f'{snapshot.node_name}: {task}',
                             message=message, hardware_id=HARDWARE_ID,
                             values=[KeyValue(key=k, value=v) for k, v in values.items()])
            for task, (level, message, values) in tasks]


def build_array(snapshot: DiagnosticsSnapshot, stamp_ns: int):
    """Return a DiagnosticArray stamped ``stamp_ns`` with the snapshot's statuses."""
    from diagnostic_msgs.msg import DiagnosticArray

    from .messages import stamp_from_ns

    array = DiagnosticArray(status=build_statuses(snapshot))
    array.header.stamp = stamp_from_ns(stamp_ns)
    return array


def emulator_snapshot(emu, node_name: str, contact: str, clock: str, **more) -> \
        DiagnosticsSnapshot:
    """Return the snapshot figures a RigEmulator gives (live and offline alike)."""
    sim_t = emu.t
    ages = {name: None if t is None else sim_t - t for name, t in emu.last_command_time_s.items()}
    return DiagnosticsSnapshot(
        node_name=node_name, sim_time_s=sim_t, ticks=emu.index, contact=contact,
        prv_setpoint_pa=emu.prv_setpoint, bdcv_command=emu.bdcv_command,
        sources=dict(emu.command_sources), command_ages_s=ages,
        scenario=emu.scenario.name if emu.scenario else '', sample_rate_hz=1e9 / emu.period_ns,
        clock=clock, faults=emu.active_faults, **more)
