"""
The rig's two command inputs: pressure-reducing valve (PRV) and BDCV.

PRV: its outlet pressure P_PRV is the supply pressure P_s of eq. (1). The paper
feeds the model a P_s "of the same principal shape, yet without oscillations" as
the measured P_PRV; here it is a first-order lag of the setpoint,
dP_s/dt = (P_set - P_s) / tau_prv, independent of the flow drawn (prv_model = 0, the
default; prv_model = 1 is the spool valve of prv.py, coupled to the flow it delivers).

BDCV: spool position s follows the command u in [-1, 1] with a first-order lag
tau_spool. s > 0 connects supply -> A and B -> tank (s = 1 is the paper's fully
open valve, whose losses Table I's lambda already include); s < 0 swaps them
(supply -> B, A -> tank). The orifice scales the loss like 1/s^2:
lambda_eff = lambda / s^2. Below |s| = spool_closed both ports are shut and the
line flows are held at zero.
"""
from numba import njit


@njit(cache=True)
def lag_derivative(value, target, tau):
    """First-order lag d(value)/dt = (target - value) / tau."""
    return (target - value) / tau


@njit(cache=True)
def port_pressures(spool, p_supply, p_tank):
    """(upstream pressure of line A, downstream pressure of line B) [Pa] for spool s."""
    if spool >= 0.0:
        return p_supply, p_tank
    return p_tank, p_supply


@njit(cache=True)
def throttled_loss(lam, spool):
    """Loss factor of a line through a spool opened |s| (orifice scaling, 1/s^2)."""
    return lam / (spool * spool)
