"""Contact force kernels: one contact law per material pair, made of four
sub-models chosen by the codes in the law table (:mod:`dem_core.laws`).

For a contact with overlap ``delta`` (m), unit normal ``n`` and relative
velocity of the contact point ``v_rel`` (m/s, normal part ``v_n``,
tangential part ``v_t``), :func:`_contact` evaluates, in order:

* the normal sub-model: elastic force ``F_n^e`` (N) and tangent stiffness
  ``k_n`` (N/m) (linear, Eq. 8: ``F_n^e = k_n delta``);
* the tangential sub-model: shear stiffness ``k_s`` (N/m), friction
  coefficient ``mu`` and whether its history holds the shear force or the
  tangential displacement ``xi`` (force ``k_s xi``);
* the damping sub-model: dashpot coefficients ``c_n``, ``c_s`` (N s/m)
  (linear, Eqs. 11-12: ``c = 2 beta sqrt(m_c k)``);
* the rolling sub-model: rolling stiffness ``k_r`` (N m/rad) and limit.

and the parts all laws share:

* normal force ``F_n = F_n^e + c_n v_n``, applied in full (PFC's default
  dashpot mode: just before separation the total can be slightly tensile;
  this is what gives the linear law's closed-form restitution
  ``e = exp(-beta pi / sqrt(1 - beta^2))``); the friction and rolling
  limits use ``max(F_n, 0)``;
* shear spring (Eq. 9), kept as contact history: each step the stored
  spring is first rotated with the contact frame (projected onto the new
  tangent plane, magnitude kept) and, for a displacement, turned into a
  force (times ``k_s`` of the step), then incremented,
  ``F_s <- F_s - k_s v_t dt``, and stored back the same way;
* shear dashpot (Eq. 12): ``F_s^d = -c_s v_t``;
* Coulomb slip (Eq. 10): if ``|F_s| > mu F_n`` the spring is scaled back to
  ``mu F_n`` and the shear dashpot is off (sliding);
* rolling resistance (when ``k_r > 0``): moment ``M_r <- M_r - k_r w_roll
  dt`` limited to ``mu_r R_eff F_n``, the same spring-slider.

History per contact (``NHIST`` slots, :mod:`dem_core.laws`): shear spring
(3) from ``HIST_SHEAR`` and whatever the tangential sub-model keeps after
it, rolling moment (3, N m) from ``HIST_ROLL``.

Energy bookkeeping per step (Eqs. 20-23), accumulated per sphere
``e_acc[i, :]`` = (dashpot, friction, rolling, local damping), in J:

* dashpot: ``(F_n^d v_n + c_s |v_t|^2) dt`` (Eq. 23, ``F^d . delta_dot dt``);
* friction: the average shear force of the step times the slip increment
  (Eq. 21), ``<F_s> . dx_s = (F_old + F_new)/2 . (F_trial - F_new)/k_s``
  (``F_old`` the rotated spring at the start of the step, ``F_trial`` after
  the elastic increment, ``F_new`` after the Coulomb cut); with the
  trapezoidal work of the spring this closes the balance exactly;
* rolling: the same for the rolling spring.

The elastic normal force ``F_n^e`` is stored per contact so that the strain
energy of Eq. 17 can be computed at any time.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .geometry import PLANE, closest_point
from .laws import (HIST_NORMAL, HIST_ROLL, HIST_SHEAR, NHIST, damping_coefficients, normal_force,
                   rolling_stiffness, tangential_stiffness)
from .materials import LAW_DAMPING, LAW_NORMAL, LAW_ROLLING, LAW_TANGENTIAL

# floating-point contraction (fused multiply-add) and reciprocal tricks only:
# no reassociation of sums, so summation order (and thread independence) holds
_FAST = {"contract", "arcp", "nsz"}

E_DASHPOT, E_FRICTION, E_ROLLING, E_LOCAL = 0, 1, 2, 3
# overlap, as a fraction of R_eff, at which critical_timestep evaluates
# overlap-dependent stiffnesses (Hertz: ~1 % is a firm impact)
TIMESTEP_OVERLAP = 0.01


@nb.njit(cache=True)
def contact_stiffness(table, a, b, ra, rb, overlap):
    """(kn, ks) arrays in N/m of the law between materials a and b for radii
    ``ra[k]``, ``rb[k]`` (0: wall) at overlap ``overlap * R_eff`` (m), as for
    the first step of a contact."""
    kn = np.empty(len(ra))
    ks = np.empty(len(ra))
    hist = np.zeros((1, NHIST))
    for k in range(len(ra)):
        reff = ra[k] if rb[k] <= 0.0 else ra[k] * rb[k] / (ra[k] + rb[k])
        delta = overlap * reff
        fns, kn[k] = normal_force(table[a, b, LAW_NORMAL], table, a, b, ra[k], rb[k], reff,
                                  delta, hist, 0, HIST_NORMAL)
        ks[k], mu, xi = tangential_stiffness(table[a, b, LAW_TANGENTIAL], table, a, b,
                                                reff, delta, kn[k], hist, 0, HIST_SHEAR)
    return kn, ks


@nb.njit(cache=True, inline="always")
def _rotated(hist, hrow, c, n0, n1, n2):
    """The spring stored in ``hist[hrow, c:c+3]`` projected onto the tangent
    plane of ``n``, its magnitude kept."""
    s0 = hist[hrow, c]
    s1 = hist[hrow, c + 1]
    s2 = hist[hrow, c + 2]
    old2 = s0 * s0 + s1 * s1 + s2 * s2
    if old2 > 0.0:
        sn = s0 * n0 + s1 * n1 + s2 * n2
        s0 -= sn * n0
        s1 -= sn * n1
        s2 -= sn * n2
        new2 = s0 * s0 + s1 * s1 + s2 * s2
        if new2 > 0.0:
            f = math.sqrt(old2 / new2)
            s0 *= f
            s1 *= f
            s2 *= f
    return s0, s1, s2


@nb.njit(cache=True, inline="always")
def _slip(s0, s1, s2, o0, o1, o2, lim, k):
    """Coulomb cut of a trial spring ``s`` (started the step at ``o``, stiffness
    ``k``) to magnitude ``lim``: returns the spring, whether it slipped and
    the slip work (Eq. 21: mean force times slip increment)."""
    ss = s0 * s0 + s1 * s1 + s2 * s2
    if ss > lim * lim:
        f = lim / math.sqrt(ss)
        g = 1.0 - f
        e = ((o0 + f * s0) * s0 + (o1 + f * s1) * s1 + (o2 + f * s2) * s2) * g / (2.0 * k)
        return f * s0, f * s1, f * s2, True, e
    return s0, s1, s2, False, 0.0


@nb.njit(cache=True, inline="always")
def _contact(table, a, b, ra, rb, mc, delta, n0, n1, n2, vr0, vr1, vr2,
             wr0, wr1, wr2, reff, hist, hrow, dt, eacc, ie):
    """Force (on the body the normal points towards) and rolling moment of one
    contact.  ``n`` points from the other body to this one, ``v_r`` is this
    body's contact-point velocity relative to the other's, ``w_r`` the
    relative angular velocity.  Returns (F0, F1, F2, M0, M1, M2, F_n^e)."""
    fns, kn = normal_force(table[a, b, LAW_NORMAL], table, a, b, ra, rb, reff, delta,
                           hist, hrow, HIST_NORMAL)
    ks, mu, xi = tangential_stiffness(table[a, b, LAW_TANGENTIAL], table, a, b, reff,
                                         delta, kn, hist, hrow, HIST_SHEAR)
    cn, cs = damping_coefficients(table[a, b, LAW_DAMPING], table, a, b, mc, kn, ks)
    # approach speed: positive when the bodies close in
    vn = -(vr0 * n0 + vr1 * n1 + vr2 * n2)
    vt0 = vr0 + vn * n0
    vt1 = vr1 + vn * n1
    vt2 = vr2 + vn * n2
    # full dashpot force (PFC's default mode): the total may turn slightly
    # tensile just before separation, which gives the closed-form restitution
    fn = fns + cn * vn
    # shear spring: rotate with the contact frame, then increment (Eq. 9)
    s0, s1, s2 = _rotated(hist, hrow, HIST_SHEAR, n0, n1, n2)
    if xi:
        s0 *= ks
        s1 *= ks
        s2 *= ks
    o0 = s0
    o1 = s1
    o2 = s2
    s0 -= ks * vt0 * dt
    s1 -= ks * vt1 * dt
    s2 -= ks * vt2 * dt
    lim = mu * fn if fn > 0.0 else 0.0
    vtt = vt0 * vt0 + vt1 * vt1 + vt2 * vt2
    edash = (fn - fns) * vn * dt
    s0, s1, s2, sliding, eslip = _slip(s0, s1, s2, o0, o1, o2, lim, ks)
    if sliding:
        # back to the Coulomb limit (Eq. 10), dashpot off
        eacc[ie, E_FRICTION] += eslip
        d0 = 0.0
        d1 = 0.0
        d2 = 0.0
    else:
        d0 = -cs * vt0
        d1 = -cs * vt1
        d2 = -cs * vt2
        edash += cs * vtt * dt
    eacc[ie, E_DASHPOT] += edash
    if xi:
        hist[hrow, HIST_SHEAR] = s0 / ks
        hist[hrow, HIST_SHEAR + 1] = s1 / ks
        hist[hrow, HIST_SHEAR + 2] = s2 / ks
    else:
        hist[hrow, HIST_SHEAR] = s0
        hist[hrow, HIST_SHEAR + 1] = s1
        hist[hrow, HIST_SHEAR + 2] = s2
    m0 = 0.0
    m1 = 0.0
    m2 = 0.0
    kr, lim_r = rolling_stiffness(table[a, b, LAW_ROLLING], table, a, b, reff, ks)
    if kr > 0.0:
        wn = wr0 * n0 + wr1 * n1 + wr2 * n2
        w0 = wr0 - wn * n0
        w1 = wr1 - wn * n1
        w2 = wr2 - wn * n2
        m0, m1, m2 = _rotated(hist, hrow, HIST_ROLL, n0, n1, n2)
        o0 = m0
        o1 = m1
        o2 = m2
        m0 -= kr * w0 * dt
        m1 -= kr * w1 * dt
        m2 -= kr * w2 * dt
        mlim = lim_r * fn if fn > 0.0 else 0.0
        m0, m1, m2, rolled, eroll = _slip(m0, m1, m2, o0, o1, o2, mlim, kr)
        if rolled:
            eacc[ie, E_ROLLING] += eroll
        hist[hrow, HIST_ROLL] = m0
        hist[hrow, HIST_ROLL + 1] = m1
        hist[hrow, HIST_ROLL + 2] = m2
    return (fn * n0 + s0 + d0, fn * n1 + s1 + d1, fn * n2 + s2 + d2, m0, m1, m2, fns)


@nb.njit(parallel=True, cache=True, fastmath=_FAST)
def pair_forces(x, v, w, r, mat, me, table, nb_start, nb_j, hist, pf, ptj, pfn, f, t, eacc, dt):
    """Sphere-sphere contacts of the half list.  For slot k (pair i<j) writes
    the force on i ``pf[k]``, the torque on j ``ptj[k]`` (about its centre)
    and the normal spring force ``pfn[k]``; the pair's dissipation goes to
    ``eacc[i]``.  ``f[i]``, ``t[i]`` receive the sums over i's own slots (in
    slot order); :func:`sphere_forces` adds the transposed slots and the rest,
    so every sphere's total is summed in one fixed order."""
    n = len(r)
    for i in nb.prange(n):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        ri = r[i]
        sf0 = 0.0
        sf1 = 0.0
        sf2 = 0.0
        st0 = 0.0
        st1 = 0.0
        st2 = 0.0
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            dd = d0 * d0 + d1 * d1 + d2 * d2
            rs = ri + r[j]
            if dd >= rs * rs:
                if pfn[k] != 0.0:
                    pfn[k] = 0.0
                    for c in range(3):
                        pf[k, c] = 0.0
                        ptj[k, c] = 0.0
                    for c in range(NHIST):
                        hist[k, c] = 0.0
                continue
            dist = math.sqrt(dd)
            # normal from j to i
            n0 = d0 / dist
            n1 = d1 / dist
            n2 = d2 / dist
            delta = rs - dist
            ai = ri - 0.5 * delta
            aj = r[j] - 0.5 * delta
            # contact point c = x_i - ai n; velocity of i's point minus j's point
            q0 = -(ai * w[i, 0] + aj * w[j, 0])
            q1 = -(ai * w[i, 1] + aj * w[j, 1])
            q2 = -(ai * w[i, 2] + aj * w[j, 2])
            vr0 = v[i, 0] - v[j, 0] + q1 * n2 - q2 * n1
            vr1 = v[i, 1] - v[j, 1] + q2 * n0 - q0 * n2
            vr2 = v[i, 2] - v[j, 2] + q0 * n1 - q1 * n0
            mi = me[i]
            mj = me[j]
            mc = mi * mj / (mi + mj)
            reff = ri * r[j] / rs
            f0, f1, f2, m0, m1, m2, fns = _contact(
                table, mat[i], mat[j], ri, r[j], mc, delta, n0, n1, n2, vr0, vr1, vr2,
                w[i, 0] - w[j, 0], w[i, 1] - w[j, 1], w[i, 2] - w[j, 2], reff,
                hist, k, dt, eacc, i)
            pf[k, 0] = f0
            pf[k, 1] = f1
            pf[k, 2] = f2
            # torque on i: (-ai n) x F ; on j: (aj n) x (-F) = -aj n x F
            c0 = n1 * f2 - n2 * f1
            c1 = n2 * f0 - n0 * f2
            c2 = n0 * f1 - n1 * f0
            sf0 += f0
            sf1 += f1
            sf2 += f2
            st0 += -ai * c0 + m0
            st1 += -ai * c1 + m1
            st2 += -ai * c2 + m2
            ptj[k, 0] = -aj * c0 - m0
            ptj[k, 1] = -aj * c1 - m1
            ptj[k, 2] = -aj * c2 - m2
            pfn[k] = fns
        f[i, 0] = sf0
        f[i, 1] = sf1
        f[i, 2] = sf2
        t[i, 0] = st0
        t[i, 1] = st1
        t[i, 2] = st2


@nb.njit(parallel=True, cache=True, fastmath=_FAST)
def sphere_forces(x, v, w, r, mat, me, body, table, gravity, pf, ptj, tr_start, tr_k,
                  wc_start, wc_b, btype, bpar, bvel, bmat, whist, wforce, wfn,
                  f, t, fd, td, alpha, eacc, dt):
    """Total force and torque on every sphere: the own-slot sums left in
    ``f``, ``t`` by :func:`pair_forces`, then the transposed slots (a fixed
    order), contacts with the candidate boundaries ``wc_b[wc_start[i]:
    wc_start[i+1]]`` (ascending; see :func:`dem_core.neighbors.wall_candidates`)
    and, for free spheres, gravity and PFC local damping
    ``F_d = -alpha |F| sign(v)`` per component (also on the torque)."""
    n = len(r)
    for i in nb.prange(n):
        f0 = f[i, 0]
        f1 = f[i, 1]
        f2 = f[i, 2]
        t0 = t[i, 0]
        t1 = t[i, 1]
        t2 = t[i, 2]
        for m in range(tr_start[i], tr_start[i + 1]):
            k = tr_k[m]
            f0 -= pf[k, 0]
            f1 -= pf[k, 1]
            f2 -= pf[k, 2]
            t0 += ptj[k, 0]
            t1 += ptj[k, 1]
            t2 += ptj[k, 2]
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        ri = r[i]
        for qw in range(wc_start[i], wc_start[i + 1]):
            b = wc_b[qw]
            if btype[b] == PLANE:
                # fast path for the commonest boundary
                n0 = bpar[b, 3]
                n1 = bpar[b, 4]
                n2 = bpar[b, 5]
                dist = (xi0 - bpar[b, 0]) * n0 + (xi1 - bpar[b, 1]) * n1 + (xi2 - bpar[b, 2]) * n2
                p0 = xi0 - dist * n0
                p1 = xi1 - dist * n1
                p2 = xi2 - dist * n2
            else:
                dist, n0, n1, n2, p0, p1, p2 = closest_point(btype[b], bpar[b], xi0, xi1, xi2)
            if dist >= ri:
                if wfn[i, b] != 0.0:
                    wfn[i, b] = 0.0
                    for c in range(3):
                        wforce[i, b, c] = 0.0
                    for c in range(NHIST):
                        whist[i, b, c] = 0.0
                continue
            delta = ri - dist
            a0 = p0 - xi0
            a1 = p1 - xi1
            a2 = p2 - xi2
            vr0 = v[i, 0] + w[i, 1] * a2 - w[i, 2] * a1 - bvel[b, 0]
            vr1 = v[i, 1] + w[i, 2] * a0 - w[i, 0] * a2 - bvel[b, 1]
            vr2 = v[i, 2] + w[i, 0] * a1 - w[i, 1] * a0 - bvel[b, 2]
            g0, g1, g2, m0, m1, m2, fns = _contact(
                table, mat[i], bmat[b], ri, 0.0, me[i], delta, n0, n1, n2, vr0, vr1, vr2,
                w[i, 0], w[i, 1], w[i, 2], ri, whist[i], b, dt, eacc, i)
            wforce[i, b, 0] = g0
            wforce[i, b, 1] = g1
            wforce[i, b, 2] = g2
            wfn[i, b] = fns
            f0 += g0
            f1 += g1
            f2 += g2
            t0 += a1 * g2 - a2 * g1 + m0
            t1 += a2 * g0 - a0 * g2 + m1
            t2 += a0 * g1 - a1 * g0 + m2
        if body[i] < 0:
            mi = me[i]
            f0 += mi * gravity[0]
            f1 += mi * gravity[1]
            f2 += mi * gravity[2]
            if alpha > 0.0:
                e = 0.0
                q = -alpha * abs(f0) * _sign(v[i, 0])
                fd[i, 0] = q
                e -= q * v[i, 0]
                q = -alpha * abs(f1) * _sign(v[i, 1])
                fd[i, 1] = q
                e -= q * v[i, 1]
                q = -alpha * abs(f2) * _sign(v[i, 2])
                fd[i, 2] = q
                e -= q * v[i, 2]
                q = -alpha * abs(t0) * _sign(w[i, 0])
                td[i, 0] = q
                e -= q * w[i, 0]
                q = -alpha * abs(t1) * _sign(w[i, 1])
                td[i, 1] = q
                e -= q * w[i, 1]
                q = -alpha * abs(t2) * _sign(w[i, 2])
                td[i, 2] = q
                e -= q * w[i, 2]
                eacc[i, E_LOCAL] += e * dt
            else:
                # the kicks add fd, td: a damped run's last values must not
                # go on acting once the damping is switched off
                for c in range(3):
                    fd[i, c] = 0.0
                    td[i, c] = 0.0
        f[i, 0] = f0
        f[i, 1] = f1
        f[i, 2] = f2
        t[i, 0] = t0
        t[i, 1] = t1
        t[i, 2] = t2


@nb.njit(cache=True, inline="always")
def _sign(a):
    if a > 0.0:
        return 1.0
    if a < 0.0:
        return -1.0
    return 0.0
