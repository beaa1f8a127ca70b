"""
Entrained (free) air in the oil: effective bulk modulus of the liquid-gas mixture.

Not in the paper (Section IV suspects "entrapped air" for the measured frequency being
half the simulated one). A volume V_l of liquid with modulus E_l(P), eq. (3), carries
V_g of free air that is compressed polytropically, p V_g^n = const. With the gas-to-liquid
volume ratio r0 = x0 / (1 - x0) at atmospheric pressure p_atm (x0 = air_fraction),

    r(p)  = r0 (p_atm / p)^(1/n),                    p absolute
    E_eff = E_l (1 + r) / (1 + r E_l / (n p)),

i.e. 1/E_eff = (1 - x_g)/E_l + x_g/(n p) with x_g = r/(1 + r) the gas volume fraction at p:
the series compliance of the two phases. This is the form of Simscape's Hydraulic Fluid
block ("relative amount of trapped air") and of Jelali & Kroll, Hydraulic Servo-systems
(2003), sec. 3.1. Air is taken as not dissolving on the time scale of an oscillation.
"""
from hydro_rig_sim.constants import ATMOSPHERIC_PRESSURE
from numba import njit


@njit(cache=True)
def mixture_bulk_modulus(e_liquid, p_gauge, air_fraction, n):
    """
    E_eff [Pa] of oil (modulus e_liquid [Pa]) with free air, at gauge pressure p [Pa].

    air_fraction = 0 returns e_liquid unchanged (the paper's model, to the bit).
    """
    if air_fraction == 0.0:
        return e_liquid
    p_abs = p_gauge + ATMOSPHERIC_PRESSURE
    r = air_fraction / (1.0 - air_fraction) * (ATMOSPHERIC_PRESSURE / p_abs) ** (1.0 / n)
    return e_liquid * (1.0 + r) / (1.0 + r * e_liquid / (n * p_abs))
