"""What a contact sub-model declares, and the row layout of the law table.

A contact law is four sub-models, one of each kind, evaluated in this order
for every contact (overlap ``delta`` in m, effective radius ``R_eff`` in m,
effective mass ``m_c`` in kg):

============ ===================================================================
kind         kernel returns (SI units)
============ ===================================================================
normal       ``force``: elastic normal force ``F_n^e`` (N) and its tangent
             stiffness ``k_n = dF_n^e/d delta`` (N/m); ``energy``: from a
             given ``F_n^e``, the strain energy stored (J), ``k_n`` and
             ``delta`` there
tangential   ``stiffness``: shear stiffness ``k_s`` (N/m), friction coefficient
             ``mu`` (-) and whether the history holds the tangential
             displacement ``xi`` (m, force ``k_s xi``) rather than the shear
             force (N); ``stored``: that flag and ``k_s`` at a given overlap,
             for the strain energy
damping      ``coefficients``: normal and shear dashpot coefficients
             ``c_n``, ``c_s`` (N s/m) from ``m_c``, ``k_n``, ``k_s``
rolling      ``stiffness``: rolling stiffness ``k_r`` (N m/rad, 0 = no rolling
             resistance) and the limit ``M_r,max / F_n`` (m)
============ ===================================================================

The shear and rolling springs themselves (frame rotation, increment, Coulomb
cut, energy bookkeeping) are common to all sub-models and live in
:mod:`dem_core.contact`.

Each sub-model is a :class:`SubModel`: a name, an integer code unique within
its kind (stored in the table row, so it must never change once released),
its coefficients with names, units and mixing rule, the number of history
slots it uses per contact, and its numba kernels.  Every kernel receives
``(table, a, b, ...)`` and reads its coefficients from the row
``table[a, b, COEF[kind] + i]``; the arguments of each kernel role are in
``ROLES`` (``reff`` = ``R_A R_B/(R_A + R_B)``, ``R_A`` against a wall; ``rb``
= 0 for a wall; ``h`` the kind's first history slot).

Row layout of ``table[a, b, :]`` (floats): ``LAW_DEFINED`` (0 unset, 1 set by
the user, 2 derived by the mixing rule), the four codes, then one block of
``NCOEF`` coefficients per kind.
"""
from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from typing import Callable

from ..errors import DemInputError

NORMAL, TANGENTIAL, DAMPING, ROLLING = "normal", "tangential", "damping", "rolling"
KINDS = (NORMAL, TANGENTIAL, DAMPING, ROLLING)
# kernel roles of each kind and their arguments (the dispatch passes them on)
ROLES = {
    NORMAL: {"force": "table, a, b, ra, rb, reff, delta, hist, hrow, h",
             "energy": "table, a, b, ra, rb, reff, fn"},
    TANGENTIAL: {"stiffness": "table, a, b, reff, delta, kn, hist, hrow, h",
                 "stored": "table, a, b, reff, delta, kn, hist, hrow, h"},
    DAMPING: {"coefficients": "table, a, b, mc, kn, ks"},
    ROLLING: {"stiffness": "table, a, b, reff, ks"},
}

NCOEF = 4                     # coefficient slots per kind
LAW_DEFINED = 0
LAW_NORMAL, LAW_TANGENTIAL, LAW_DAMPING, LAW_ROLLING = 1, 2, 3, 4
CODE = {NORMAL: LAW_NORMAL, TANGENTIAL: LAW_TANGENTIAL, DAMPING: LAW_DAMPING, ROLLING: LAW_ROLLING}
LAW_NORMAL_C = 5
LAW_TANGENTIAL_C = LAW_NORMAL_C + NCOEF
LAW_DAMPING_C = LAW_TANGENTIAL_C + NCOEF
LAW_ROLLING_C = LAW_DAMPING_C + NCOEF
COEF = {NORMAL: LAW_NORMAL_C, TANGENTIAL: LAW_TANGENTIAL_C, DAMPING: LAW_DAMPING_C,
        ROLLING: LAW_ROLLING_C}
LAW_NCOL = LAW_ROLLING_C + NCOEF
SET_BY_USER, SET_BY_MIXING = 1.0, 2.0


# --- mixing rules: one coefficient of the i-j law from those of i-i and j-j --

def series(a: float, b: float) -> float:
    """Harmonic mean ``2ab/(a+b)``: springs in series.  A like contact i-i is
    two equal halves of stiffness ``2 k_ii``; an i-j contact puts one half of
    each in series, ``1/k_ij = 1/(2 k_ii) + 1/(2 k_jj)``.  For Hertz's
    effective moduli this is exact: ``1/E* = (1-nu_i^2)/E_i + (1-nu_j^2)/E_j``
    is ``1/(2 E*_ii) + 1/(2 E*_jj)`` (and likewise ``G*``)."""
    return 0.0 if a == 0.0 or b == 0.0 else 2.0 * a * b / (a + b)


def geometric(a: float, b: float) -> float:
    """Geometric mean ``sqrt(ab)``: stays between the two, and a surface with
    zero friction makes the pair frictionless."""
    return math.sqrt(a * b)


def restitution_from_damping(beta: float) -> float:
    """Coefficient of restitution of the linear spring-dashpot,
    ``e = exp(-beta pi / sqrt(1 - beta^2))``."""
    return math.exp(-beta * math.pi / math.sqrt(1.0 - beta * beta))


def damping_from_restitution(e: float) -> float:
    """Inverse of :func:`restitution_from_damping`:
    ``beta = -ln e / sqrt(pi^2 + ln^2 e)``."""
    if not 0 < e <= 1:
        raise DemInputError(f"restitution must be in (0, 1], got {e!r}", key="e")
    le = math.log(e)
    return -le / math.sqrt(math.pi ** 2 + le * le)


def restitution(a: float, b: float) -> float:
    """Damping ratios mixed through the restitution they give: the pair's
    ``e_ij = sqrt(e_ii e_jj)`` (geometric mean), converted back to a ratio."""
    return damping_from_restitution(geometric(restitution_from_damping(a),
                                              restitution_from_damping(b)))


@dataclass(frozen=True)
class Coefficient:
    """One coefficient of a sub-model: ``name`` (the keyword users give),
    ``unit`` (SI), what it is, and how the i-j value follows from the i-i
    and j-j values (``mix(a, b)``, see :func:`series`, :func:`geometric`,
    :func:`restitution`)."""

    name: str
    unit: str
    doc: str
    mix: Callable[[float, float], float] = geometric


@dataclass(frozen=True)
class SubModel:
    """A contact sub-model of one ``kind`` (see the module docstring).

    ``history``: slots per contact (the shear and rolling springs need 3
    components, from the kind's first slot ``h``; a sub-model may keep more
    of its own state after them).
    ``mix``: optional ``mix(row_ii, row_jj) -> coefficients`` where a
    coefficient's mixing depends on other sub-models' coefficients.
    ``kernels``: role -> numba function (``ROLES[kind]``)."""

    kind: str
    name: str
    code: int
    coefficients: tuple[Coefficient, ...]
    history: int
    kernels: dict = field(default_factory=dict)
    mix: Callable | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown sub-model kind {self.kind!r}")
        if len(self.coefficients) > NCOEF:
            raise ValueError(f"{self.name}: at most {NCOEF} coefficients per sub-model")
        if set(self.kernels) != set(ROLES[self.kind]):
            raise ValueError(f"{self.name}: a {self.kind} sub-model has kernels {list(ROLES[self.kind])}")
        for role, args in ROLES[self.kind].items():
            want = [x.strip() for x in args.split(",")]
            got = list(inspect.signature(self.kernels[role].py_func).parameters)
            if len(got) != len(want):
                raise ValueError(f"{self.name}: kernel {role!r} takes ({args}), not ({', '.join(got)})")

    def values(self, row) -> dict:
        """Its coefficients in a table row, by name."""
        base = COEF[self.kind]
        return {c.name: float(row[base + i]) for i, c in enumerate(self.coefficients)}
