"""Rigid clumps: multi-sphere bodies (e.g. 34-ball ballast stones).

A clump is a rigid union of overlapping spheres.  Its mass properties are
those of the *union* (overlaps counted once), per unit density:

* volume ``V = integral over union dV`` (m^3),
* centre of mass ``c = (1/V) integral x dV`` (m),
* inertia tensor about ``c``:
  ``I/rho = integral (|r|^2 1 - r r^T) dV`` with ``r = x - c`` (m^5).

When no two spheres overlap the integrals are exact sums
(``I_k = 2/5 m_k R_k^2 1 + m_k (|d_k|^2 1 - d_k d_k^T)``, parallel axes).
Otherwise they are evaluated by midpoint voxel integration of the union on a
regular grid (deterministic; error decreasing as ``resolution^-2`` for smooth
parts, about 1e-3 relative at the default resolution).

The template stores its spheres in the *principal* frame (inertia diagonal,
``I_1 <= I_2 <= I_3``) centred on the centre of mass, plus the rotation
``frame`` from the principal frame to the frame in which the user gave the
sphere centres, so orientations passed to
:meth:`dem_core.Simulation.add_clumps` refer to the user's frame.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from .errors import DemInputError
from .quaternion import quat_from_matrix


@dataclass(frozen=True)
class ClumpTemplate:
    """Mass properties of a clump shape per unit density.

    Attributes
    ----------
    local_centers : (n, 3) array
        Sphere centres in the principal frame, relative to the centre of mass (m).
    radii : (n,) array
        Sphere radii (m).
    volume : float
        Volume of the union (m^3).
    principal_inertia : (3,) array
        Principal moments per unit density, ascending (m^5).
    frame : (3, 3) array
        Columns: principal axes expressed in the input frame.
    frame_quat : (4,) array
        Quaternion of ``frame``.
    com_input : (3,) array
        Centre of mass in the input frame (m).
    inertia_input : (3, 3) array
        Inertia tensor per unit density about the centre of mass, input frame.
    method : str
        ``"exact"`` (no overlaps) or ``"voxel"``.
    """

    local_centers: np.ndarray
    radii: np.ndarray
    volume: float
    principal_inertia: np.ndarray
    frame: np.ndarray
    frame_quat: np.ndarray
    com_input: np.ndarray
    inertia_input: np.ndarray
    method: str

    @property
    def n_spheres(self) -> int:
        return len(self.radii)

    @property
    def bounding_radius(self) -> float:
        """Radius of the sphere about the centre of mass enclosing the clump (m)."""
        return float(np.max(np.linalg.norm(self.local_centers, axis=1) + self.radii))

    def mass(self, density: float) -> float:
        return self.volume * density


@nb.njit(cache=True)
def _voxel_moments(centers, radii, lo, h, n):
    # Midpoint rule over an n[0] x n[1] x n[2] grid of cells of side h.
    vol = 0.0
    m1 = np.zeros(3)
    m2 = np.zeros((3, 3))
    r2 = radii * radii
    ns = len(radii)
    for a in range(n[0]):
        x = lo[0] + (a + 0.5) * h
        for b in range(n[1]):
            y = lo[1] + (b + 0.5) * h
            for c in range(n[2]):
                z = lo[2] + (c + 0.5) * h
                inside = False
                for s in range(ns):
                    dx = x - centers[s, 0]
                    dy = y - centers[s, 1]
                    dz = z - centers[s, 2]
                    if dx * dx + dy * dy + dz * dz <= r2[s]:
                        inside = True
                        break
                if inside:
                    vol += 1.0
                    m1[0] += x
                    m1[1] += y
                    m1[2] += z
                    m2[0, 0] += x * x
                    m2[0, 1] += x * y
                    m2[0, 2] += x * z
                    m2[1, 1] += y * y
                    m2[1, 2] += y * z
                    m2[2, 2] += z * z
    dv = h * h * h
    m2[1, 0] = m2[0, 1]
    m2[2, 0] = m2[0, 2]
    m2[2, 1] = m2[1, 2]
    return vol * dv, m1 * dv, m2 * dv


def _overlapping(centers: np.ndarray, radii: np.ndarray) -> bool:
    d = np.linalg.norm(centers[:, None, :] - centers[None, :, :], axis=2)
    rs = radii[:, None] + radii[None, :]
    np.fill_diagonal(d, np.inf)
    return bool(np.any(d < rs))


def union_mass_properties(centers, radii, resolution: int = 160):
    """Volume, centre of mass and inertia tensor (about the centre of mass) of
    a union of spheres, per unit density.

    Parameters
    ----------
    centers : (n, 3) array_like
        Sphere centres (m).
    radii : (n,) array_like
        Sphere radii (m).
    resolution : int
        Voxels along the largest extent of the bounding box when the spheres
        overlap.

    Returns
    -------
    volume (m^3), com (3,) (m), inertia (3, 3) (m^5), method ("exact"/"voxel")
    """
    centers = np.ascontiguousarray(np.atleast_2d(np.asarray(centers, dtype=float)))
    radii = np.ascontiguousarray(np.atleast_1d(np.asarray(radii, dtype=float)))
    if centers.shape[1] != 3 or len(centers) != len(radii) or len(radii) == 0:
        raise DemInputError("centers must be (n, 3) and radii (n,) with n >= 1", key="clump")
    if np.any(~np.isfinite(centers)) or np.any(~(radii > 0)):
        raise DemInputError("centres must be finite and radii positive", key="clump")
    if not _overlapping(centers, radii):
        vols = 4.0 / 3.0 * math.pi * radii ** 3
        vol = vols.sum()
        com = (vols[:, None] * centers).sum(axis=0) / vol
        inertia = np.zeros((3, 3))
        for v, c, r in zip(vols, centers, radii):
            d = c - com
            inertia += 0.4 * v * r * r * np.eye(3) + v * (d @ d * np.eye(3) - np.outer(d, d))
        return float(vol), com, inertia, "exact"
    lo = (centers - radii[:, None]).min(axis=0)
    hi = (centers + radii[:, None]).max(axis=0)
    h = float((hi - lo).max()) / int(resolution)
    n = np.ceil((hi - lo) / h).astype(np.int64)
    vol, m1, m2 = _voxel_moments(centers, radii, lo, h, n)
    com = m1 / vol
    second = m2 - vol * np.outer(com, com)   # integral r r^T about the com
    inertia = np.trace(second) * np.eye(3) - second
    return float(vol), com, inertia, "voxel"


def clump_template(centers, radii, resolution: int = 160) -> ClumpTemplate:
    """Build a :class:`ClumpTemplate` from sphere centres and radii (m).

    Mass properties of the union (see module docstring); the spheres are
    re-expressed in the principal frame about the centre of mass.
    """
    centers = np.asarray(centers, dtype=float)
    radii = np.asarray(radii, dtype=float)
    vol, com, inertia, method = union_mass_properties(centers, radii, resolution)
    evals, evecs = np.linalg.eigh(inertia)
    if np.linalg.det(evecs) < 0:
        evecs[:, 2] = -evecs[:, 2]
    local = (np.atleast_2d(centers) - com) @ evecs
    return ClumpTemplate(
        local_centers=np.ascontiguousarray(local),
        radii=np.ascontiguousarray(np.atleast_1d(radii).copy()),
        volume=vol,
        principal_inertia=evals.copy(),
        frame=evecs.copy(),
        frame_quat=quat_from_matrix(evecs),
        com_input=com,
        inertia_input=inertia,
        method=method,
    )


def ballast_stone_template(size: float = 0.04, n_spheres: int = 34,
                           aspect=(1.0, 0.75, 0.55), seed: int = 0,
                           resolution: int = 120) -> ClumpTemplate:
    """An irregular ballast-stone clump of ``n_spheres`` overlapping spheres.

    Sphere centres are drawn (seeded) inside an ellipsoid of semi-axes
    ``size/2 * aspect``; each radius is the distance from its centre to the
    ellipsoid surface (approximated along the shortest axis), bounded below,
    so that the union fills an angular, flattened stone of overall length
    ``size`` (m), as in the multi-ball filling of a scanned stone.
    """
    if n_spheres < 1 or size <= 0:
        raise DemInputError("need n_spheres >= 1 and size > 0", key="ballast_stone_template")
    rng = np.random.default_rng(seed)
    semi = 0.5 * size * np.asarray(aspect, dtype=float)
    cmin = semi.min()
    centers, radii = [], []
    while len(centers) < n_spheres:
        p = rng.uniform(-1, 1, 3)
        rho = float(np.sqrt(np.sum(p * p)))
        if rho > 0.8:
            continue
        centers.append(p * semi)
        radii.append(max(0.3 * cmin, (1.0 - rho) * cmin))
    return clump_template(np.array(centers), np.array(radii), resolution=resolution)
