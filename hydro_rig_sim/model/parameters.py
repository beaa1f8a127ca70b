"""Rig parameters: Table I of the paper plus the documented assumptions.

Every field carries its unit, a description, the paper's symbol where the
paper has one, and whether it may change while the rig runs (geometry and
fluid properties may not). SI units, gauge pressures (P_t = 0 is the tank).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from hydro_rig_sim.errors import ParameterError


POSITIVE = (0.0, math.inf, "()")        # (low, high, which ends are open or closed)
NON_NEGATIVE = (0.0, math.inf, "[)")


def _p(default, unit, description, symbol=None, live=False, source="Table I", bounds=POSITIVE):
    return field(default=default, metadata={
        "unit": unit, "description": description, "symbol": symbol,
        "live": live, "source": source, "bounds": bounds})


@dataclass(frozen=True)
class RigParameters:
    """All parameters of the plant, the two valves and the integrator."""

    # --- Table I -----------------------------------------------------------
    m: float = _p(20.0, "kg", "lumped mass of piston and load", "m")
    L: float = _p(0.2, "m", "stroke length of the cylinder", "L")
    B_A: float = _p(0.02 ** 2 * math.pi, "m^2", "piston area, chamber A (bore 40 mm)", "B_A")
    B_B: float = _p((0.02 ** 2 - 0.0125 ** 2) * math.pi, "m^2",
                    "annulus area, chamber B (rod 25 mm)", "B_B")
    A_i: float = _p(0.0035 ** 2 * math.pi, "m^2", "pipe cross-section, both lines (7 mm bore)", "A_i")
    l_A: float = _p(1.0, "m", "pipe length, port A", "l_A")
    l_B: float = _p(2.0, "m", "pipe length, port B", "l_B")
    c4: float = _p(700.0, "kg/s", "viscous friction coefficient, eq. (6)", "c4",
                    bounds=NON_NEGATIVE)
    c5: float = _p(800.0, "N", "Coulomb friction force, eq. (6) (Table I writes kg/s)", "c5",
                    bounds=NON_NEGATIVE)
    c6: float = _p(1.0e5, "s/m", "tanh sharpness of the Coulomb term, eq. (6)", "c6")
    lambda_A: float = _p(8.0409e7, "s^2/m^5",
                         "Darcy-Weisbach loss factor, line A incl. open BDCV, eq. (4) "
                         "(Table I writes s/m^5; H in m of head needs s^2/m^5)", "lambda_A")
    lambda_B: float = _p(1.6555e9, "s^2/m^5",
                         "Darcy-Weisbach loss factor, line B incl. open BDCV, eq. (4)", "lambda_B")
    g: float = _p(9.81, "m/s^2", "gravitational acceleration", "g")
    rho: float = _p(880.0, "kg/m^3", "oil density", "rho")
    P_t: float = _p(0.0, "Pa", "tank pressure (gauge), within [P_v, p_prv_max)", "P_t",
                     bounds=None)
    beta: float = _p(0.5, "-", "restitution coefficient at the caps, eq. (7)", "beta",
                     source="Section III-D", bounds=(0.0, 1.0, "[]"))

    # --- not given by the paper: assumptions (see config/rig.yaml) ----------
    E_max: float = _p(1.8e9, "Pa", "upper bound of the bulk modulus, eq. (3)", "E_max",
                      source="assumed: mineral oil, form of Jelali & Kroll (2003)")
    P_max: float = _p(2.8e7, "Pa", "reference (maximum) pressure of eq. (3)", "P_max",
                      source="assumed: 280 bar rating, form of Jelali & Kroll (2003)")
    c1: float = _p(0.5, "-", "bulk modulus scale, eq. (3)", "c1", source="assumed, see P_max",
                   bounds=None)    # c1, c2, c3: checked through E(P) > 0 in validate()
    c2: float = _p(90.0, "-", "bulk modulus pressure gain, eq. (3)", "c2",
                   source="assumed, see P_max", bounds=None)
    c3: float = _p(3.0, "-", "bulk modulus offset, eq. (3); log is log10", "c3",
                   source="assumed, see P_max", bounds=None)
    alpha: float = _p(0.03, "m", "dead length added to both chambers (line volume A_i*l_A/B_A)",
                      "alpha", source="assumed: port-A line volume expressed as chamber-A length")

    # --- own parameters ------------------------------------------------------
    P_v: float = _p(-1.0e5, "Pa", "cavitation floor (vapour pressure, gauge)", None,
                    source="assumed: about vapour pressure, 1.3 kPa absolute",
                    bounds=(-101325.0, 0.0, "[)"))
    v_rest: float = _p(1.0e-3, "m/s", "rebound speed below which the piston is held at the cap",
                       None, source="numerical: bounce height v^2/2a is then below 1 nm",
                       bounds=NON_NEGATIVE)
    tau_prv: float = _p(0.02, "s", "PRV outlet pressure time constant (first-order lag)", None,
                        live=True, source="assumed: direct-operated PRV, no overshoot")
    p_prv_max: float = _p(6.0e6, "Pa", "PRV setpoint range upper end (gauge)", None, live=True,
                          source="assumed: 60 bar adjustable range")
    tau_spool: float = _p(0.005, "s", "BDCV spool time constant (first-order lag)", None,
                          live=True, source="assumed: servo-proportional valve class")
    spool_closed: float = _p(1.0e-3, "-", "spool opening abs(s) below which both BDCV ports are shut", None,
                             live=True, source="assumed: spool overlap, 0.1 % of stroke",
                             bounds=(0.0, 1.0, "()"))
    dt: float = _p(1.25e-4, "s", "integration step (W-method, fixed)", None,
                   source="numerical: see benchmarks/bench_model.py",
                   bounds=(0.0, 1e-3, "(]"))

    # ------------------------------------------------------------------------
    @classmethod
    def defaults(cls) -> "RigParameters":
        return cls()

    @classmethod
    def from_mapping(cls, values: dict, base: "RigParameters | None" = None) -> "RigParameters":
        """Validated parameters from ``{name: value}``; unknown names are an error."""
        base = base or cls()
        known = {f.name for f in dataclasses.fields(cls)}
        changes = {}
        for name, value in values.items():
            if name not in known:
                raise ParameterError(f"{name}: unknown parameter (known: {', '.join(sorted(known))})")
            changes[name] = _as_float(name, value)
        return base.replace(**changes)

    def replace(self, **changes) -> "RigParameters":
        new = dataclasses.replace(self, **{k: _as_float(k, v) for k, v in changes.items()})
        new.validate()
        return new

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def ranges(cls) -> dict:
        """{name: (low, high)} of the fields with fixed bounds (validate() also checks
        whether the ends are open, and the cross-field rules)."""
        return {f.name: f.metadata["bounds"][:2] for f in dataclasses.fields(cls)
                if f.metadata["bounds"] is not None}

    @classmethod
    def describe(cls) -> list:
        """``(name, unit, description, paper_symbol, live_changeable, source)`` per field."""
        return [(f.name, f.metadata["unit"], f.metadata["description"], f.metadata["symbol"],
                 f.metadata["live"], f.metadata["source"]) for f in dataclasses.fields(cls)]

    def bulk_modulus(self, p: float) -> float:
        """Eq. (3): E(P) = c1 E_max log10(c2 P/P_max + c3) [Pa]."""
        arg = self.c2 * p / self.P_max + self.c3
        return self.c1 * self.E_max * math.log10(arg) if arg > 0 else float("nan")

    def validate(self) -> None:
        """Raise ParameterError naming the first non-physical field."""
        for f in dataclasses.fields(self):
            if not math.isfinite(getattr(self, f.name)):
                raise ParameterError(f"{f.name}: must be finite (got {getattr(self, f.name)})")
        for f in dataclasses.fields(self):
            if f.metadata["bounds"] is not None:
                _check_bounds(f.name, getattr(self, f.name), *f.metadata["bounds"])
        _require("P_t", self.P_v <= self.P_t < self.p_prv_max,
                 "must be within [P_v, p_prv_max)", self.P_t)
        for p in (self.P_v, self.P_max):
            e = self.bulk_modulus(p)
            if not (e > 0):
                raise ParameterError(
                    f"E(P): bulk modulus of eq. (3) must be positive over [P_v, P_max]; "
                    f"E({p:g} Pa) = {e:g} Pa with c1={self.c1:g}, c2={self.c2:g}, "
                    f"c3={self.c3:g}, E_max={self.E_max:g}")
        # The W-method treats the oil springs implicitly (integrator.py), so this is an
        # accuracy rule: about 18 steps per period of the stiffest one (bench_model.py).
        omega = self.stiffest_mode()
        _require("dt", omega * self.dt <= 0.35,
                 f"too large for the stiffest hydraulic mode ({omega:.0f} rad/s): need dt <= "
                 f"{0.35 / omega:.2e} s (or a larger alpha)", self.dt)

    def stiffest_mode(self) -> float:
        """Upper estimate of the highest oil-spring frequency [rad/s] (chamber at its dead volume)."""
        e_hi = max(self.bulk_modulus(self.P_max), self.bulk_modulus(self.P_v))
        mech = e_hi * max(self.B_A, self.B_B) / (self.alpha * self.m)
        pipe = e_hi * self.A_i / (self.alpha * min(self.B_A, self.B_B) * self.rho * min(self.l_A, self.l_B))
        return math.sqrt(mech + pipe)


GEOMETRY_FIELDS = tuple(f.name for f in dataclasses.fields(RigParameters) if not f.metadata["live"])


def _as_float(name, value) -> float:
    if isinstance(value, bool):
        raise ParameterError(f"{name}: must be a number (got {value!r})")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: must be a number (got {value!r})") from None


def _check_bounds(name, value, low, high, ends):
    above = value > low if ends[0] == "(" else value >= low
    below = value < high if ends[1] == ")" else value <= high
    if above and below:
        return
    if high == math.inf:
        what = f"must be {'>' if ends[0] == '(' else '>='} {low:g}"
    else:
        what = f"must be within {ends[0]}{low:g}, {high:g}{ends[1]}"
    raise ParameterError(f"{name}: {what} (got {value:g})")


def _require(name, ok, what, value):
    if not ok:
        raise ParameterError(f"{name}: {what} (got {value:g})")
