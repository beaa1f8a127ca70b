"""Pressure-dependent bulk modulus of the oil, eq. (3) of the paper."""
import math

from numba import njit


@njit(cache=True)
def bulk_modulus(p, c1, c2, c3, e_max, p_max):
    """
    Eq. (3): E(P) = c1 E_max log10(c2 P / P_max + c3) [Pa], P gauge [Pa].

    The empirical formula of Lee (1977) as given in Jelali & Kroll, Hydraulic
    Servo-systems (2003), eq. 3.21, with c1 = 0.5, c2 = 90, c3 = 3, E_max = 1.8e9 Pa,
    P_max = 2.8e7 Pa. log is log10: E(P_max) = 0.5 log10(93) E_max = 0.98 E_max, the upper
    bound the paper names (with ln it would be 2.27 E_max). RigParameters.validate checks
    E > 0 over [P_v, P_max]. Entrained air is mixed in on top (entrained_air.py).
    """
    return c1 * e_max * math.log10(c2 * p / p_max + c3)
