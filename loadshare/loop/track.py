"""Rail on discrete sleeper supports, condensed to the sleeper displacements.

The track is one Euler-Bernoulli beam of bending stiffness ``EI`` [N m^2]
(both rails together) resting on point supports at the sleepers
``x_k`` [m], one support spring ``k_k`` [N/m] per sleeper (both rail seats
together).  Quasi-static equilibrium, with the beam condensed onto the
vertical displacement ``w_k`` of the rail above each sleeper:

    S w + R(w) = T(x)^T P                                          (1)

``S`` is the beam's stiffness condensed onto the sleeper DOFs (Hermite
cubic elements between and at the sleepers, every other DOF statically
condensed), ``T(x)`` is the load transfer row of a unit point load at ``x``
(the exact share of the condensed beam's nodal load; it sums to 1), ``P``
the axle load [N].  For linear supports ``R = K w`` with ``K = diag(k)``:

    w = F T^T P,   F = (S + K)^{-1}        (flexibility, m/N)       (2)

and the influence line of sleeper ``k`` for a unit load at ``x`` is
``G_k(x) = [T(x) F]_k``.  The support reaction is ``R_k = k_k w_k`` and the
reactions of one unit load sum to one (vertical equilibrium; tested).

A support law that departs from linear at a few sleepers ``V`` is written
as the *deficit* ``D_v(w_v) = k_v w_v - R_v(w_v)`` and (1) becomes

    w = w_lin + F[:, V] D_V(w_V)                                    (3)

a small nonlinear system in ``w_V`` only (Woodbury), solved per time sample.
The sleeper is taken rigidly fastened to the rail, so the sleeper
displacement is ``w_k`` (rail pad compliance lumped into ``k_k``).
"""
from __future__ import annotations

import numpy as np

#: second moment of area of one rail [m^4]
RAIL_I_M4 = {"CHN60N": 3.217e-5, "CHN60": 3.217e-5, "60": 3.217e-5, "UIC60": 3.055e-5,
             "60E1": 3.038e-5, "CHN50": 2.037e-5, "50": 2.037e-5, "CHN75": 4.489e-5}
RAIL_E_PA = 2.06e11


def track_bending_stiffness(rail: str | None) -> float:
    """Bending stiffness of the two rails of a track, ``2 E I`` [N m^2].

    Unknown rail names fall back to the 60 kg/m rail (CHN60N).
    """
    key = (rail or "").upper().replace(" ", "").replace("KG", "")
    return 2.0 * RAIL_E_PA * RAIL_I_M4.get(key, RAIL_I_M4["CHN60N"])


def CondensedBeam(x_sleeper_m, EI: float, elements_per_bay: int = 4, grid_per_bay: int = 24):
    """The track on the sleeper grid ``x_sleeper_m`` [m], condensed onto the sleepers.

    The one discretely supported rail of the package
    (:class:`loadshare.models.DiscreteRail`, equations above), built for
    the two rails together (``EI`` [N m^2]) with ``elements_per_bay``
    beam elements per bay and the influence tabulated at ``grid_per_bay``
    load positions per bay (:meth:`~loadshare.models.DiscreteRail.condense`).
    """
    from loadshare.models.discrete import DiscreteRail

    return DiscreteRail(x_sleeper_m, EI).condense(elements_per_bay, grid_per_bay)
