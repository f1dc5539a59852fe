"""Initial particle arrangements (positions only; m).

* :func:`cubic_lattice` - simple cubic lattice of spacing ``2 R (1 + gap)``
  filling a box, optionally jittered (seeded);
* :func:`random_nonoverlapping` - random sequential addition of spheres in a
  box (seeded), rejecting overlaps; for loose initial states that are then
  settled under gravity.
"""
from __future__ import annotations

import numpy as np

from .errors import DemInputError


def cubic_lattice(box_min, box_max, radius, gap=0.0, jitter=0.0, seed=0, max_count=None):
    """Centres of a simple cubic lattice inside ``[box_min, box_max]``
    (spheres fully inside), spacing ``2 radius (1 + gap)``; each centre is
    moved by a uniform random offset of at most ``jitter * radius``."""
    lo = np.asarray(box_min, dtype=float) + radius * (1 + jitter)
    hi = np.asarray(box_max, dtype=float) - radius * (1 + jitter)
    if radius <= 0 or np.any(hi < lo):
        raise DemInputError("box too small for the radius", key="cubic_lattice")
    a = 2.0 * radius * (1.0 + gap)
    axes = [lo[d] + a * np.arange(int(np.floor((hi[d] - lo[d]) / a + 1e-9)) + 1) for d in range(3)]
    # z slowest so that truncating with max_count keeps the lowest layers
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    if max_count is not None:
        pts = pts[:max_count]
    if jitter > 0:
        rng = np.random.default_rng(seed)
        pts = pts + rng.uniform(-jitter * radius, jitter * radius, pts.shape)
    return np.ascontiguousarray(pts)


def random_nonoverlapping(box_min, box_max, radii, seed=0, max_tries=2000):
    """Random positions for spheres of ``radii`` (array, m) in the box, no
    overlaps (random sequential addition, larger spheres first)."""
    radii = np.asarray(radii, dtype=float)
    lo = np.asarray(box_min, dtype=float)
    hi = np.asarray(box_max, dtype=float)
    rng = np.random.default_rng(seed)
    order = np.argsort(-radii, kind="stable")
    pos = np.zeros((len(radii), 3))
    placed = []
    for idx in order:
        r = radii[idx]
        for _ in range(max_tries):
            p = rng.uniform(lo + r, hi - r)
            if not placed:
                break
            q = pos[placed]
            if np.all(np.sum((q - p) ** 2, axis=1) >= (radii[placed] + r) ** 2):
                break
        else:
            raise DemInputError("could not place all spheres: box too full", key="random_nonoverlapping")
        pos[idx] = p
        placed.append(idx)
    return pos


def slab_porosity(positions, radii, box_min, box_max, z0, z1) -> float:
    """Porosity (-) of the slab ``z0 <= z <= z1`` of the box ``[box_min,
    box_max]`` (m): one minus the solid volume inside the slab over the slab
    volume.  Each sphere's part in the slab is exact (spherical caps,
    ``V = pi h^2 (3 R - h) / 3`` for a cap of height ``h``); the spheres are
    taken as inside the box laterally (they are, between walls).  Keep the
    slab a few radii from the floor and the free surface, where the packing
    is not yet the bulk's."""
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    lo, hi = np.asarray(box_min, dtype=float), np.asarray(box_max, dtype=float)
    if not z1 > z0:
        raise DemInputError("needs z1 > z0", key="slab_porosity")

    def below(z):
        """Volume of each sphere below height z."""
        h = np.clip(z - (x[:, 2] - r), 0.0, 2.0 * r)
        return np.pi * h * h * (3.0 * r - h) / 3.0

    solid = float(np.sum(below(z1) - below(z0)))
    return 1.0 - solid / ((hi[0] - lo[0]) * (hi[1] - lo[1]) * (z1 - z0))
