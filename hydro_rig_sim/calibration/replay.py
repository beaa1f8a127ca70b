"""
Drive the compiled model with a recording: P_PRV as the supply, the BDCV as recorded.

The paper fed its simulation the measured P_PRV as the supply (Section V). Here the supply
state P_s of eq. (1) is prescribed on each grid interval (t_k, t_k+1]: set to the mean of the
two recorded samples and held (the PRV lag's setpoint equals it, so dP_s/dt = 0: a hold of the
centred value, which does not add the half-sample delay of a plain hold). ``replay`` calls
the model's own compiled ``integrator.advance_ws`` each interval from Python: the call the
batch bag writer (``integrator.run_samples``) makes per tick (the emulator's ``advance`` is the
same with a fresh workspace), so a replay of the model's own bag with its parameters
reproduces the recorded run. The loop is deliberately not compiled here: numba's cache
(``cache=True``) is invalidated only by changes to the file that defines a function, not to
the functions it calls from other files (numba docs, "Notes on Caching", cache limitations),
so a loop compiled in this file inlines ``advance`` and kept running an earlier integrator
after model/integrator.py was reworked (the replay then disagreed with bags written by the
new one: 81 kPa of P_A residual where the sensor noise gives 15 kPa). The Python loop costs
12.9 ms instead of 7.2 ms per 1150-tick replay (2026-12-14, machine under load). The
simulated pressures and flows then pass through the emulated sensors' first-order low-pass
(``sensors.py``; the bag does not carry the bandwidth, the default transmitters' is used) so
that model and recording are compared behind the same sensor dynamics.
"""

from __future__ import annotations

import math

from hydro_rig_sim.errors import ModelDivergedError
from hydro_rig_sim.model import RigParameters, RigState
from hydro_rig_sim.model.integrator import (advance_ws, EVENT_COLUMNS, initial_contact,
                                            new_workspace, OK)
from hydro_rig_sim.model.parameters import PRV_LAG
from hydro_rig_sim.model.plant import Coefficients, PA, PB, PS, QA, QB
from hydro_rig_sim.model.rig import check_state, default_initial_state
from hydro_rig_sim.sensors import default_sensor_parameters
import numpy as np
from scipy.signal import lfilter

#: Columns of the replay output, in this order.
OUTPUTS = ('p_a', 'p_b', 'q_a', 'q_b')


def replay(y, contact, period, supply, u_cmd, c, dt_max, n_out, out, events):
    """
    Advance y over n_out - 1 grid intervals; out[k] = (P_A, P_B, Q_A, Q_B) at t_k.

    supply[k] and u_cmd[k] act on (t_k, t_k+1]. Returns (status, rows_written).
    """
    n_events = 0
    ws = new_workspace()
    out[0] = (y[PA], y[PB], y[QA], y[QB])
    for k in range(n_out - 1):
        y[PS] = supply[k]
        contact, n_events, status = advance_ws(y, contact, k * period, period, supply[k],
                                               u_cmd[k], c, dt_max, events, n_events, ws)
        if status != OK:
            return status, k + 1
        out[k + 1] = (y[PA], y[PB], y[QA], y[QB])
    # chamber.physical_pressure: the pressure states below the cavitation floor read as it.
    np.maximum(out[:n_out, :2], c.P_v, out=out[:n_out, :2])
    return OK, n_out


def initial_state(recording, params: RigParameters) -> tuple[RigState, str]:
    """
    Return the model state at the replay's start from the samples there, and where x came from.

    P_A, P_B, P_PRV (and Q_A, Q_B when recorded, else 0) from the first samples; pressures
    below the cavitation floor are raised to it. x, v from ``ground_truth/piston`` if the bag
    has it, else the scenarios' start: at rest at x = L. The spool is taken as settled at the
    first BDCV command.
    """
    sig = recording.signals

    def first(name, default=0.0):
        value = sig[name][recording.start] if name in sig else default
        return float(value) if np.isfinite(value) else default

    p = [max(first(name), params.P_v) for name in ('p_a', 'p_b', 'p_prv')]
    if recording.piston is not None:
        x = min(max(recording.piston[0], 0.0), params.L)
        v, where = recording.piston[1], 'x, v from ground_truth/piston'
    else:
        x, v, where = params.L, 0.0, 'x = L, v = 0 assumed (no ground truth in the bag)'
    state = default_initial_state(params)._replace(
        x=x, v=v, p_a=p[0], p_b=p[1], p_prv=p[2], q_a=first('q_a'), q_b=first('q_b'),
        spool=float(recording.bdcv[recording.start]))
    check_state(state, params)
    return state, where


def sensor_filter(u: np.ndarray, gain: float) -> np.ndarray:
    """Apply the sensors' first-order low-pass y_k = y_k-1 + gain (u_k - y_k-1), y_0 = u_0."""
    return lfilter([gain], [1.0, gain - 1.0], u, zi=[(1.0 - gain) * u[0]])[0]


def unfilter(y: np.ndarray, gain: float) -> np.ndarray:
    """
    Inverse of sensor_filter: the sensor's input from its output.

    The transmitter's lag (0.68 ms with the default 233 Hz) would otherwise delay the
    prescribed supply, and with it the stroke and the impact; the inversion raises white noise
    only by sqrt(1 + (1 - gain)^2) / gain (1.33 for the default pressure transmitter at 1 kHz).
    """
    u = np.empty_like(y)
    u[0] = y[0]
    u[1:] = (y[1:] - (1.0 - gain) * y[:-1]) / gain
    return u


class Replayer:
    """The recording's inputs prepared once; ``simulate(params)`` runs the replay."""

    def __init__(self, recording):
        self.recording = recording
        bandwidth = {name: s.bandwidth_hz for name, s in default_sensor_parameters().items()}
        self.gain = {name: (1.0 if math.isinf(bandwidth[name]) else
                            1.0 - math.exp(-2.0 * math.pi * bandwidth[name] * recording.period))
                     for name in bandwidth}
        self.start = recording.start
        self.supply = self.held_supply(recording.supply()[self.start:])
        self.u_cmd = np.ascontiguousarray(recording.bdcv[self.start:-1], dtype=np.float64)
        self.out = np.zeros((recording.n, len(OUTPUTS)))
        self.events = np.zeros((256, EVENT_COLUMNS))

    def held_supply(self, p_prv: np.ndarray) -> np.ndarray:
        """Supply held on each interval from recorded P_PRV samples (linear in p_prv)."""
        p = unfilter(p_prv, self.gain['p_prv'])
        return np.ascontiguousarray(0.5 * (p[:-1] + p[1:]))

    def simulate(self, params: RigParameters, end: int | None = None) -> dict:
        """{signal: array over grid points 0..end} as the sensors read it (NaN before start)."""
        end = self.recording.n - 1 if end is None else int(end)
        n_out = end + 1 - self.start
        state, _ = initial_state(self.recording, params)
        # The supply is prescribed from the recording, so the PRV's own model plays no part:
        # replay with the lag model, whose state P_s holds the prescribed value exactly.
        coeffs = Coefficients.from_parameters(params)._replace(prv_model=float(PRV_LAG))
        y = np.array(state, dtype=np.float64)
        contact = initial_contact(y, coeffs)
        status, rows = replay(y, contact, self.recording.period, self.supply, self.u_cmd,
                              coeffs, params.dt, n_out, self.out, self.events)
        if status != OK:
            t_fail = (self.start + rows) * self.recording.period
            raise ModelDivergedError(f'model state became non-finite near t = {t_fail:.4f} s '
                                     'of the replay')
        result = {}
        for i, name in enumerate(OUTPUTS):
            result[name] = np.full(end + 1, np.nan)
            result[name][self.start:] = sensor_filter(self.out[:n_out, i], self.gain[name])
        return result
