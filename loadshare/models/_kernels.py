"""Numba kernels of the passage superposition (small, no orchestration)."""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def superpose_axles(t, x_front0, vdir, t_ref, axle_shift, loads, start, stop, node_x, cols, out):
    """out[i] += Σ_a loads[a] · Σ_m N_m(x_a(t_i)) · cols[2e + m]  (in place).

    ``x_a(t) = x_front0 + vdir (t − t_ref) − axle_shift[a]``; samples
    ``start[a] <= i < stop[a]`` are those with axle ``a`` on the rail
    ``[node_x[0], node_x[-1]]``; ``N`` are the cubic Hermite shape functions
    of the element ``e`` holding the axle."""
    n_nodes = node_x.shape[0]
    r = cols.shape[1]
    for a in range(loads.shape[0]):
        q = loads[a]
        if q == 0.0:
            continue
        for i in range(start[a], stop[a]):
            x = x_front0 + vdir * (t[i] - t_ref) - axle_shift[a]
            if x < node_x[0] or x > node_x[n_nodes - 1]:
                continue
            lo = 0
            hi = n_nodes - 1
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if node_x[mid] <= x:
                    lo = mid
                else:
                    hi = mid
            L = node_x[lo + 1] - node_x[lo]
            xi = (x - node_x[lo]) / L
            x2 = xi * xi
            x3 = x2 * xi
            n0 = q * (1.0 - 3.0 * x2 + 2.0 * x3)
            n1 = q * L * (xi - 2.0 * x2 + x3)
            n2 = q * (3.0 * x2 - 2.0 * x3)
            n3 = q * L * (x3 - x2)
            d = 2 * lo
            for c in range(r):
                out[i, c] += n0 * cols[d, c] + n1 * cols[d + 1, c] + n2 * cols[d + 2, c] + n3 * cols[d + 3, c]


@numba.njit(cache=True, nogil=True)
def winkler_axles(t, x_front0, vdir, t_ref, axle_shift, loads, start, stop, x_ch, beta, scale, out):
    """out[i, c] += scale · loads[a] · e^{−β|s|}(cos β|s| + sin β|s|),  s = x_ch[c] − x_a(t_i).

    ``scale = β / (2u)`` (m/N) turns the Zimmermann shape into deflection."""
    for a in range(loads.shape[0]):
        q = loads[a] * scale
        if q == 0.0:
            continue
        for i in range(start[a], stop[a]):
            xa = x_front0 + vdir * (t[i] - t_ref) - axle_shift[a]
            for c in range(x_ch.shape[0]):
                bx = beta * abs(x_ch[c] - xa)
                out[i, c] += q * np.exp(-bx) * (np.cos(bx) + np.sin(bx))
