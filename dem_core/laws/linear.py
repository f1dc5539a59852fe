"""Linear spring-dashpot-slider of the reference paper (Section 4.2, Eqs. 8-14).

Sub-models (units SI; ``delta`` overlap in m, ``m_c`` effective mass in kg):

* normal ``linear`` (code 0): ``F_n^e = k_n delta`` (Eq. 8), coefficient
  ``kn`` (N/m); strain energy ``F_n^2 / (2 k_n)`` (Eq. 17);
* normal ``linear_modulus`` (code 1): the same spring with ``k_n`` from the
  effective modulus, Eq. 13: ``k_n = pi r^2 E_c / (R_A + R_B)``,
  ``r = min(R_A, R_B)`` (against a wall ``R_B = 0``: ``k_n = pi R_A E_c``),
  coefficient ``modulus`` ``E_c`` (Pa);
* tangential ``linear`` (code 0): shear spring of stiffness ``ks`` (N/m) in
  Eq. 9, Coulomb slider ``|F_s| <= mu F_n`` (Eq. 10), coefficients ``ks``,
  ``mu`` (-);
* tangential ``linear_ratio`` (code 1): ``k_s = k_n
  / k*`` (Eq. 14), coefficients ``stiffness_ratio`` ``k*`` (-), ``mu``;
* damping ``critical_ratio`` (code 0): dashpots of Eqs. 11-12,
  ``c_n = 2 beta_n sqrt(m_c k_n)``, ``c_s = 2 beta_s sqrt(m_c k_s)`` (N s/m),
  coefficients ``beta_n``, ``beta_s`` (critical damping ratios, -).  The
  normal restitution is ``e = exp(-beta_n pi / sqrt(1 - beta_n^2))`` and
  the contact lasts ``t_c = pi / (omega_n sqrt(1 - beta_n^2))``,
  ``omega_n = sqrt(k_n / m_c)``.

The shear spring's history is its force (N): it is rotated with the contact
frame and incremented by ``-k_s v_t dt`` each step, never rescaled.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb

from ..errors import DemInputError
from .base import (DAMPING, LAW_DAMPING_C, LAW_NORMAL_C, LAW_TANGENTIAL_C, NORMAL, ROLLING, TANGENTIAL,
                   Coefficient, SubModel, geometric, restitution, series)
from .registry import build_row
from .rolling import check_rolling, rolling_part


@nb.njit(inline="always")
def _kn(table, a, b, ra, rb, reff, delta, hist, hrow, h):
    kn = table[a, b, LAW_NORMAL_C]
    return kn * delta, kn


@nb.njit(inline="always")
def _kn_energy(table, a, b, ra, rb, reff, fn):
    kn = table[a, b, LAW_NORMAL_C]
    return 0.5 * fn * fn / kn, kn, fn / kn


@nb.njit(inline="always")
def _modulus_kn(table, a, b, ra, rb):
    rmin = ra if rb <= 0.0 else min(ra, rb)
    return math.pi * rmin * rmin * table[a, b, LAW_NORMAL_C] / (ra + rb)


@nb.njit(inline="always")
def _modulus(table, a, b, ra, rb, reff, delta, hist, hrow, h):
    kn = _modulus_kn(table, a, b, ra, rb)
    return kn * delta, kn


@nb.njit(inline="always")
def _modulus_energy(table, a, b, ra, rb, reff, fn):
    kn = _modulus_kn(table, a, b, ra, rb)
    return 0.5 * fn * fn / kn, kn, fn / kn


@nb.njit(inline="always")
def _ks(table, a, b, reff, delta, kn, hist, hrow, h):
    return table[a, b, LAW_TANGENTIAL_C], table[a, b, LAW_TANGENTIAL_C + 1], False


@nb.njit(inline="always")
def _ks_stored(table, a, b, reff, delta, kn, hist, hrow, h):
    return False, table[a, b, LAW_TANGENTIAL_C]


@nb.njit(inline="always")
def _ks_ratio(table, a, b, reff, delta, kn, hist, hrow, h):
    return kn / table[a, b, LAW_TANGENTIAL_C], table[a, b, LAW_TANGENTIAL_C + 1], False


@nb.njit(inline="always")
def _ks_ratio_stored(table, a, b, reff, delta, kn, hist, hrow, h):
    return False, kn / table[a, b, LAW_TANGENTIAL_C]


@nb.njit(inline="always")
def _critical_ratio(table, a, b, mc, kn, ks):
    return (2.0 * table[a, b, LAW_DAMPING_C] * math.sqrt(mc * kn),
            2.0 * table[a, b, LAW_DAMPING_C + 1] * math.sqrt(mc * ks))


def _mix_ratio(row_ii, row_jj):
    """``k* = k_n/k_s`` of two springs in series each: with normal stiffness
    scales ``E_i`` (the normal sub-model's first coefficient), ``k_s,ij`` is
    the series value of ``E_i/k*_i`` and ``E_j/k*_j``, so
    ``k*_ij = (E_i k*_j + E_j k*_i) / (E_i + E_j)``."""
    ei, ej = row_ii[LAW_NORMAL_C], row_jj[LAW_NORMAL_C]
    ki, kj = row_ii[LAW_TANGENTIAL_C], row_jj[LAW_TANGENTIAL_C]
    return [(ei * kj + ej * ki) / (ei + ej),
            geometric(row_ii[LAW_TANGENTIAL_C + 1], row_jj[LAW_TANGENTIAL_C + 1])]


MU = Coefficient("mu", "-", "Coulomb friction coefficient (Eq. 10)", geometric)

SUBMODELS = (
    SubModel(NORMAL, "linear", 0,
             (Coefficient("kn", "N/m", "normal stiffness (Eq. 8)", series),), 0,
             {"force": _kn, "energy": _kn_energy}),
    SubModel(NORMAL, "linear_modulus", 1,
             (Coefficient("modulus", "Pa", "effective contact modulus E_c (Eq. 13)", series),), 0,
             {"force": _modulus, "energy": _modulus_energy}),
    SubModel(TANGENTIAL, "linear", 0,
             (Coefficient("ks", "N/m", "shear stiffness (Eq. 9)", series), MU), 3,
             {"stiffness": _ks, "stored": _ks_stored}),
    SubModel(TANGENTIAL, "linear_ratio", 1,
             (Coefficient("stiffness_ratio", "-", "k* = k_n/k_s (Eq. 14)"), MU), 3,
             {"stiffness": _ks_ratio, "stored": _ks_ratio_stored}, mix=_mix_ratio),
    SubModel(DAMPING, "critical_ratio", 0,
             (Coefficient("beta_n", "-", "normal critical damping ratio (Eq. 11)", restitution),
              Coefficient("beta_s", "-", "shear critical damping ratio (Eq. 12)", restitution)), 0,
             {"coefficients": _critical_ratio}),
)


@dataclass(frozen=True)
class ContactLaw:
    """Linear contact law between two materials (Eqs. 8-14).

    Give either ``kn`` (and ``ks``) in N/m, or ``modulus`` ``E_c`` in Pa with
    ``stiffness_ratio`` ``k* = kn/ks`` (Eqs. 13-14).

    Parameters
    ----------
    kn, ks : float, optional
        Normal and shear contact stiffness (N/m).  ``ks`` defaults to ``kn``.
    mu : float
        Coulomb friction coefficient (Eq. 10).
    beta_n, beta_s : float
        Critical damping ratios of the normal and shear dashpots (Eqs. 11-12),
        ``0 <= beta < 1``.
    modulus : float, optional
        Effective contact modulus ``E_c`` (Pa), Eq. 13.
    stiffness_ratio : float
        ``k*`` of Eq. 14 (used with ``modulus``).
    mu_r : float
        Rolling friction coefficient (0 disables rolling resistance).
    rolling_stiffness_factor : float
        ``k_r = factor * k_s * R_eff^2``.
    """

    kn: float | None = None
    ks: float | None = None
    mu: float = 0.5
    beta_n: float = 0.0
    beta_s: float = 0.0
    modulus: float | None = None
    stiffness_ratio: float = 1.0
    mu_r: float = 0.0
    rolling_stiffness_factor: float = 1.0

    def __post_init__(self):
        if (self.kn is None) == (self.modulus is None):
            raise DemInputError("give exactly one of kn or modulus", key="ContactLaw")
        for name in ("kn", "ks", "modulus"):
            val = getattr(self, name)
            if val is not None and not (math.isfinite(val) and val > 0):
                raise DemInputError(f"must be a positive finite number, got {val!r}", key=name)
        if not (self.stiffness_ratio > 0 and math.isfinite(self.stiffness_ratio)):
            raise DemInputError("must be positive", key="stiffness_ratio")
        if not (math.isfinite(self.mu) and self.mu >= 0):
            raise DemInputError(f"must be >= 0, got {self.mu!r}", key="mu")
        for name in ("beta_n", "beta_s"):
            val = getattr(self, name)
            if not (0.0 <= val < 1.0):
                raise DemInputError(f"critical damping ratio must be in [0, 1), got {val!r}", key=name)
        check_rolling(self.mu_r, self.rolling_stiffness_factor)

    def parts(self) -> dict:
        """The law as one sub-model per kind with its coefficients."""
        if self.modulus is not None:
            normal = ("linear_modulus", {"modulus": self.modulus})
            tangential = ("linear_ratio", {"stiffness_ratio": self.stiffness_ratio, "mu": self.mu})
        else:
            normal = ("linear", {"kn": self.kn})
            tangential = ("linear", {"ks": self.kn if self.ks is None else self.ks, "mu": self.mu})
        return {NORMAL: normal, TANGENTIAL: tangential,
                DAMPING: ("critical_ratio", {"beta_n": self.beta_n, "beta_s": self.beta_s}),
                ROLLING: rolling_part(self.mu_r, self.rolling_stiffness_factor)}

    def row(self):
        """The law as one row of the contact table."""
        return build_row(self.parts())


LAWS = {"linear": ContactLaw}


def stiffness_from_modulus(modulus: float, radius_a: float, radius_b: float,
                           stiffness_ratio: float) -> tuple[float, float]:
    """Eqs. 13-14: ``kn = pi r^2 E_c / (R_A + R_B)``, ``ks = kn / k*``.

    ``radius_b = 0`` means a wall (``kn = pi R_A E_c``).  Radii in m, modulus
    in Pa; returns (kn, ks) in N/m.
    """
    r = radius_a if radius_b <= 0 else min(radius_a, radius_b)
    kn = math.pi * r * r * modulus / (radius_a + max(radius_b, 0.0))
    return kn, kn / stiffness_ratio
