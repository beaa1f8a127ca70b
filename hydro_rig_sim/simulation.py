"""
Offline simulation of a scenario, faster than real time; CSV output.

``simulate`` is a :func:`hydro_rig_sim.run.run` without sensors (batch strategy, or the
emulator's ticks when plant faults change the model between ticks); the CSV gains one 0/1
column ``fault_<id>`` per configured fault (the schedule at each sample instant) after the
standard columns.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
import errno
import os
from pathlib import Path

from hydro_rig_sim.emulator import make_emulator
from hydro_rig_sim.model import RigParameters
from hydro_rig_sim.model.state import CSV_COLUMNS
from hydro_rig_sim.run import run
from hydro_rig_sim.scenarios import Scenario
import numpy as np


@dataclass
class SimulationResult:
    t: np.ndarray               # s, sample instants k * period
    columns: dict               # CSV_COLUMNS[1:] + "contact" -> arrays (SI, gauge)
    impacts: list               # list of Impact
    commands: dict              # "prv_setpoint", "bdcv_command" arrays, held on (t_k, t_k+1]
    faults: dict = field(default_factory=dict)   # "fault_<id>" -> 0/1 array per sample


def simulate(scenario: Scenario, params: RigParameters | None = None,
             duration: float | None = None, rate_hz: float = 1000.0) -> SimulationResult:
    """Run scenario at rate_hz samples per second (commands sampled at the same rate)."""
    params = params or RigParameters.defaults()
    duration = scenario.duration if duration is None else duration
    if not duration > 0 or not rate_hz > 0:
        raise ValueError(f'duration and rate must be > 0 (got {duration}, {rate_hz})')
    emu = make_emulator(scenario, parameters=params, sample_rate_hz=rate_hz)
    arrays = run(emu, emu.ticks_in(duration), sensors=False)
    columns = {name: arrays.column(name) for name in CSV_COLUMNS[1:] + ('contact',)}
    return SimulationResult(arrays.times, columns, arrays.impacts,
                            {'prv_setpoint': arrays.prv_setpoint,
                             'bdcv_command': arrays.bdcv_command},
                            {f'fault_{fid}': active for fid, active in arrays.faults.items()})


def write_csv(result: SimulationResult, path: str) -> None:
    """
    Header row + one row per sample, SI units, gauge pressures; u_bdcv = spool position.

    Then one 0/1 column fault_<id> per configured fault (1 = active at that sample).
    Written to a temporary file beside ``path``, then renamed: a CSV that exists is whole.
    """
    target = Path(path)
    if not target.name or target.is_dir():
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    tmp = target.with_name(f'.{target.name}.tmp')
    try:
        with open(tmp, 'w', newline='') as handle:
            writer = csv.writer(handle)
            writer.writerow(CSV_COLUMNS + tuple(result.faults))
            data = np.column_stack([result.t] + [result.columns[name]
                                                 for name in CSV_COLUMNS[1:]])
            if not result.faults:
                writer.writerows(data.tolist())
            else:
                flags = np.column_stack(list(result.faults.values())).tolist()
                writer.writerows(row + flag for row, flag in zip(data.tolist(), flags))
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
