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
  and particle-wall), plus ``|M_r|^2/(2 k_r)`` of rolling springs;
* ``E_d`` - damping: contact dashpots (Eqs. 22-23, ``F^d . delta_dot dt``)
  and local damping (``-F_d . v dt``);
* ``E_f`` - friction: slip work (Eqs. 20-21), plus rolling-resistance slip.

Changes are taken from the state at the last :meth:`EnergyTracker.reset`.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .contact import stiffness
from .materials import LAW_KR_FACTOR, LAW_MU_R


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
            kn, ks = stiffness(table, mat[i], mat[j], r[i], r[j])
            e += 0.5 * pfn[k] * pfn[k] / kn
            e += 0.5 * (hist[k, 0] ** 2 + hist[k, 1] ** 2 + hist[k, 2] ** 2) / ks
            if table[mat[i], mat[j], LAW_MU_R] > 0.0:
                reff = r[i] * r[j] / (r[i] + r[j])
                kr = table[mat[i], mat[j], LAW_KR_FACTOR] * ks * reff * reff
                e += 0.5 * (hist[k, 3] ** 2 + hist[k, 4] ** 2 + hist[k, 5] ** 2) / kr
        for b in range(len(bmat)):
            if wfn[i, b] == 0.0:
                continue
            kn, ks = stiffness(table, mat[i], bmat[b], r[i], 0.0)
            e += 0.5 * wfn[i, b] * wfn[i, b] / kn
            e += 0.5 * (whist[i, b, 0] ** 2 + whist[i, b, 1] ** 2 + whist[i, b, 2] ** 2) / ks
            if table[mat[i], bmat[b], LAW_MU_R] > 0.0:
                kr = table[mat[i], bmat[b], LAW_KR_FACTOR] * ks * r[i] * r[i]
                e += 0.5 * (whist[i, b, 3] ** 2 + whist[i, b, 4] ** 2 + whist[i, b, 5] ** 2) / kr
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
