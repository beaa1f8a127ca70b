"""Rig: the plant with its state, time and contact mode, advanced tick by tick."""
from __future__ import annotations

from hydro_rig_sim.errors import ModelDivergedError, ParameterError
from hydro_rig_sim.model.integrator import advance, initial_contact, OK, write_sample
from hydro_rig_sim.model.parameters import GEOMETRY_FIELDS, RigParameters
from hydro_rig_sim.model.plant import Coefficients, Contact, net_force, physical_state
from hydro_rig_sim.model.state import EVENT_COLUMNS, Impact, N_STATES, RigState, STATE
import numpy as np

EVENT_BUFFER = 256


def divergence_error(t: float, duration: float, prv_setpoint: float,
                     bdcv_command: float) -> ModelDivergedError:
    """Return the one-line error of a step (t, t + duration] [s] that went non-finite."""
    return ModelDivergedError(
        f'model state became non-finite in ({t:.6f}, {t + duration:.6f}] s '
        f'(commands {float(prv_setpoint)!r} Pa, {float(bdcv_command)!r}); '
        f'state kept at t={t:.6f} s')


def default_initial_state(params: RigParameters) -> RigState:
    """Piston at rest at x = L (chamber A empty), everything unpressurised, BDCV open."""
    return RigState(x=params.L)


#: Largest piston speed of an initial state [m/s]: industrial cylinders run below about 1 m/s.
V_MAX = 10.0
#: Largest mean line velocity of an initial flow [m/s] (|Q| <= A_i V_LINE_MAX); oil lines are
#: sized for a few m/s.
V_LINE_MAX = 100.0


def check_state(state: RigState, params: RigParameters) -> None:
    """
    Refuse an initial state that is not physical, with a one-line ParameterError.

    x in [0, L]; p_a, p_b, p_prv in [P_v, P_max] (gauge; P_max is eq. (3)'s reference pressure,
    the rating of the circuit); |v| <= V_MAX; |q_a|, |q_b| <= A_i V_LINE_MAX; spool in [-1, 1].
    """
    values = np.asarray(state, dtype=float)
    for name, value in zip(RigState._fields, values):
        if not np.isfinite(value):
            raise ParameterError(f'initial state {name}: must be finite (got {value})')
    q_max = params.A_i * V_LINE_MAX
    q_text = f'[-{q_max:.3g}, {q_max:.3g}] m^3/s (A_i x {V_LINE_MAX:g} m/s)'
    limits = {'x': (0.0, params.L, f'[0, L={params.L:.3g}] m'),
              'v': (-V_MAX, V_MAX, f'[-{V_MAX:g}, {V_MAX:g}] m/s'),
              'q_a': (-q_max, q_max, q_text), 'q_b': (-q_max, q_max, q_text),
              'spool': (-1.0, 1.0, '[-1, 1]')}
    for name in (v.name for v in STATE if v.unit == 'Pa'):
        limits[name] = (params.P_v, params.P_max,
                        f'[P_v={params.P_v:.3g}, P_max={params.P_max:.3g}] Pa gauge')
    for name, (low, high, text) in limits.items():
        value = getattr(state, name)
        if not low <= value <= high:
            raise ParameterError(f'initial state {name}: must be within {text} (got {value:.3g})')


class Rig:
    """
    The rig model advanced with piecewise-constant commands.

    advance() integrates with the fixed-step W-method (integrator.py); impacts
    are collected in ``impacts``.
    """

    def __init__(self, params: RigParameters, initial: RigState | None = None):
        self._params = params
        self._coeffs = self._healthy = Coefficients.from_parameters(params)
        self._fault_terms = {}
        self._events = np.zeros((EVENT_BUFFER, EVENT_COLUMNS))
        self.reset(initial)

    @property
    def params(self) -> RigParameters:
        return self._params

    def reset(self, initial: RigState | None = None) -> None:
        state = initial if initial is not None else default_initial_state(self._params)
        check_state(state, self._params)
        self._y = np.array(state, dtype=np.float64)
        self._contact = int(initial_contact(self._y, self._coeffs))
        self.t = 0.0
        self.impacts: list[Impact] = []

    def set_parameters(self, params: RigParameters) -> None:
        """Live change of the valve parameters; geometry and fluid are read-only."""
        for name in GEOMETRY_FIELDS:
            if getattr(params, name) != getattr(self._params, name):
                raise ParameterError(f'{name}: read-only while the rig runs')
        self._params = params
        self._healthy = Coefficients.from_parameters(params)
        self._coeffs = self._healthy._replace(**self._fault_terms)

    def set_fault_terms(self, **terms) -> None:
        """Coefficients changed by faults (e.g. leak_ab, c4, c5); {} = healthy again."""
        self._fault_terms = terms
        self._coeffs = self._healthy._replace(**terms) if terms else self._healthy

    def advance(self, duration: float, prv_setpoint: float, bdcv_command: float) -> None:
        """Integrate over duration [s] with the PRV setpoint [Pa] and BDCV command [-] held."""
        if not duration > 0.0:
            raise ValueError(f'duration: must be > 0 (got {duration})')
        before = self._y.copy()
        contact, n_events, status = advance(
            self._y, self._contact, self.t, float(duration), float(prv_setpoint),
            float(bdcv_command), self._coeffs, self._params.dt, self._events, 0)
        if status != OK:
            self._y[:] = before         # state, contact and time stay as before the call
            raise divergence_error(self.t, duration, prv_setpoint, bdcv_command)
        self._contact = int(contact)
        self.impacts.extend(Impact(*row) for row in self._events[:min(n_events, EVENT_BUFFER)])
        self.t += duration

    @property
    def state(self) -> RigState:
        out = np.empty(N_STATES)
        physical_state(self._y, self._coeffs, out)
        return RigState(*map(float, out))

    def write_sample(self, row: np.ndarray, t: float) -> None:
        """Fill ``row`` (state.SAMPLE_COLUMNS) with the sample of the current state at t [s]."""
        write_sample(row, t, self._y, self._contact, self._coeffs)

    @property
    def contact(self) -> Contact:
        return Contact(self._contact)

    @property
    def net_force(self) -> float:
        """Hydraulic force on the piston in +x [N]: -P_A B_A + P_B B_B."""
        return float(net_force(self._y, self._coeffs))

    @property
    def raw_state(self) -> np.ndarray:
        """Integrator state incl. the vapour-cavity part of the pressure states (copy)."""
        return self._y.copy()
