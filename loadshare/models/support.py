"""Support laws: the force a sleeper support returns for a rail-seat deflection.

A support law maps the vertical deflection ``w_i`` (m, positive downward) of
the rail at each support node ``i`` to the upward reaction ``F_i(w_i)`` (N)
and its tangent ``dF_i/dw_i`` (N/m).  The discretely supported rail
(:mod:`loadshare.models.discrete`) accepts any object with

* ``linear`` (bool): ``True`` when ``F = k w`` for constant ``k`` (the rail's
  compliance is then precomputed once and passages are superposed);
* ``stiffness`` (n,) N/m: the linear (or initial tangent) stiffness;
* ``force(w)`` and ``tangent(w)`` on arrays ``(..., n)``.

Railpad and ballast act in series: ``k = 1 / (1/k_pad + 1/k_ballast)``.
"""
from __future__ import annotations

import numpy as np

from loadshare.models.base import check_positive
from loadshare.sharing.ratios import RatioInputError

__all__ = ["series_stiffness", "LinearSupport", "GapSupport"]


def series_stiffness(k_pad, k_ballast) -> np.ndarray:
    """Railpad and ballast springs in series, N/m: 1 / (1/k_pad + 1/k_ballast)."""
    kp = check_positive("railpad stiffness k_pad", k_pad)
    kb = check_positive("ballast stiffness k_ballast", k_ballast)
    return 1.0 / (1.0 / kp + 1.0 / kb)


class LinearSupport:
    """F_i = k_i w_i, one spring per sleeper (N/m per rail seat)."""

    linear = True

    def __init__(self, stiffness):
        self.stiffness = check_positive("support stiffness", np.atleast_1d(stiffness))

    def force(self, w):
        return self.stiffness * np.asarray(w, dtype=float)

    def tangent(self, w):
        return np.broadcast_to(self.stiffness, np.shape(w)).copy()

    def with_stiffness(self, stiffness) -> "LinearSupport":
        return LinearSupport(stiffness)


class GapSupport:
    """Voided (hanging) sleepers: no reaction until the gap closes.

        F_i = k_i · max(w_i − g_i, 0)     where g_i > 0  (voided)
        F_i = k_i · w_i                   where g_i = 0  (in contact)

    ``g_i`` (m, >= 0) is the void under support ``i``.  A sleeper in contact
    stays bilateral like :class:`LinearSupport` (its ballast is preloaded by
    the track's weight), a voided one neither pushes before its gap closes
    nor pulls.  The tangent at ``w = g`` is taken as ``k`` so that Newton's
    method closes a gap from either side.  Without any void the law is
    linear and is solved as such."""

    def __init__(self, stiffness, gap):
        self.stiffness = check_positive("support stiffness", np.atleast_1d(stiffness))
        self.gap = check_positive("gap", np.broadcast_to(np.asarray(gap, dtype=float), self.stiffness.shape),
                                  allow_zero=True).copy()
        self.voided = self.gap > 0
        self.linear = not bool(np.any(self.voided))

    def force(self, w):
        w = np.asarray(w, dtype=float)
        return self.stiffness * np.where(self.voided, np.clip(w - self.gap, 0.0, None), w)

    def tangent(self, w):
        w = np.asarray(w, dtype=float)
        return np.where(self.voided & (w < self.gap), 0.0, self.stiffness)

    def with_stiffness(self, stiffness) -> "GapSupport":
        return GapSupport(stiffness, self.gap)


def check_support(law, n: int):
    """Raise if ``law`` is not a support law for ``n`` nodes."""
    for attr in ("linear", "stiffness", "force", "tangent"):
        if not hasattr(law, attr):
            raise RatioInputError(f"support law {type(law).__name__} lacks '{attr}'")
    if np.shape(law.stiffness) != (n,):
        raise RatioInputError(f"support law has {np.size(law.stiffness)} stiffnesses for {n} sleepers")
