"""Time integration (numba kernels): velocity Verlet for translation,
torque-free-splitting rotation for clumps.

Free spheres (isotropic inertia ``I = 2/5 m R^2``)::

    v  <- v + dt/2 (F + F_d)/m ;  w <- w + dt/2 (T + T_d)/I   (kick)
    x  <- x + dt v                                          (drift)
    ... forces at the new positions ...
    v  <- v + dt/2 (F + F_d)/m ;  w <- w + dt/2 (T + T_d)/I   (kick)

Clumps (rigid bodies, principal inertia ``I_1, I_2, I_3``) keep the
lab-frame angular momentum ``L``; a kick adds ``dt/2 T``.  The drift of the
orientation is the free-rotor flow ``H = sum_k L_k^2 / (2 I_k)`` split
symmetrically (Strang) into exact rotations about the body axes,
``3(dt/2) 2(dt/2) 1(dt) 2(dt/2) 3(dt/2)`` as in the NO_SQUISH scheme: each
sub-rotation turns the body about principal axis ``k`` by ``L_k/I_k * h``
with ``L`` fixed in the lab.  So a torque-free body keeps ``L`` exactly and
its kinetic energy to second order in ``dt`` without drift (symplectic).
Member spheres are then placed at ``X + R(q) s_k`` with velocity
``V + w x (x_k - X)``, ``w = R I^-1 R^T L``.

The drift kernels also return the largest squared displacement since the
last neighbour build, reduced over a fixed number of chunks so the result
does not depend on the thread count.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .quaternion import quat_to_matrix, rotate_about_body_axis

NCHUNK = 64


@nb.njit(parallel=True, cache=True)
def kick_drift_spheres(x, v, w, f, t, fd, td, inv_m, inv_i, body, x_ref, dt, kicks=1):
    """First half kick and drift of free spheres; returns max |x - x_ref|^2.
    ``kicks=2`` first applies the previous step's second half kick (the same
    forces, added separately, so the arithmetic is that of two sweeps)."""
    n = len(inv_m)
    hdt = 0.5 * dt
    cmax = np.zeros(NCHUNK)
    for c in nb.prange(NCHUNK):
        lo = c * n // NCHUNK
        hi = (c + 1) * n // NCHUNK
        best = 0.0
        for i in range(lo, hi):
            if body[i] >= 0:
                continue
            im = inv_m[i]
            ii = inv_i[i]
            for d in range(3):
                for _ in range(kicks):
                    v[i, d] += hdt * (f[i, d] + fd[i, d]) * im
                    w[i, d] += hdt * (t[i, d] + td[i, d]) * ii
                x[i, d] += dt * v[i, d]
            e0 = x[i, 0] - x_ref[i, 0]
            e1 = x[i, 1] - x_ref[i, 1]
            e2 = x[i, 2] - x_ref[i, 2]
            dd = e0 * e0 + e1 * e1 + e2 * e2
            if dd > best:
                best = dd
        cmax[c] = best
    return cmax.max()


@nb.njit(parallel=True, cache=True)
def kick_spheres(v, w, f, t, fd, td, inv_m, inv_i, body, dt):
    """Second half kick of free spheres."""
    n = len(inv_m)
    hdt = 0.5 * dt
    for i in nb.prange(n):
        if body[i] >= 0:
            continue
        im = inv_m[i]
        ii = inv_i[i]
        for d in range(3):
            v[i, d] += hdt * (f[i, d] + fd[i, d]) * im
            w[i, d] += hdt * (t[i, d] + td[i, d]) * ii


@nb.njit(cache=True, inline="always")
def _omega(q, L, inv_ip, rm):
    quat_to_matrix(q, rm)
    # body-frame L = R^T L ; w_body = I^-1 L_body ; w = R w_body
    b0 = (rm[0, 0] * L[0] + rm[1, 0] * L[1] + rm[2, 0] * L[2]) * inv_ip[0]
    b1 = (rm[0, 1] * L[0] + rm[1, 1] * L[1] + rm[2, 1] * L[2]) * inv_ip[1]
    b2 = (rm[0, 2] * L[0] + rm[1, 2] * L[1] + rm[2, 2] * L[2]) * inv_ip[2]
    return (rm[0, 0] * b0 + rm[0, 1] * b1 + rm[0, 2] * b2,
            rm[1, 0] * b0 + rm[1, 1] * b1 + rm[1, 2] * b2,
            rm[2, 0] * b0 + rm[2, 1] * b1 + rm[2, 2] * b2)


@nb.njit(cache=True)
def free_rotation(q, L, inv_ip, dt):
    """Orientation after a torque-free step ``dt`` (Strang splitting of the
    free-rotor flow into exact body-axis rotations)."""
    rm = np.empty((3, 3))
    seq_axis = (2, 1, 0, 1, 2)
    seq_frac = (0.5, 0.5, 1.0, 0.5, 0.5)
    for s in range(5):
        k = seq_axis[s]
        quat_to_matrix(q, rm)
        lk = rm[0, k] * L[0] + rm[1, k] * L[1] + rm[2, k] * L[2]
        q = rotate_about_body_axis(q, k, lk * inv_ip[k] * seq_frac[s] * dt)
    nq = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q / nq


@nb.njit(cache=True, inline="always")
def _place_members(c, cx, cv, cq, cL, inv_ip, c_start, c_members, local, x, v, w, rm):
    wx, wy, wz = _omega(cq[c], cL[c], inv_ip[c], rm)
    for m in range(c_start[c], c_start[c + 1]):
        s = c_members[m]
        a0 = rm[0, 0] * local[s, 0] + rm[0, 1] * local[s, 1] + rm[0, 2] * local[s, 2]
        a1 = rm[1, 0] * local[s, 0] + rm[1, 1] * local[s, 1] + rm[1, 2] * local[s, 2]
        a2 = rm[2, 0] * local[s, 0] + rm[2, 1] * local[s, 1] + rm[2, 2] * local[s, 2]
        x[s, 0] = cx[c, 0] + a0
        x[s, 1] = cx[c, 1] + a1
        x[s, 2] = cx[c, 2] + a2
        v[s, 0] = cv[c, 0] + wy * a2 - wz * a1
        v[s, 1] = cv[c, 1] + wz * a0 - wx * a2
        v[s, 2] = cv[c, 2] + wx * a1 - wy * a0
        w[s, 0] = wx
        w[s, 1] = wy
        w[s, 2] = wz


@nb.njit(parallel=True, cache=True)
def kick_drift_clumps(cx, cv, cq, cL, cf, ct, cfd, ctd, inv_cm, inv_ip, c_start, c_members,
                      local, x, v, w, x_ref, dt):
    """First half kick and drift of clumps, members placed; returns the
    largest squared member displacement since the neighbour build."""
    nc = len(inv_cm)
    hdt = 0.5 * dt
    cmax = np.zeros(nc)
    for c in nb.prange(nc):
        rm = np.empty((3, 3))
        for d in range(3):
            cv[c, d] += hdt * (cf[c, d] + cfd[c, d]) * inv_cm[c]
            cx[c, d] += dt * cv[c, d]
            cL[c, d] += hdt * (ct[c, d] + ctd[c, d])
        cq[c] = free_rotation(cq[c], cL[c], inv_ip[c], dt)
        _place_members(c, cx, cv, cq, cL, inv_ip, c_start, c_members, local, x, v, w, rm)
        best = 0.0
        for m in range(c_start[c], c_start[c + 1]):
            s = c_members[m]
            e0 = x[s, 0] - x_ref[s, 0]
            e1 = x[s, 1] - x_ref[s, 1]
            e2 = x[s, 2] - x_ref[s, 2]
            best = max(best, e0 * e0 + e1 * e1 + e2 * e2)
        cmax[c] = best
    if nc == 0:
        return 0.0
    return cmax.max()


@nb.njit(parallel=True, cache=True)
def kick_clumps(cx, cv, cq, cL, cf, ct, cfd, ctd, inv_cm, inv_ip, c_start, c_members,
                local, x, v, w, dt):
    """Second half kick of clumps; member velocities refreshed."""
    nc = len(inv_cm)
    hdt = 0.5 * dt
    for c in nb.prange(nc):
        rm = np.empty((3, 3))
        for d in range(3):
            cv[c, d] += hdt * (cf[c, d] + cfd[c, d]) * inv_cm[c]
            cL[c, d] += hdt * (ct[c, d] + ctd[c, d])
        _place_members(c, cx, cv, cq, cL, inv_ip, c_start, c_members, local, x, v, w, rm)


@nb.njit(parallel=True, cache=True)
def clump_forces(cx, cv, cq, cL, cm, inv_ip, c_start, c_members, x, f, t, gravity,
                 cf, ct, cfd, ctd, alpha, c_eloc, dt):
    """Resultant force and torque (about the centre of mass) on each clump
    from its member spheres, plus gravity and local damping on the body."""
    nc = len(cm)
    for c in nb.prange(nc):
        f0 = cm[c] * gravity[0]
        f1 = cm[c] * gravity[1]
        f2 = cm[c] * gravity[2]
        t0 = 0.0
        t1 = 0.0
        t2 = 0.0
        for m in range(c_start[c], c_start[c + 1]):
            s = c_members[m]
            a0 = x[s, 0] - cx[c, 0]
            a1 = x[s, 1] - cx[c, 1]
            a2 = x[s, 2] - cx[c, 2]
            f0 += f[s, 0]
            f1 += f[s, 1]
            f2 += f[s, 2]
            t0 += t[s, 0] + a1 * f[s, 2] - a2 * f[s, 1]
            t1 += t[s, 1] + a2 * f[s, 0] - a0 * f[s, 2]
            t2 += t[s, 2] + a0 * f[s, 1] - a1 * f[s, 0]
        cf[c, 0] = f0
        cf[c, 1] = f1
        cf[c, 2] = f2
        ct[c, 0] = t0
        ct[c, 1] = t1
        ct[c, 2] = t2
        if alpha > 0.0:
            rm = np.empty((3, 3))
            wx, wy, wz = _omega(cq[c], cL[c], inv_ip[c], rm)
            e = 0.0
            for d in range(3):
                q = -alpha * abs(cf[c, d]) * np.sign(cv[c, d])
                cfd[c, d] = q
                e -= q * cv[c, d]
            q = -alpha * abs(t0) * np.sign(wx)
            ctd[c, 0] = q
            e -= q * wx
            q = -alpha * abs(t1) * np.sign(wy)
            ctd[c, 1] = q
            e -= q * wy
            q = -alpha * abs(t2) * np.sign(wz)
            ctd[c, 2] = q
            e -= q * wz
            c_eloc[c] += e * dt
        else:
            # as for spheres: no damped run's force left over once it is off
            for d in range(3):
                cfd[c, d] = 0.0
                ctd[c, d] = 0.0
