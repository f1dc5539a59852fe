"""Rolling resistance sub-models.

* ``none`` (code 0): no rolling moment.
* ``elastic_plastic`` (code 1): a rolling spring on the relative rolling
  rotation (the tangential part of the relative angular velocity,
  integrated), kept as contact history like the shear spring:
  ``M_r <- M_r - k_r w_roll dt`` (N m), ``k_r = f k_s R_eff^2`` (N m/rad,
  ``k_s`` the shear stiffness of the step, ``f`` = ``stiffness_factor``),
  limited to ``|M_r| <= mu_r R_eff max(F_n, 0)``; slip beyond the limit is
  booked as rolling dissipation.  Coefficients ``mu_r`` (-),
  ``stiffness_factor`` (-).
"""
from __future__ import annotations

import math

import numba as nb

from ..errors import DemInputError
from .base import LAW_ROLLING_C, ROLLING, Coefficient, SubModel


@nb.njit(inline="always")
def _none(table, a, b, reff, ks):
    return 0.0, 0.0


@nb.njit(inline="always")
def _elastic_plastic(table, a, b, reff, ks):
    return (table[a, b, LAW_ROLLING_C + 1] * ks * reff * reff,
            table[a, b, LAW_ROLLING_C] * reff)


SUBMODELS = (
    SubModel(ROLLING, "none", 0, (), 0, {"stiffness": _none}),
    SubModel(ROLLING, "elastic_plastic", 1,
             (Coefficient("mu_r", "-", "rolling friction coefficient"),
              Coefficient("stiffness_factor", "-", "k_r = factor k_s R_eff^2")), 3,
             {"stiffness": _elastic_plastic}),
)


def rolling_part(mu_r: float, factor: float):
    """The rolling sub-model of a law preset: none when ``mu_r`` is 0."""
    if mu_r == 0.0:
        return "none", {}
    return "elastic_plastic", {"mu_r": mu_r, "stiffness_factor": factor}


def check_rolling(mu_r, factor):
    if not (math.isfinite(mu_r) and mu_r >= 0):
        raise DemInputError(f"must be >= 0, got {mu_r!r}", key="mu_r")
    if not (math.isfinite(factor) and factor > 0):
        raise DemInputError("must be positive", key="rolling_stiffness_factor")
