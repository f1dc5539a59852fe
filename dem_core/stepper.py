"""The compiled step loop: ``run_steps`` advances the whole system ``n``
steps inside one numba call (no Python in the loop).

One step (velocity Verlet, forces at synchronous positions):

1. boundaries: prescribed velocity, or half kick of a force-driven sleeper;
   translate by ``v dt``;
2. half kick + drift of spheres and clumps;
3. neighbour-list rebuild if any sphere moved more than ``skin/2`` since the
   last build (history carried over);
4. forces: sphere pairs, boundaries, gravity, local damping, clump resultants;
5. boundary reactions and boundary work
   ``W += (F_prev + F_new)/2 . dx_boundary`` (trapezoidal, Eq. 15's input);
6. second half kicks.

The second half kick of the free spheres is applied at the start of the next
step, in the same sweep as its first kick and drift (one pass over the
spheres instead of two; the additions are the same), and once after the last
step, so the state between calls is that of the plain scheme.  Boundary
reactions are only summed when some boundary moves.

State is grouped in tuples: ``S`` spheres, ``C`` clumps, ``B`` boundaries,
``NB`` neighbour list, per-contact arrays and wall candidates (reallocated on
rebuilds, hence returned).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .contact import NHIST, pair_forces, sphere_forces
from .integrate import (NCHUNK, clump_forces, kick_clumps, kick_drift_clumps,
                        kick_drift_spheres, kick_spheres)
from .neighbors import build_half_list, build_transpose, carry_history, wall_candidates


@nb.njit(cache=True)
def rebuild(S, B, NB, skin, lo, hi):
    """New neighbour list and wall candidates for the current positions,
    history carried over."""
    x = S[0]
    r = S[7]
    body = S[12]
    x_ref = S[13]
    nb_start, nb_j, hist, pf, ptj, pfn, tr_start, tr_k, wc_start, wc_b = NB
    (btype, bpar, bvel, bmat, bmode, bmass, bweight, btrack, bforce, bwork, bext,
     whist, wforce, wfn) = B
    start, partner = build_half_list(x, r, body, skin, lo, hi)
    p = len(partner)
    nhist = np.zeros((p, NHIST))
    nfn = np.zeros(p)
    carry_history(nb_start, nb_j, hist, pfn, start, partner, nhist, nfn)
    ts, tk = build_transpose(start, partner, len(r))
    ws, wb = wall_candidates(x, r, skin, btype, bpar, bvel, bmode, btrack, whist, wforce, wfn)
    x_ref[:, :] = x
    return (start, partner, nhist, np.zeros((p, 3)), np.zeros((p, 3)), nfn, ts, tk, ws, wb)


@nb.njit(parallel=True, cache=True)
def boundary_reactions(wforce, btrack, out):
    """``out[b]`` = sum over spheres of the force of boundary ``b`` on them
    (tracked boundaries only), summed in fixed chunks."""
    n = wforce.shape[0]
    nw = wforce.shape[1]
    part = np.zeros((NCHUNK, nw, 3))
    for c in nb.prange(NCHUNK):
        lo = c * n // NCHUNK
        hi = (c + 1) * n // NCHUNK
        for b in range(nw):
            if btrack[b] == 0:
                continue
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for i in range(lo, hi):
                s0 += wforce[i, b, 0]
                s1 += wforce[i, b, 1]
                s2 += wforce[i, b, 2]
            part[c, b, 0] = s0
            part[c, b, 1] = s1
            part[c, b, 2] = s2
    for b in range(nw):
        if btrack[b] == 0:
            continue
        for d in range(3):
            s = 0.0
            for c in range(NCHUNK):
                s += part[c, b, d]
            out[b, d] = s


@nb.njit(cache=True)
def compute_forces(S, C, B, NB, table, gravity, alpha, dt):
    """All forces at the current positions (and half-step velocities)."""
    x, v, w, f, t, fd, td, r, mat, me, inv_m, inv_i, body, x_ref, eacc = S
    cx, cv, cq, cL, cf, ct, cfd, ctd, cm, inv_cm, inv_ip, c_start, c_members, local, c_eloc = C
    (btype, bpar, bvel, bmat, bmode, bmass, bweight, btrack, bforce, bwork, bext,
     whist, wforce, wfn) = B
    nb_start, nb_j, hist, pf, ptj, pfn, tr_start, tr_k, wc_start, wc_b = NB
    pair_forces(x, v, w, r, mat, me, table, nb_start, nb_j, hist, pf, ptj, pfn, f, t, eacc, dt)
    sphere_forces(x, v, w, r, mat, me, body, table, gravity, pf, ptj, tr_start, tr_k,
                  wc_start, wc_b, btype, bpar, bvel, bmat, whist, wforce, wfn,
                  f, t, fd, td, alpha, eacc, dt)
    if len(cm) > 0:
        clump_forces(cx, cv, cq, cL, cm, inv_ip, c_start, c_members, x, f, t, gravity,
                     cf, ct, cfd, ctd, alpha, c_eloc, dt)


@nb.njit(cache=True)
def run_steps(nsteps, S, C, B, NB, table, gravity, alpha, dt, skin, lo, hi, drive):
    """Advance ``nsteps`` steps of size ``dt`` (s).  ``drive[s, b]`` is the
    prescribed velocity of boundary b during step s (velocity mode) or its
    external force at the end of step s (force mode).  Returns the
    (possibly rebuilt) neighbour tuple and the number of rebuilds."""
    x, v, w, f, t, fd, td, r, mat, me, inv_m, inv_i, body, x_ref, eacc = S
    cx, cv, cq, cL, cf, ct, cfd, ctd, cm, inv_cm, inv_ip, c_start, c_members, local, c_eloc = C
    (btype, bpar, bvel, bmat, bmode, bmass, bweight, btrack, bforce, bwork, bext,
     whist, wforce, wfn) = B
    nw = len(btype)
    shift = np.zeros((nw, 3))
    react = np.zeros((nw, 3))
    half_skin2 = 0.25 * skin * skin
    nrebuild = 0
    hdt = 0.5 * dt
    moving = False
    for b in range(nw):
        if btrack[b] != 0:
            moving = True
    for s in range(nsteps):
        for b in range(nw):
            if bmode[b] == 1:
                a = (bext[b, 2] - bforce[b, 2]) / bmass[b] + bweight[b] * gravity[2]
                bvel[b, 0] = 0.0
                bvel[b, 1] = 0.0
                bvel[b, 2] += hdt * a
            else:
                for d in range(3):
                    bvel[b, d] = drive[s, b, d]
            for d in range(3):
                shift[b, d] = bvel[b, d] * dt
                bpar[b, d] += shift[b, d]
        # the previous step's second half kick of the spheres is done here
        d2 = kick_drift_spheres(x, v, w, f, t, fd, td, inv_m, inv_i, body, x_ref, dt,
                                1 if s == 0 else 2)
        if len(cm) > 0:
            d2 = max(d2, kick_drift_clumps(cx, cv, cq, cL, cf, ct, cfd, ctd, inv_cm, inv_ip,
                                           c_start, c_members, local, x, v, w, x_ref, dt))
        if d2 > half_skin2:
            NB = rebuild(S, B, NB, skin, lo, hi)
            nrebuild += 1
        compute_forces(S, C, B, NB, table, gravity, alpha, dt)
        if moving:
            boundary_reactions(wforce, btrack, react)
        for b in range(nw):
            if btrack[b] == 0:
                continue
            wk = 0.0
            for d in range(3):
                wk += 0.5 * (bforce[b, d] + react[b, d]) * shift[b, d]
                bforce[b, d] = react[b, d]
            bwork[b] += wk
            if bmode[b] == 1:
                bext[b, 2] = drive[s, b, 2]
                a = (bext[b, 2] - bforce[b, 2]) / bmass[b] + bweight[b] * gravity[2]
                bvel[b, 2] += hdt * a
        if len(cm) > 0:
            kick_clumps(cx, cv, cq, cL, cf, ct, cfd, ctd, inv_cm, inv_ip, c_start, c_members,
                        local, x, v, w, dt)
    if nsteps > 0:
        kick_spheres(v, w, f, t, fd, td, inv_m, inv_i, body, dt)
    return NB, nrebuild
