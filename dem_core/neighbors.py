"""Verlet neighbour lists built with cell lists (numba kernels).

The list is a *half* list in CSR form: for each sphere ``i`` the partners
``j > i`` whose surfaces are closer than ``skin``
(``|x_i - x_j| < R_i + R_j + skin``), excluding spheres of the same clump.
It stays valid until some sphere has moved more than ``skin / 2`` since the
build (then a pair can have closed the gap).  Cells have side
``>= 2 R_max + skin`` so that only the 27 surrounding cells are searched.

Contact history (shear and rolling springs) is stored per list slot; on a
rebuild :func:`carry_history` copies each surviving pair's history into its
new slot (matching partner ids), so contacts persist across rebuilds.

:func:`build_transpose` gives, for each sphere ``j``, the slots in which it
is the second partner; forces are then gathered per sphere in a fixed order,
which makes the result independent of the number of threads.

:func:`wall_candidates` lists, per sphere, the boundaries it may touch before
the next rebuild: every boundary that can move (sleepers, walls with a
velocity) and every fixed one whose surface is closer than ``R + skin``.  The
distance to a fixed surface changes by at most the sphere's displacement,
which stays below ``skin / 2`` until the next rebuild, so no contact is
missed; skipping the others only skips walls that exert no force.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .geometry import closest_point


@nb.njit(cache=True)
def _cell_of(x, lo, inv_cs, nc):
    c = np.empty(3, dtype=np.int64)
    for d in range(3):
        k = int(math.floor((x[d] - lo[d]) * inv_cs[d]))
        c[d] = min(max(k, 0), nc[d] - 1)
    return c


@nb.njit(parallel=True, cache=True)
def build_half_list(x, r, body, skin, lo, hi):
    """Half neighbour list: returns ``(start (n+1,), partner (P,))``."""
    n = len(r)
    rmax = 0.0
    for i in range(n):
        rmax = max(rmax, r[i])
    cs = 2.0 * rmax + skin
    # grid over the particles' bounding box (within the domain), with at
    # most ~8 cells per sphere so that sparse systems do not pay for space
    glo = np.empty(3)
    ghi = np.empty(3)
    for d in range(3):
        a = np.inf
        b = -np.inf
        for i in range(n):
            a = min(a, x[i, d])
            b = max(b, x[i, d])
        glo[d] = max(lo[d], a) if a < hi[d] else lo[d]
        ghi[d] = min(hi[d], b) if b > lo[d] else hi[d]
        if ghi[d] - glo[d] < cs:
            ghi[d] = glo[d] + cs
    nc = np.empty(3, dtype=np.int64)
    inv_cs = np.empty(3)
    while True:
        for d in range(3):
            nc[d] = max(1, min(int((ghi[d] - glo[d]) / cs), 1024))
            inv_cs[d] = nc[d] / (ghi[d] - glo[d])
        if nc[0] * nc[1] * nc[2] <= 8 * n + 64:
            break
        cs *= 1.25
    lo = glo
    ncell = nc[0] * nc[1] * nc[2]
    cell = np.empty(n, dtype=np.int64)
    cc = np.empty((n, 3), dtype=np.int64)
    for i in nb.prange(n):
        c = _cell_of(x[i], lo, inv_cs, nc)
        cc[i, 0] = c[0]
        cc[i, 1] = c[1]
        cc[i, 2] = c[2]
        cell[i] = (c[0] * nc[1] + c[1]) * nc[2] + c[2]
    cstart = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        cstart[cell[i] + 1] += 1
    for c in range(ncell):
        cstart[c + 1] += cstart[c]
    fill = cstart[:-1].copy()
    items = np.empty(n, dtype=np.int64)
    for i in range(n):
        items[fill[cell[i]]] = i
        fill[cell[i]] += 1
    count = np.zeros(n + 1, dtype=np.int64)
    for i in nb.prange(n):
        count[i + 1] = _scan(i, x, r, body, skin, cc, nc, cstart, items, count, 0, False)
    for i in range(n):
        count[i + 1] += count[i]
    partner = np.empty(count[n], dtype=np.int64)
    for i in nb.prange(n):
        _scan(i, x, r, body, skin, cc, nc, cstart, items, partner, count[i], True)
    return count, partner



@nb.njit(cache=True)
def _scan(i, x, r, body, skin, cc, nc, cstart, items, out, offset, write):
    # one pass counts (write=False, out untouched), the next fills out[offset:]
    k = offset
    xi0, xi1, xi2, ri, bi = x[i, 0], x[i, 1], x[i, 2], r[i], body[i]
    for a in range(max(cc[i, 0] - 1, 0), min(cc[i, 0] + 1, nc[0] - 1) + 1):
        for b in range(max(cc[i, 1] - 1, 0), min(cc[i, 1] + 1, nc[1] - 1) + 1):
            for c in range(max(cc[i, 2] - 1, 0), min(cc[i, 2] + 1, nc[2] - 1) + 1):
                cid = (a * nc[1] + b) * nc[2] + c
                for m in range(cstart[cid], cstart[cid + 1]):
                    j = items[m]
                    if j <= i:
                        continue
                    if bi >= 0 and body[j] == bi:
                        continue
                    d0 = x[j, 0] - xi0
                    d1 = x[j, 1] - xi1
                    d2 = x[j, 2] - xi2
                    cut = ri + r[j] + skin
                    if d0 * d0 + d1 * d1 + d2 * d2 < cut * cut:
                        if write:
                            out[k] = j
                        k += 1
    return k - offset


@nb.njit(parallel=True, cache=True)
def carry_history(old_start, old_j, old_hist, old_fn, new_start, new_j, new_hist, new_fn):
    """Copy the history of every pair present in both lists to its new slot."""
    n = len(new_start) - 1
    for i in nb.prange(n):
        a0, a1 = old_start[i], old_start[i + 1]
        for k in range(new_start[i], new_start[i + 1]):
            j = new_j[k]
            for m in range(a0, a1):
                if old_j[m] == j:
                    if old_fn[m] != 0.0:
                        new_fn[k] = old_fn[m]
                        for c in range(old_hist.shape[1]):
                            new_hist[k, c] = old_hist[m, c]
                    break


@nb.njit(cache=True)
def build_transpose(start, partner, n):
    """For each sphere j the slots k (ascending i) with ``partner[k] == j``."""
    tstart = np.zeros(n + 1, dtype=np.int64)
    for k in range(len(partner)):
        tstart[partner[k] + 1] += 1
    for j in range(n):
        tstart[j + 1] += tstart[j]
    fill = tstart[:-1].copy()
    slots = np.empty(len(partner), dtype=np.int64)
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = partner[k]
            slots[fill[j]] = k
            fill[j] += 1
    return tstart, slots


@nb.njit(cache=True)
def _wall_scan(i, x, r, skin, btype, bpar, bvel, bmode, btrack, out, offset, write):
    k = offset
    for b in range(len(btype)):
        moving = btrack[b] != 0 or bmode[b] != 0 or bvel[b, 0] != 0.0 \
            or bvel[b, 1] != 0.0 or bvel[b, 2] != 0.0
        if not moving:
            dist = closest_point(btype[b], bpar[b], x[i, 0], x[i, 1], x[i, 2])[0]
            if dist >= r[i] + skin:
                continue
        if write:
            out[k] = b
        k += 1
    return k - offset


@nb.njit(parallel=True, cache=True)
def wall_candidates(x, r, skin, btype, bpar, bvel, bmode, btrack, whist, wforce, wfn):
    """Per-sphere candidate boundaries (CSR ``start (n+1,), wall (K,)``,
    ascending wall index) for the positions ``x`` of the neighbour build.
    Contact state left on a non-candidate (only possible after a jump of more
    than the skin in one step) is cleared, as the next force evaluation would."""
    n = len(r)
    nw = len(btype)
    count = np.zeros(n + 1, dtype=np.int64)
    for i in nb.prange(n):
        count[i + 1] = _wall_scan(i, x, r, skin, btype, bpar, bvel, bmode, btrack,
                                  count, 0, False)
    for i in range(n):
        count[i + 1] += count[i]
    wall = np.empty(count[n], dtype=np.int64)
    for i in nb.prange(n):
        _wall_scan(i, x, r, skin, btype, bpar, bvel, bmode, btrack, wall, count[i], True)
        q = count[i]
        for b in range(nw):
            if q < count[i + 1] and wall[q] == b:
                q += 1
                continue
            if wfn[i, b] != 0.0:
                wfn[i, b] = 0.0
                for c in range(3):
                    wforce[i, b, c] = 0.0
                for c in range(whist.shape[2]):
                    whist[i, b, c] = 0.0
    return count, wall
