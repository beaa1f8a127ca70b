"""
Laminar leakage flows: an extension of eq. (2) for the fault models (not in the paper).

Internal (cross-port) leakage past the piston seal, A -> B, and external leakage from a
chamber to the tank, each linear in the pressure difference (laminar flow through an
annular gap), as in Merritt, *Hydraulic Control Systems* (1967), sec. 5.5, eq. (5-56),
with the coefficients C_ip and C_ep [m^3/(s Pa)]. In eq. (2) the leaks enter the net inflow:
chamber A  Q_A + B_A dx/dt - Q_ip - Q_epA, chamber B  -(Q_B + B_B dx/dt) + Q_ip - Q_epB.
"""
from numba import njit


@njit(cache=True)
def leakage_flow(coefficient, p_from, p_to):
    """Laminar leak Q = C (p_from - p_to) [m^3/s] from p_from to p_to [Pa]."""
    return coefficient * (p_from - p_to)
