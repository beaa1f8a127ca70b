"""Pipe flow dynamics of one line with Darcy-Weisbach losses, eqs. (1) and (4)."""
from numba import njit


@njit(cache=True)
def head_loss(q, lam):
    """Eq. (4): H(Q) = lambda |Q| Q [m of head], Q [m^3/s], lambda [s^2/m^5]."""
    return lam * abs(q) * q


@njit(cache=True)
def flow_rate_derivative(q, delta_p, lam, area, length, rho, g):
    """
    Eq. (1) solved for dQ/dt [m^3/s^2].

    l (g A)^-1 dQ/dt = (g rho)^-1 dP - H(Q), with dP the pressure drop along the
    line in the direction of positive Q [Pa].
    """
    return g * area / length * (delta_p / (g * rho) - head_loss(q, lam))


@njit(cache=True)
def flow_rate_stiffness(q, lam, area, length, g):
    """d(dQ/dt)/dQ [1/s]: the (stiff when throttled) diagonal Jacobian entry of eq. (1)."""
    return -2.0 * g * area / length * lam * abs(q)
