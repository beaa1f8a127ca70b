"""Pressure-dependent bulk modulus of the oil, eq. (3) of the paper."""
import math

from numba import njit


@njit(cache=True)
def bulk_modulus(p, c1, c2, c3, e_max, p_max):
    """Eq. (3): E(P) = c1 E_max log10(c2 P / P_max + c3) [Pa], P gauge [Pa].

    log is taken as log10, the form in which E(P_max) ~ E_max for the default
    c1 = 0.5, c2 = 90, c3 = 3 (RigParameters.validate checks E > 0 over [P_v, P_max]).
    """
    return c1 * e_max * math.log10(c2 * p / p_max + c3)
