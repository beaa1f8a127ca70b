"""
Piston mechanics: eqs. (5), (6) and the impact law (7).

Sign convention: x in [0, L] is the piston position; P_A pushes toward x = 0,
P_B toward x = L; v = dx/dt.
"""
import math

from numba import njit


@njit(cache=True)
def hydraulic_force(p_a, p_b, b_a, b_b):
    """Net hydraulic force on the piston in +x [N]: -P_A B_A + P_B B_B (eq. 5)."""
    return -p_a * b_a + p_b * b_b


@njit(cache=True)
def friction_force(v, c4, c5, c6):
    """Eq. (6): F(v) = c4 v + c5 tanh(c6 v) [N], opposing the motion."""
    return c4 * v + c5 * math.tanh(c6 * v)


@njit(cache=True)
def friction_stiffness(v, c4, c5, c6, m):
    """d(dv/dt)/dv [1/s] of eq. (5): -(c4 + c5 c6 sech^2(c6 v)) / m; about -4e6 1/s near v = 0."""
    z = abs(c6 * v)
    if z > 40.0:                  # sech^2 < 1e-34: the tanh is saturated
        return -c4 / m
    ch = math.cosh(z)
    return -(c4 + c5 * c6 / (ch * ch)) / m


@njit(cache=True)
def acceleration(f_hydraulic, v, m, c4, c5, c6):
    """Eq. (5): m d2x/dt2 = -P_A B_A + P_B B_B - F(v) [m/s^2]."""
    return (f_hydraulic - friction_force(v, c4, c5, c6)) / m


@njit(cache=True)
def rebound_velocity(v_impact, beta):
    """Eq. (7): x'+ = -beta x'(t_i) [m/s]."""
    return -beta * v_impact
