"""Materials and pairwise contact laws (paper Section 4.2, Eqs. 8-14).

A :class:`Material` is a named solid with a density (kg/m^3).  The contact
between two materials is described by a :class:`ContactLaw` (the linear
spring-dashpot-slider model):

* normal spring, Eq. 8:          ``F_n^l = k_n x_n``                 (N)
* incremental shear spring, Eq. 9: ``F_s^l = (F_s^l)_0 - k_s dx_s``  (N)
* Coulomb slider, Eq. 10:        ``|F_s| <= mu F_n``
* normal / shear dashpots, Eqs. 11-12: ``F^d = 2 beta sqrt(m_c k) d(delta)/dt``
  with ``m_c = m_A m_B / (m_A + m_B)`` (kg) the effective inertial mass
  (``m_c = m_A`` against a wall),
* stiffness from an effective modulus, Eqs. 13-14:
  ``k_n = pi r^2 E_c / (R_A + R_B)``, ``r = min(R_A, R_B)``, ``k_s = k_n / k*``
  (against a wall ``R_B`` is taken as 0, i.e. ``k_n = pi R_A E_c``),
* optional rolling resistance of the elastic-plastic spring type:
  rolling spring ``k_r = k_s R_eff^2`` (N m/rad) on the relative rolling
  rotation, limited to ``|M_r| <= mu_r R_eff F_n``,
  ``R_eff = R_A R_B / (R_A + R_B)`` (``R_A`` against a wall).

The laws are stored in a dense table indexed by the two material ids,
``table[a, b, :]`` (symmetric), so that the numba kernels read a contact's
parameters with two integer look-ups.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import DemInputError

# Column layout of the contact table (shared with the kernels).
LAW_MODE = 0      # 0: kn, ks given; 1: from modulus (Eqs. 13-14)
LAW_KN = 1        # N/m
LAW_KS = 2        # N/m
LAW_EC = 3        # Pa
LAW_KSTAR = 4     # kn/ks (-)
LAW_MU = 5        # sliding friction coefficient (-)
LAW_BETA_N = 6    # normal critical damping ratio (-)
LAW_BETA_S = 7    # shear critical damping ratio (-)
LAW_MU_R = 8      # rolling friction coefficient (-)
LAW_KR_FACTOR = 9  # k_r = factor * k_s R_eff^2
LAW_DEFINED = 10  # 1 once set
LAW_NCOL = 11


@dataclass(frozen=True)
class Material:
    """A solid material.

    Parameters
    ----------
    name : str
        Label (``"ballast"``, ``"sand"``, ``"steel"``...).
    density : float
        Density in kg/m^3 (walls may use any positive value).
    id : int
        Index in the simulation's material table, assigned by
        :meth:`dem_core.Simulation.add_material`.
    """

    name: str
    density: float
    id: int = -1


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
        for name in ("mu", "mu_r"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0):
                raise DemInputError(f"must be >= 0, got {val!r}", key=name)
        for name in ("beta_n", "beta_s"):
            val = getattr(self, name)
            if not (0.0 <= val < 1.0):
                raise DemInputError(f"critical damping ratio must be in [0, 1), got {val!r}", key=name)
        if not self.rolling_stiffness_factor > 0:
            raise DemInputError("must be positive", key="rolling_stiffness_factor")

    def row(self) -> np.ndarray:
        """The law as one row of the contact table (see module constants)."""
        out = np.zeros(LAW_NCOL)
        if self.modulus is not None:
            out[LAW_MODE] = 1.0
            out[LAW_EC] = self.modulus
            out[LAW_KSTAR] = self.stiffness_ratio
        else:
            out[LAW_KN] = self.kn
            out[LAW_KS] = self.kn if self.ks is None else self.ks
        out[LAW_MU] = self.mu
        out[LAW_BETA_N] = self.beta_n
        out[LAW_BETA_S] = self.beta_s
        out[LAW_MU_R] = self.mu_r
        out[LAW_KR_FACTOR] = self.rolling_stiffness_factor
        out[LAW_DEFINED] = 1.0
        return out


def stiffness_from_modulus(modulus: float, radius_a: float, radius_b: float,
                           stiffness_ratio: float) -> tuple[float, float]:
    """Eqs. 13-14: ``kn = pi r^2 E_c / (R_A + R_B)``, ``ks = kn / k*``.

    ``radius_b = 0`` means a wall (``kn = pi R_A E_c``).  Radii in m, modulus
    in Pa; returns (kn, ks) in N/m.
    """
    r = radius_a if radius_b <= 0 else min(radius_a, radius_b)
    kn = math.pi * r * r * modulus / (radius_a + max(radius_b, 0.0))
    return kn, kn / stiffness_ratio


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
