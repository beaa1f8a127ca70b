"""
Dynamic pressure-reducing valve (``prv_model = 1``): spool, metering edges, outlet volume.

Not in the paper (Section V: "the transfer characteristics of PRV and its dynamic behavior
self where not a part of this investigation"); the lag of valves.py stays the default.
A direct-operated, proportional, 3-way (reducing/relieving) spool valve, zero-lapped, in
the form of Jelali & Kroll, Hydraulic Servo-systems (2003), ch. 4 and of Hopsan's
pressure-reducing valve (turbulent edges, flow forces, spool dynamics):

Spool (x > 0 opens the inlet P_in -> outlet, x < 0 the outlet -> tank), eq. (P1):
    m_v dv/dt = A_v (P_set - P_PRV) - k_v x - b_v v - F_flow - F_stop,   dx/dt = v
  the solenoid force A_v P_set is the command's reference (a proportional PRV), the outlet
  pressure acts on the spool area A_v; steady flow force F_flow = 2 C_q w cos(69 deg) dp x
  (Merritt 1967, jet angle 69 deg of a sharp edge) pulls the open edge shut, scaled by
  flow_force_factor (1 = sharp edges, < 1 a flow-force compensated spool); beyond the
  travel +-x_max a stiff, critically damped end stop (STOP_OMEGA).
Metering edge, eq. (P2): Q_v = C_q w x sqrt(2 dp / rho) with dp = P_in - P_PRV (x > 0) or
  P_PRV - P_t (x < 0, then Q_v < 0), the opening saturating at x_max; the square root is
  regularised below dp_laminar (dp (dp^2 + dp_l^2)^(-1/4): laminar at dp -> 0).
Outlet volume V_o between PRV and BDCV, eq. (P3):
    (V_o / E(P_PRV)) dP_PRV/dt = Q_v - Q_draw - G_bleed (P_PRV - P_t)
  Q_draw = Q_A with the BDCV forward, -Q_B reversed (Q_B > 0 flows out of B), 0 shut;
  P_PRV is the P_s of eq. (1).
"""
import math

from numba import njit

STOP_OMEGA = 2000.0                        # rad/s: end-stop contact frequency of the spool
JET_FACTOR = 2.0 * math.cos(math.radians(69.0))   # flow force 2 cos(69 deg) C_q w x dp


@njit(cache=True)
def edge_flow_shape(dp, dp_laminar):
    """sqrt(|dp|) sign(dp), regularised: dp (dp^2 + dp_l^2)^(-1/4) [Pa^0.5]."""
    return dp / (dp * dp + dp_laminar * dp_laminar) ** 0.25


@njit(cache=True)
def edge_flow_slope(dp, dp_laminar):
    """d(edge_flow_shape)/d(dp) [Pa^-0.5], > 0."""
    s = dp * dp + dp_laminar * dp_laminar
    return (0.5 * dp * dp + dp_laminar * dp_laminar) / s ** 1.25


@njit(cache=True)
def edge_drop(x, p_out, p_in, p_tank):
    """Pressure drop across the open edge [Pa]: inlet edge for x >= 0, tank edge below."""
    return p_in - p_out if x >= 0.0 else p_out - p_tank


@njit(cache=True)
def metering_flow(x, p_out, p_in, p_tank, c_q, width, x_max, rho, dp_laminar):
    """Eq. (P2): flow into the outlet volume [m^3/s] (< 0: relieved to the tank)."""
    opening = min(abs(x), x_max)
    q = c_q * width * opening * math.sqrt(2.0 / rho) * edge_flow_shape(
        edge_drop(x, p_out, p_in, p_tank), dp_laminar)
    return q if x >= 0.0 else -q


@njit(cache=True)
def metering_conductance(x, p_out, p_in, p_tank, c_q, width, x_max, rho, dp_laminar):
    """-d(Q_v)/d(P_PRV) [m^3/(s Pa)] >= 0: the edge's pressure-flow coefficient."""
    opening = min(abs(x), x_max)
    return c_q * width * opening * math.sqrt(2.0 / rho) * edge_flow_slope(
        edge_drop(x, p_out, p_in, p_tank), dp_laminar)


@njit(cache=True)
def spool_acceleration(x, v, p_set, p_out, p_in, p_tank, m_v, area, spring, damping,
                       c_q, width, x_max, flow_force_factor):
    """Eq. (P1): dv/dt of the spool [m/s^2]."""
    opening = min(x, x_max) if x >= 0.0 else max(x, -x_max)
    f_flow = (flow_force_factor * JET_FACTOR * c_q * width
              * abs(edge_drop(x, p_out, p_in, p_tank)) * opening)
    force = area * (p_set - p_out) - spring * x - damping * v - f_flow
    beyond = abs(x) - x_max
    if beyond > 0.0:
        force -= m_v * STOP_OMEGA * (STOP_OMEGA * beyond * (1.0 if x > 0.0 else -1.0)
                                     + 2.0 * v)
    return force / m_v


@njit(cache=True)
def spool_damping_rate(x, m_v, damping, x_max):
    """-d(dv/dt)/dv [1/s]: viscous damping, plus the end stop's while in contact."""
    rate = damping / m_v
    if abs(x) > x_max:
        rate += 2.0 * STOP_OMEGA
    return rate


@njit(cache=True)
def outlet_pressure_derivative(e_modulus, volume, q_valve, q_draw, bleed, p_out, p_tank):
    """Eq. (P3): dP_PRV/dt [Pa/s] of the outlet volume V_o."""
    return e_modulus / volume * (q_valve - q_draw - bleed * (p_out - p_tank))
