"""
Chamber continuity, eq. (2), with a vapour-cavity floor.

Cavitation (not in the paper): a chamber's pressure state may fall below the
floor P_v; the part below stands for the volume of the vapour cavity,
V_cav = (P_v - state) V / E(P_v). The physical pressure is max(state, P_v): it
stays at vapour pressure while the cavity exists and rises only once inflow has
refilled it (a discrete vapour cavity model). The bulk modulus is evaluated at
the physical pressure, so it stays positive.
"""
from numba import njit


@njit(cache=True)
def physical_pressure(state, p_floor):
    """Chamber pressure [Pa gauge] seen by the piston and the pipe."""
    return state if state > p_floor else p_floor


@njit(cache=True)
def pressure_derivative(e_modulus, volume, net_inflow):
    """
    Eq. (2): dP/dt = E(P) / V * (net inflow) [Pa/s].

    Chamber A: V = (L - x + alpha) B_A, net inflow = Q_A + B_A dx/dt (X_A = x - L - alpha).
    Chamber B: V = (x + alpha) B_B, net inflow = -(Q_B + B_B dx/dt) (X_B = x + alpha).
    """
    return e_modulus / volume * net_inflow
