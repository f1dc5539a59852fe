"""Closest-point geometry of boundary surfaces (numba kernels).

Every boundary is a row ``par[0:16]`` of floats with a type code; entries
``par[0:3]`` are always its reference point, so translating a boundary is
``par[0:3] += u``.  :func:`closest_point` returns the distance ``d`` from a
sphere centre to the surface, writing the unit normal (from the surface
towards the centre) and the closest surface point; a sphere of radius ``R``
touches the surface when ``d < R`` with overlap ``R - d`` (m).

==== ============ ===========================================================
code name         parameters
==== ============ ===========================================================
0    plane        point p, unit normal n; one-sided half-space ``(x-p).n``
1    rectangle    centre, unit normal n, unit in-plane axis u, half sizes a, b
2    disc         centre, unit normal n, radius
3    cylinder     axis point, unit axis a, radius, axial range h0 <= h <= h1
4    cone         axis point, unit axis a, radius r0 at h0, r1 at h1 (frustum)
5    box          centre, half extents (axis aligned); solid, outside contact,
                  a centre inside is pushed out through the nearest face
==== ============ ===========================================================

Rectangles, discs, cylinders and cones are two-sided thin surfaces.
"""
from __future__ import annotations

import math

import numba as nb

PLANE, RECT, DISC, CYLINDER, CONE, BOX = 0, 1, 2, 3, 4, 5
NPAR = 16


@nb.njit(cache=True, inline="always")
def _finish(x0, x1, x2, c0, c1, c2, fallback0, fallback1, fallback2):
    d0 = x0 - c0
    d1 = x1 - c1
    d2 = x2 - c2
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if dist > 1e-300:
        return dist, d0 / dist, d1 / dist, d2 / dist, c0, c1, c2
    return dist, fallback0, fallback1, fallback2, c0, c1, c2


@nb.njit(cache=True)
def closest_point(code, par, x0, x1, x2):
    """Distance (m) from point ``x`` to boundary ``par`` of type ``code``,
    the unit normal (surface -> point) and the closest surface point:
    returns ``(dist, n0, n1, n2, c0, c1, c2)``."""
    if code == PLANE:
        n0, n1, n2 = par[3], par[4], par[5]
        dist = (x0 - par[0]) * n0 + (x1 - par[1]) * n1 + (x2 - par[2]) * n2
        return dist, n0, n1, n2, x0 - dist * n0, x1 - dist * n1, x2 - dist * n2
    if code == RECT:
        n0, n1, n2 = par[3], par[4], par[5]
        u0, u1, u2 = par[6], par[7], par[8]
        w0 = n1 * u2 - n2 * u1
        w1 = n2 * u0 - n0 * u2
        w2 = n0 * u1 - n1 * u0
        r0, r1, r2 = x0 - par[0], x1 - par[1], x2 - par[2]
        s = r0 * u0 + r1 * u1 + r2 * u2
        t = r0 * w0 + r1 * w1 + r2 * w2
        h = r0 * n0 + r1 * n1 + r2 * n2
        s = min(max(s, -par[9]), par[9])
        t = min(max(t, -par[10]), par[10])
        sg = 1.0 if h >= 0 else -1.0
        return _finish(x0, x1, x2, par[0] + s * u0 + t * w0, par[1] + s * u1 + t * w1,
                       par[2] + s * u2 + t * w2, sg * n0, sg * n1, sg * n2)
    if code == DISC:
        n0, n1, n2 = par[3], par[4], par[5]
        r0, r1, r2 = x0 - par[0], x1 - par[1], x2 - par[2]
        h = r0 * n0 + r1 * n1 + r2 * n2
        p0, p1, p2 = r0 - h * n0, r1 - h * n1, r2 - h * n2
        rho = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        if rho > par[6]:
            f = par[6] / rho
            p0 *= f
            p1 *= f
            p2 *= f
        sg = 1.0 if h >= 0 else -1.0
        return _finish(x0, x1, x2, par[0] + p0, par[1] + p1, par[2] + p2,
                       sg * n0, sg * n1, sg * n2)
    if code == CYLINDER or code == CONE:
        a0, a1, a2 = par[3], par[4], par[5]
        r0, r1, r2 = x0 - par[0], x1 - par[1], x2 - par[2]
        h = r0 * a0 + r1 * a1 + r2 * a2
        p0, p1, p2 = r0 - h * a0, r1 - h * a1, r2 - h * a2
        rho = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        if rho > 1e-300:
            e0, e1, e2 = p0 / rho, p1 / rho, p2 / rho
        else:
            # on the axis: any radial direction is as close; pick one normal to a
            if abs(a0) < 0.9:
                e0, e1, e2 = 0.0, -a2, a1
            else:
                e0, e1, e2 = a2, 0.0, -a0
            en = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            e0, e1, e2 = e0 / en, e1 / en, e2 / en
        if code == CYLINDER:
            rc = par[6]
            hc = min(max(h, par[7]), par[8])
        else:
            # closest point of the generator segment (r0,h0)-(r1,h1) in the (rho, h) plane
            ra, ha, rb, hb = par[6], par[7], par[8], par[9]
            g0, g1 = rb - ra, hb - ha
            gg = g0 * g0 + g1 * g1
            s = ((rho - ra) * g0 + (h - ha) * g1) / gg
            s = min(max(s, 0.0), 1.0)
            rc = ra + s * g0
            hc = ha + s * g1
        c0 = par[0] + hc * a0 + rc * e0
        c1 = par[1] + hc * a1 + rc * e1
        c2 = par[2] + hc * a2 + rc * e2
        return _finish(x0, x1, x2, c0, c1, c2, -e0, -e1, -e2)
    # BOX
    r0, r1, r2 = x0 - par[0], x1 - par[1], x2 - par[2]
    hx, hy, hz = par[3], par[4], par[5]
    q0 = min(max(r0, -hx), hx)
    q1 = min(max(r1, -hy), hy)
    q2 = min(max(r2, -hz), hz)
    if q0 != r0 or q1 != r1 or q2 != r2:
        return _finish(x0, x1, x2, par[0] + q0, par[1] + q1, par[2] + q2, 0.0, 0.0, 1.0)
    # centre inside: leave through the nearest face (negative distance)
    dx, dy, dz = hx - abs(r0), hy - abs(r1), hz - abs(r2)
    if dx <= dy and dx <= dz:
        sg = 1.0 if r0 >= 0 else -1.0
        return -dx, sg, 0.0, 0.0, par[0] + sg * hx, x1, x2
    if dy <= dz:
        sg = 1.0 if r1 >= 0 else -1.0
        return -dy, 0.0, sg, 0.0, x0, par[1] + sg * hy, x2
    sg = 1.0 if r2 >= 0 else -1.0
    return -dz, 0.0, 0.0, sg, x0, x1, par[2] + sg * hz
