"""Hertz-Mindlin (no slip) contact: Hertz normal spring with Tsuji-type
damping and the Mindlin tangential spring, law ``"hertz_mindlin"``.

Sub-models (SI units; ``delta`` overlap in m, ``R* = R_A R_B/(R_A + R_B)``
effective radius in m, ``R_A`` against a wall, ``m*`` effective mass in kg,
``a = sqrt(R* delta)`` contact radius in m):

* normal ``hertz`` (code 2), Hertz (1882):
  ``F_n^e = 4/3 E* sqrt(R*) delta^(3/2)`` (N), tangent stiffness
  ``S_n = dF_n^e/d delta = 2 E* a`` (N/m), strain energy
  ``8/15 E* sqrt(R*) delta^(5/2) = 2/5 F_n^e delta`` (J).  Coefficient
  ``effective_modulus`` ``E*`` (Pa), ``1/E* = (1-nu_A^2)/E_A + (1-nu_B^2)/E_B``.
* tangential ``mindlin`` (code 2), Mindlin's (1949) no-slip stiffness
  ``k_t = 8 G* a`` (N/m) with the Coulomb limit ``|F_t| <= mu F_n``.  The
  history holds the tangential displacement ``xi`` (m), ``F_t = -k_t xi``
  with the ``k_t`` of the step (so the force follows the contact radius):
  ``xi <- xi - v_t dt``, and on slip ``xi = F_t / k_t`` at the Coulomb
  limit.  Coefficients ``effective_shear_modulus`` ``G*`` (Pa),
  ``1/G* = 2(2-nu_A)(1+nu_A)/E_A + 2(2-nu_B)(1+nu_B)/E_B``, and ``mu`` (-).
* damping ``tsuji`` (code 1): dashpots growing with the contact radius as in
  Tsuji, Tanaka & Ishida (1992, Powder Technol. 71, 239),
  ``c_n = 2 sqrt(5/6) beta_n sqrt(m* S_n)``, ``c_t = 2 sqrt(5/6) beta_s
  sqrt(m* k_t)`` (N s/m), in the form of LIGGGHTS's ``model hertz`` with
  ``beta = -ln e / sqrt(ln^2 e + pi^2)``.  ``c_n`` grows as ``delta^(1/4)``,
  so the normal restitution does not depend on the impact speed; integrating
  the dimensionless impact ``X'' = -X^(3/2) - 2 sqrt(5/6) beta sqrt(3/2)
  X^(1/4) X'`` gives back the ``e`` the ratio was computed from (to 1e-10
  for 0.01 <= e <= 1).  Coefficients ``beta_n``, ``beta_s`` (-).

Undamped impact at speed ``v``: maximum overlap
``delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)`` and contact duration
``t_c = 2.9432 delta_max / v = 2.868 (m*^2 / (R* E*^2 v))^(1/5)``.

The shear strain energy is ``k_t |xi|^2 / 2``; because ``k_t`` follows the
overlap while no force does the work ``|xi|^2 dk_t / 2``, the energy balance
of sticking contacts closes only up to that work (the normal part closes to
the dashpot bookkeeping's first-order error in dt, as for the linear law).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb

from ..errors import DemInputError
from .base import (DAMPING, LAW_DAMPING_C, LAW_NORMAL_C, LAW_TANGENTIAL_C, NORMAL, ROLLING,
                   TANGENTIAL, Coefficient, SubModel, damping_from_restitution, geometric,
                   restitution, series)
from .registry import build_row
from .rolling import check_rolling, rolling_part

SQRT_5_6 = math.sqrt(5.0 / 6.0)


@nb.njit(inline="always")
def _hertz(table, a, b, ra, rb, reff, delta, hist, hrow, h):
    s = 2.0 * table[a, b, LAW_NORMAL_C] * math.sqrt(reff * delta)
    return s * delta / 1.5, s


@nb.njit(inline="always")
def _hertz_energy(table, a, b, ra, rb, reff, fn):
    if fn <= 0.0:
        return 0.0, 0.0, 0.0
    delta = (0.75 * fn / (table[a, b, LAW_NORMAL_C] * math.sqrt(reff))) ** (2.0 / 3.0)
    return 0.4 * fn * delta, 2.0 * table[a, b, LAW_NORMAL_C] * math.sqrt(reff * delta), delta


@nb.njit(inline="always")
def _mindlin(table, a, b, reff, delta, kn, hist, hrow, h):
    kt = 8.0 * table[a, b, LAW_TANGENTIAL_C] * math.sqrt(reff * delta)
    return kt, table[a, b, LAW_TANGENTIAL_C + 1], True


@nb.njit(inline="always")
def _mindlin_stored(table, a, b, reff, delta, kn, hist, hrow, h):
    return True, 8.0 * table[a, b, LAW_TANGENTIAL_C] * math.sqrt(reff * delta)


@nb.njit(inline="always")
def _tsuji(table, a, b, mc, kn, ks):
    return (2.0 * SQRT_5_6 * table[a, b, LAW_DAMPING_C] * math.sqrt(mc * kn),
            2.0 * SQRT_5_6 * table[a, b, LAW_DAMPING_C + 1] * math.sqrt(mc * ks))


SUBMODELS = (
    SubModel(NORMAL, "hertz", 2,
             (Coefficient("effective_modulus", "Pa", "E* of Hertz's contact", series),), 0,
             {"force": _hertz, "energy": _hertz_energy}),
    SubModel(TANGENTIAL, "mindlin", 2,
             (Coefficient("effective_shear_modulus", "Pa", "G* of Mindlin's k_t = 8 G* a", series),
              Coefficient("mu", "-", "Coulomb friction coefficient", geometric)), 3,
             {"stiffness": _mindlin, "stored": _mindlin_stored}),
    SubModel(DAMPING, "tsuji", 1,
             (Coefficient("beta_n", "-", "normal ratio, -ln e/sqrt(ln^2 e + pi^2)", restitution),
              Coefficient("beta_s", "-", "tangential ratio", restitution)), 0,
             {"coefficients": _tsuji}),
)


def effective_moduli(youngs_a: float, poisson_a: float, youngs_b: float = math.inf,
                     poisson_b: float = 0.0) -> tuple[float, float]:
    """Hertz's ``E*`` and Mindlin's ``G*`` (Pa) of two elastic solids
    (Young's moduli in Pa, Poisson ratios; ``youngs_b = inf``: a rigid wall):
    ``1/E* = sum (1 - nu^2)/E``, ``1/G* = sum 2 (2 - nu)(1 + nu)/E``."""
    for key, e, nu in (("youngs_modulus", youngs_a, poisson_a), ("youngs_modulus", youngs_b, poisson_b)):
        if not e > 0:
            raise DemInputError(f"must be positive, got {e!r}", key=key)
        if not -1.0 < nu < 0.5:
            raise DemInputError(f"must be in (-1, 0.5), got {nu!r}", key="poisson_ratio")
    inv_e = (1 - poisson_a ** 2) / youngs_a + (1 - poisson_b ** 2) / youngs_b
    inv_g = (2 * (2 - poisson_a) * (1 + poisson_a) / youngs_a
             + 2 * (2 - poisson_b) * (1 + poisson_b) / youngs_b)
    return 1.0 / inv_e, 1.0 / inv_g


@dataclass(frozen=True)
class HertzMindlinLaw:
    """Hertz-Mindlin (no slip) law between two materials (module docstring).

    Give the pair's ``effective_modulus`` ``E*`` and ``effective_shear_modulus``
    ``G*`` (Pa, see :func:`effective_moduli`), or, for two bodies of the same
    material, its ``youngs_modulus`` (Pa) and ``poisson_ratio``.
    ``restitution`` ``e`` in (0, 1] sets both dashpots (``tangential_damping
    = False`` drops the tangential one); ``mu``, ``mu_r`` and
    ``rolling_stiffness_factor`` as in :class:`dem_core.ContactLaw`.
    """

    effective_modulus: float | None = None
    effective_shear_modulus: float | None = None
    youngs_modulus: float | None = None
    poisson_ratio: float | None = None
    restitution: float = 1.0
    tangential_damping: bool = True
    mu: float = 0.5
    mu_r: float = 0.0
    rolling_stiffness_factor: float = 1.0

    def __post_init__(self):
        given = (self.effective_modulus is not None, self.effective_shear_modulus is not None)
        material = (self.youngs_modulus is not None, self.poisson_ratio is not None)
        if not ((all(given) and not any(material)) or (all(material) and not any(given))):
            raise DemInputError("give effective_modulus and effective_shear_modulus, or "
                                "youngs_modulus and poisson_ratio", key="HertzMindlinLaw")
        for name in ("effective_modulus", "effective_shear_modulus"):
            val = getattr(self, name)
            if val is not None and not (math.isfinite(val) and val > 0):
                raise DemInputError(f"must be a positive finite number, got {val!r}", key=name)
        if not (math.isfinite(self.mu) and self.mu >= 0):
            raise DemInputError(f"must be >= 0, got {self.mu!r}", key="mu")
        damping_from_restitution(self.restitution)
        check_rolling(self.mu_r, self.rolling_stiffness_factor)
        self.moduli()

    def moduli(self) -> tuple[float, float]:
        """``(E*, G*)`` in Pa."""
        if self.effective_modulus is not None:
            return self.effective_modulus, self.effective_shear_modulus
        e, g = effective_moduli(self.youngs_modulus, self.poisson_ratio,
                                self.youngs_modulus, self.poisson_ratio)
        return e, g

    def parts(self) -> dict:
        e_star, g_star = self.moduli()
        beta = damping_from_restitution(self.restitution)
        return {NORMAL: ("hertz", {"effective_modulus": e_star}),
                TANGENTIAL: ("mindlin", {"effective_shear_modulus": g_star, "mu": self.mu}),
                DAMPING: ("tsuji", {"beta_n": beta, "beta_s": beta if self.tangential_damping else 0.0}),
                ROLLING: rolling_part(self.mu_r, self.rolling_stiffness_factor)}

    def row(self):
        """The law as one row of the contact table."""
        return build_row(self.parts())


LAWS = {"hertz_mindlin": HertzMindlinLaw}
