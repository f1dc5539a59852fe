"""Materials and the pairwise contact-law table (paper Section 4.2, Eqs. 8-14).

A :class:`Material` is a named solid with a density (kg/m^3).  The contact
between two materials is a law made of four sub-models (normal, tangential,
damping, rolling; :mod:`dem_core.laws`), each chosen by an integer code:

* ``"linear"`` (:class:`ContactLaw`): the paper's spring-dashpot-slider,
  normal spring ``F_n = k_n x_n`` (Eq. 8), incremental shear spring
  ``F_s = (F_s)_0 - k_s dx_s`` (Eq. 9), Coulomb slider ``|F_s| <= mu F_n``
  (Eq. 10), dashpots ``F^d = 2 beta sqrt(m_c k) d(delta)/dt`` (Eqs. 11-12,
  ``m_c = m_A m_B/(m_A + m_B)``, ``m_A`` against a wall), stiffness given or
  from an effective modulus, ``k_n = pi r^2 E_c/(R_A + R_B)``,
  ``k_s = k_n/k*`` (Eqs. 13-14);
* ``"hertz_mindlin"`` (:mod:`dem_core.laws.hertz_mindlin`): Hertz normal
  force with Tsuji-type damping, Mindlin no-slip tangential spring;
* either with optional rolling resistance (elastic-plastic spring
  ``k_r = f k_s R_eff^2`` limited to ``mu_r R_eff F_n``).

The laws are stored in a dense table indexed by the two material ids,
``table[a, b, :]`` (symmetric, float): ``LAW_DEFINED``, the four sub-model
codes ``LAW_NORMAL``, ``LAW_TANGENTIAL``, ``LAW_DAMPING``, ``LAW_ROLLING``,
then ``NCOEF`` coefficients per kind from ``LAW_NORMAL_C``,
``LAW_TANGENTIAL_C``, ``LAW_DAMPING_C``, ``LAW_ROLLING_C``
(:mod:`dem_core.laws.base`).  A numba kernel reads a contact's law with two
integer look-ups and dispatches on the codes.  A pair left unset takes the
default mixing rule from the two like-pair laws
(:mod:`dem_core.laws.registry`).
"""
from __future__ import annotations

from dataclasses import dataclass

from .laws.base import (LAW_DAMPING, LAW_DAMPING_C, LAW_DEFINED, LAW_NCOL, LAW_NORMAL,  # noqa: F401
                        LAW_NORMAL_C, LAW_ROLLING, LAW_ROLLING_C, LAW_TANGENTIAL, LAW_TANGENTIAL_C,
                        NCOEF, damping_from_restitution, restitution_from_damping)
from .laws.linear import ContactLaw, stiffness_from_modulus  # noqa: F401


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
