"""The analyses of the paper's Section 4.3 over a run's contacts and positions.

Pure functions over arrays (SI units: m, N); no simulation is needed, so
they work on any run that wrote contact snapshots
(:func:`dem_core.output.write_contact_snapshots`).

Contact forces (Section 4.3.1, Figs. 17-18)
-------------------------------------------
A contact between spheres ``i`` and ``j`` (``j = -1 - b`` for boundary
``b``) carries the force on ``i``, ``F = F_n + F_s`` (Eqs. 5-7): the
normal force ``F_n = (F.n) n`` and the tangential force ``F_s = F - F_n``.
Their magnitudes ``|F_n|``, ``|F_s|`` (N) are the samples of the PDFs of
Fig. 18a: ``p(f)`` with ``integral p(f) df = 1`` (histogram density, 1/N).

Coordination number (Fig. 18b)
------------------------------
``Z_p`` = the number of contacts of particle ``p``.  A clump (a ballast
stone of many balls) is one particle, as in the paper: its member spheres'
contacts with other bodies count for the clump, contacts inside a clump
do not exist, and by default two bodies touching at several balls count
once (``distinct=True``: ``Z`` = number of distinct touching bodies);
``distinct=False`` counts every ball-ball contact as the paper's software
lists them per ball pair.  Boundary contacts (walls, sleeper) are left out
unless ``include_boundaries``.  Statistics: mean, population variance
(``sum (Z - <Z>)^2 / N``), maximum and the distribution ``N(Z)``.

Displacement (Section 4.3.2, Figs. 19-20)
-----------------------------------------
``u_p = x_p(t_1) - x_p(t_0)`` (m) per particle, a clump's ``x`` being the
centroid of its balls (a rigid body, so its displacement is that of a
body-fixed point).  A section is the slab ``|x . e_a - c| <= t/2`` of
thickness ``t`` normal to axis ``a``; in it, the amplitude ``|u|`` and the
direction in the section plane, the angle of ``(u_h, u_z)`` from the
downward vertical, positive towards ``+h`` (the in-plane horizontal axis).
"""
from __future__ import annotations

import numpy as np

from loadshare.errors import InputError

AXES = {"x": 0, "y": 1, "z": 2}


def force_components(normal_force, shear_force) -> tuple[np.ndarray, np.ndarray]:
    """Magnitudes (N) of the normal and tangential contact forces, from
    their (m, 3) vectors (or (m,) magnitudes)."""
    def mag(v):
        v = np.asarray(v, dtype=float)
        return np.linalg.norm(v, axis=-1) if v.ndim == 2 else np.abs(v)
    fn, fs = mag(normal_force), mag(shear_force)
    if fn.shape != fs.shape:
        raise InputError(f"{fn.size} normal forces but {fs.size} tangential", key="shear_force")
    return fn, fs


def force_pdf(forces, bins: int = 30, upper: float | None = None) -> dict:
    """Probability density of contact-force magnitudes (Fig. 18a).

    Returns ``centres`` and ``edges`` (N), ``density`` (1/N) with
    ``sum(density * diff(edges)) = 1``, ``n`` samples, ``mean`` and ``max``
    (N).  Bins are equal, from 0 to ``upper`` (default the largest force)."""
    f = np.asarray(forces, dtype=float).reshape(-1)
    f = f[np.isfinite(f)]
    if f.size == 0:
        raise InputError("no contact forces to make a PDF of", key="forces")
    if int(bins) < 1:
        raise InputError("must be >= 1", key="bins")
    top = float(f.max()) if upper is None else float(upper)
    if not top > 0:
        top = 1.0
    density, edges = np.histogram(f, bins=int(bins), range=(0.0, top), density=True)
    return {"centres": 0.5 * (edges[1:] + edges[:-1]), "edges": edges, "density": density,
            "n": int(f.size), "mean": float(f.mean()), "max": float(f.max())}


def body_units(body, n_spheres: int | None = None) -> tuple[np.ndarray, int]:
    """Particle index of each sphere: clump ``c`` is particle ``c`` (in
    order), each free sphere (``body < 0``) a particle after the clumps.
    Returns ``(unit per sphere, number of particles)``."""
    if body is None:
        n = int(n_spheres)
        return np.arange(n), n
    body = np.asarray(body, dtype=np.int64).reshape(-1)
    clumps = np.unique(body[body >= 0])
    unit = np.empty(body.size, dtype=np.int64)
    unit[body >= 0] = np.searchsorted(clumps, body[body >= 0])
    free = np.nonzero(body < 0)[0]
    unit[free] = clumps.size + np.arange(free.size)
    return unit, int(clumps.size + free.size)


def coordination_numbers(i, j, n_spheres: int, body=None, *, distinct: bool = True,
                         include_boundaries: bool = False) -> np.ndarray:
    """Coordination number of each particle (clumps counted as one
    particle; see the module doc), ordered as :func:`body_units`.

    ``i``, ``j``: the contact list (sphere indices, ``j < 0`` a boundary)."""
    i = np.asarray(i, dtype=np.int64).reshape(-1)
    j = np.asarray(j, dtype=np.int64).reshape(-1)
    if i.size != j.size:
        raise InputError(f"i has {i.size} entries but j has {j.size}", key="j")
    if i.size and (i.min() < 0 or i.max() >= n_spheres or j.max() >= n_spheres):
        raise InputError(f"contact sphere index outside 0..{n_spheres - 1}", key="i")
    unit, n_units = body_units(body, n_spheres)
    pair = j >= 0
    a, b = unit[i[pair]], unit[j[pair]]
    keep = a != b
    a, b = a[keep], b[keep]
    if distinct:
        ab = np.unique(np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1), axis=0)
        a, b = ab[:, 0], ab[:, 1]
    z = np.bincount(a, minlength=n_units) + np.bincount(b, minlength=n_units)
    if include_boundaries:
        w = ~pair
        ub = np.stack([unit[i[w]], j[w]], axis=1)
        if distinct:
            ub = np.unique(ub, axis=0)
        z = z + np.bincount(ub[:, 0], minlength=n_units)
    return z.astype(np.int64)


def coordination_stats(z) -> dict:
    """Mean, population variance, maximum and distribution of coordination
    numbers ``z`` (Fig. 18b): ``values`` 0..max and ``count`` of particles
    with each, ``fraction`` = count / N."""
    z = np.asarray(z, dtype=np.int64).reshape(-1)
    if z.size == 0:
        raise InputError("no particles", key="coordination")
    count = np.bincount(z)
    return {"mean": float(z.mean()), "variance": float(z.var()), "max": int(z.max()),
            "min": int(z.min()), "n_particles": int(z.size), "values": np.arange(count.size),
            "count": count, "fraction": count / z.size}


def under_box(points, centre, half_extents, *, depth: float | None = None,
              tol: float = 1e-9) -> np.ndarray:
    """Mask of ``points`` (m, 3) inside the plan footprint of a box
    (``centre``, ``half_extents``, m) and below its bottom face (within
    ``depth`` m of it when given; ``tol`` admits contacts on the face)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    c = np.asarray(centre, dtype=float).reshape(3)
    h = np.asarray(half_extents, dtype=float).reshape(3)
    bottom = c[2] - h[2]
    inside = np.all(np.abs(p[:, :2] - c[:2]) <= h[:2] + tol, axis=1)
    below = p[:, 2] <= bottom + tol
    if depth is not None:
        below &= p[:, 2] >= bottom - float(depth)
    return inside & below


def max_contact_force_under(point, normal_force, shear_force, centre, half_extents, *,
                            depth: float | None = None) -> dict:
    """The largest contact force (|F_n + F_s|, N) among contacts whose point
    lies under a box (the sleeper): ``max_force_N``, its ``normal_N`` and
    ``tangential_N`` parts, ``point`` (m) and ``index`` in the list, and
    ``n_contacts`` under the box (``max_force_N`` NaN when none)."""
    pt = np.asarray(point, dtype=float).reshape(-1, 3)
    F = np.asarray(normal_force, dtype=float).reshape(-1, 3) + \
        np.asarray(shear_force, dtype=float).reshape(-1, 3)
    fn, fs = force_components(normal_force, shear_force)
    sel = np.nonzero(under_box(pt, centre, half_extents, depth=depth))[0]
    if sel.size == 0:
        return {"max_force_N": float("nan"), "normal_N": float("nan"),
                "tangential_N": float("nan"), "point": [float("nan")] * 3, "index": -1,
                "n_contacts": 0}
    mag = np.linalg.norm(F[sel], axis=1)
    k = int(sel[np.argmax(mag)])
    return {"max_force_N": float(mag.max()), "normal_N": float(fn[k]), "tangential_N": float(fs[k]),
            "point": [float(v) for v in pt[k]], "index": k, "n_contacts": int(sel.size)}


def particle_displacements(pos0, pos1, body=None) -> tuple[np.ndarray, np.ndarray]:
    """Per particle (clumps as one, ordered as :func:`body_units`): the
    reference position (centroid of its balls at ``pos0``, m) and its
    displacement ``pos1 - pos0`` (m), both (n_particles, 3)."""
    p0 = np.asarray(pos0, dtype=float).reshape(-1, 3)
    p1 = np.asarray(pos1, dtype=float).reshape(-1, 3)
    if p0.shape != p1.shape:
        raise InputError(f"{len(p0)} initial but {len(p1)} final positions", key="position")
    unit, n = body_units(body, len(p0))
    cnt = np.bincount(unit, minlength=n).astype(float)[:, None]
    ref = np.stack([np.bincount(unit, p0[:, k], n) for k in range(3)], axis=1) / cnt
    d = p1 - p0
    disp = np.stack([np.bincount(unit, d[:, k], n) for k in range(3)], axis=1) / cnt
    return ref, disp


def section_centres(count: int, spacing: float, middle: float) -> np.ndarray:
    """``count`` section centres ``spacing`` apart, symmetric about
    ``middle`` (m)."""
    if int(count) < 1 or not spacing > 0:
        raise InputError("need count >= 1 and spacing > 0", key="sections")
    return middle + (np.arange(int(count)) - 0.5 * (int(count) - 1)) * float(spacing)


def section_masks(points, axis: str, centres, thickness: float) -> np.ndarray:
    """(n_sections, n_points) masks of the slabs ``|x_axis - c| <= t/2``."""
    if axis not in AXES:
        raise InputError(f"axis must be x, y or z, got {axis!r}", key="axis")
    if not thickness > 0:
        raise InputError("must be > 0", key="thickness")
    x = np.asarray(points, dtype=float).reshape(-1, 3)[:, AXES[axis]]
    c = np.asarray(centres, dtype=float).reshape(-1, 1)
    return np.abs(x[None, :] - c) <= 0.5 * float(thickness)


def in_plane_axis(normal_axis: str) -> str:
    """The horizontal axis lying in a vertical section normal to ``normal_axis``."""
    if normal_axis not in ("x", "y"):
        raise InputError(f"a vertical section's normal is x or y, got {normal_axis!r}", key="axis")
    return "y" if normal_axis == "x" else "x"


def section_displacements(ref, disp, normal_axis: str, centres, thickness: float) -> list[dict]:
    """Displacement in vertical sections normal to ``normal_axis``.

    For each section: ``centre`` (m), ``n`` particles, their in-plane
    coordinates ``h`` and ``z`` (m), ``amplitude`` |u| (m), ``vertical``
    u_z (m, positive up), ``angle_deg`` (direction in the plane from the
    downward vertical, positive towards +h), and ``max_amplitude`` (m)."""
    ref = np.asarray(ref, dtype=float).reshape(-1, 3)
    disp = np.asarray(disp, dtype=float).reshape(-1, 3)
    h_ax = AXES[in_plane_axis(normal_axis)]
    masks = section_masks(ref, normal_axis, centres, thickness)
    out = []
    for c, m in zip(np.asarray(centres, dtype=float).reshape(-1), masks):
        u = disp[m]
        amp = np.linalg.norm(u, axis=1)
        out.append({"centre": float(c), "n": int(m.sum()), "h": ref[m, h_ax], "z": ref[m, 2],
                    "amplitude": amp, "vertical": u[:, 2],
                    "angle_deg": np.degrees(np.arctan2(u[:, h_ax], -u[:, 2])),
                    "max_amplitude": float(amp.max()) if amp.size else float("nan")})
    return out
