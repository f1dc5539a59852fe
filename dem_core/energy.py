"""Energy bookkeeping of the granular assembly (paper Eqs. 15-23).

Balance (Eq. 16, no breakage):

    W = dE_k + dE_g + dE_s + E_d + E_f

* ``W``   - boundary work: work done on the particles by moving walls and
  sleepers, ``sum (F_prev + F_new)/2 . dx_boundary`` per step (J);
* ``E_k`` - kinetic energy, translational ``m v^2/2`` plus rotational
  ``w.I.w/2`` (Eqs. 18-19);
* ``E_g`` - gravitational potential ``-sum m g . x`` (J);
* ``E_s`` - elastic strain energy, Eq. 17:
  ``sum (F_n^2/k_n + |F_s|^2/k_s)/2`` over all contacts (particle-particle
  and particle-wall) for the linear law (in general the normal sub-model's
  stored energy, e.g. Hertz ``2/5 F_n delta``), plus ``|M_r|^2/(2 k_r)`` of
  rolling springs;
* ``E_d`` - damping: contact dashpots (Eqs. 22-23, ``F^d . delta_dot dt``)
  and local damping (``-F_d . v dt``);
* ``E_f`` - friction: slip work (Eqs. 20-21), plus rolling-resistance slip.

Changes are taken from the state at the last :meth:`EnergyTracker.reset`.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .laws import HIST_ROLL, HIST_SHEAR, normal_energy, rolling_stiffness, tangential_stored
from .materials import LAW_NORMAL, LAW_ROLLING, LAW_TANGENTIAL


@nb.njit(cache=True, inline="always")
def _contact_energy(table, a, b, ra, rb, reff, fns, hist, hrow):
    """Eq. 17 for one contact: the normal sub-model's strain energy at the
    stored elastic force, ``|F_s|^2 / (2 k_s)`` with the shear force of the
    stored spring, and ``|M_r|^2 / (2 k_r)``."""
    e, kn, delta = normal_energy(table[a, b, LAW_NORMAL], table, a, b, ra, rb, reff, fns)
    xi, ks = tangential_stored(table[a, b, LAW_TANGENTIAL], table, a, b, reff, delta, kn,
                                 hist, hrow, HIST_SHEAR)
    if ks > 0.0:
        h2 = hist[hrow, HIST_SHEAR] ** 2 + hist[hrow, HIST_SHEAR + 1] ** 2 + hist[hrow, HIST_SHEAR + 2] ** 2
        e += 0.5 * h2 * ks if xi else 0.5 * h2 / ks
        kr, lim = rolling_stiffness(table[a, b, LAW_ROLLING], table, a, b, reff, ks)
        if kr > 0.0:
            e += 0.5 * (hist[hrow, HIST_ROLL] ** 2 + hist[hrow, HIST_ROLL + 1] ** 2
                        + hist[hrow, HIST_ROLL + 2] ** 2) / kr
    return e


@nb.njit(cache=True)
def strain_energy(r, mat, table, nb_start, nb_j, hist, pfn, bmat, whist, wfn):
    """Eq. 17 over pair and wall contacts (J)."""
    n = len(r)
    e = 0.0
    for i in range(n):
        for k in range(nb_start[i], nb_start[i + 1]):
            if pfn[k] == 0.0:
                continue
            j = nb_j[k]
            reff = r[i] * r[j] / (r[i] + r[j])
            e += _contact_energy(table, mat[i], mat[j], r[i], r[j], reff, pfn[k], hist, k)
        for b in range(len(bmat)):
            if wfn[i, b] == 0.0:
                continue
            e += _contact_energy(table, mat[i], bmat[b], r[i], 0.0, r[i], wfn[i, b], whist[i], b)
    return e


class EnergyTracker:
    """Energy components and the closure of the balance for a Simulation.

    Use ``sim.energy.components()`` for a dict (J) and
    ``sim.energy.balance_error()`` for the relative closure error.
    """

    KEYS = ("boundary_work", "kinetic", "gravitational", "strain", "dashpot",
            "local_damping", "friction", "rolling")

    def __init__(self, sim):
        self._sim = sim
        self._base = None

    def absolute(self) -> dict:
        """Current absolute values: state energies and cumulated work (J)."""
        s = self._sim
        acc = s._sum_dissipation()
        return {
            "boundary_work": float(np.sum(s._b["work"])),
            "kinetic": s.kinetic_energy(),
            "gravitational": s.potential_energy(),
            "strain": s.strain_energy(),
            "dashpot": acc[0],
            "friction": acc[1],
            "rolling": acc[2],
            "local_damping": acc[3],
        }

    def reset(self):
        """Take the current state as the reference for all changes."""
        self._base = self.absolute()

    def baseline_array(self) -> np.ndarray:
        if self._base is None:
            return np.full(len(self.KEYS), np.nan)
        return np.array([self._base[k] for k in self.KEYS])

    def set_baseline_array(self, arr):
        arr = np.asarray(arr, dtype=float)
        self._base = None if np.any(np.isnan(arr)) else dict(zip(self.KEYS, map(float, arr)))

    def components(self) -> dict:
        """Changes since :meth:`reset` (J); ``W`` is ``boundary_work``,
        ``dissipated`` the sum of dashpot, local damping, friction, rolling,
        ``residual`` = W - (all others)."""
        if self._base is None:
            self.reset()
        now = self.absolute()
        out = {k: now[k] - self._base[k] for k in self.KEYS}
        out["dissipated"] = out["dashpot"] + out["local_damping"] + out["friction"] + out["rolling"]
        out["residual"] = out["boundary_work"] - (out["kinetic"] + out["gravitational"]
                                                  + out["strain"] + out["dissipated"])
        return out

    def balance_error(self) -> float:
        """Relative closure error ``|residual| / input``, the input being the
        larger of ``|W|`` and the released gravitational energy ``|dE_g|``."""
        c = self.components()
        scale = max(abs(c["boundary_work"]), abs(c["gravitational"]))
        if scale == 0.0 or not math.isfinite(scale):
            return 0.0 if c["residual"] == 0.0 else math.inf
        return abs(c["residual"]) / scale
