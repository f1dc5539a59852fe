"""Influence lines recovered from whole passages by linear deconvolution.

Under a linear, quasi-static track every measured history is a
superposition of one influence line per axle:

    y_k(t) = sum_j P_j g(xi_jk(t)),     xi_jk(t) = d v (t - t_jk)          (1)

with ``y_k`` the signal of sleeper (or channel) ``k`` [m or N], ``P_j`` the
load of axle ``j`` [N], ``t_jk`` the time the axle is above the sensor [s],
``d`` the direction, ``v`` the speed [m/s] and ``xi`` the distance the axle
has travelled past the sensor [m].  ``g(xi)`` [m/N or N/N] is the quantity
the paper samples at one instant and one axle; here it is estimated from
every sample of every axle of every passage, so neighbouring axles are
separated rather than mixed in.

``g`` is piecewise linear on nodes ``xi_n`` (hat functions ``phi_n``),
zero beyond ``|xi| > half_width_m``; (1) is then linear in the node values
and solved by regularised least squares (a small second-difference penalty
keeps the grid well posed where data are thin).  The axle loads enter as
known relative weights; :func:`fit_influence` alternates between ``g`` and
the ``P_j`` of each passage (a rank-one problem) and fixes the scale so that
the first vehicle carries its nominal load.

Per-passage normal equations are kept, so a bootstrap over passages costs
one small solve per resample.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal as sps


def lowpass_zero_phase(y, fs, cutoff_hz, order=4):
    """Zero-phase Butterworth low-pass (forward-backward), NaN-tolerant at the ends.

    Second-order sections: the transfer-function form loses precision as the
    cutoff falls toward a small fraction of ``fs`` [Hz]; the sections do not.
    """
    if cutoff_hz is None or cutoff_hz >= 0.45 * fs:
        return y
    sos = sps.butter(order, cutoff_hz, fs=fs, output="sos")
    good = np.isfinite(y)
    if good.all():
        return sps.sosfiltfilt(sos, y)
    out = np.full_like(y, np.nan)
    if good.sum() > 9 * (order + 2):  # three times the filter's padding
        idx = np.arange(y.size)
        filled = np.interp(idx, idx[good], y[good])
        out[good] = sps.sosfiltfilt(sos, filled)[good]
    return out


def hat_weights(xi, nodes):
    """Interpolation weights of ``xi`` on a uniform node grid: (i0, w0, w1), outside -> i0 = -1."""
    h = nodes[1] - nodes[0]
    u = (xi - nodes[0]) / h
    i0 = np.floor(u).astype(np.int64)
    w1 = u - i0
    inside = (i0 >= 0) & (i0 < nodes.size - 1)
    i0 = np.where(inside, i0, -1)
    return i0, 1.0 - w1, w1


def design_matrix(xi, loads, nodes):
    """Rows: samples; columns: nodes.  ``xi`` (n_samples, n_axles) [m], ``loads`` (n_axles,) [N]."""
    n, J = xi.shape
    A = np.zeros((n, nodes.size))
    rows = np.arange(n)
    for j in range(J):
        i0, w0, w1 = hat_weights(xi[:, j], nodes)
        m = i0 >= 0
        np.add.at(A, (rows[m], i0[m]), loads[j] * w0[m])
        np.add.at(A, (rows[m], i0[m] + 1), loads[j] * w1[m])
    return A


def axle_basis(xi, nodes, g):
    """Columns ``g(xi_j(t))`` per axle: (n_samples, n_axles)."""
    out = np.zeros(xi.shape)
    for j in range(xi.shape[1]):
        i0, w0, w1 = hat_weights(xi[:, j], nodes)
        m = i0 >= 0
        out[m, j] = w0[m] * g[i0[m]] + w1[m] * g[i0[m] + 1]
    return out


@dataclass
class PassageSamples:
    """Samples of one passage prepared for the deconvolution.

    ``xi[k]`` (n_k, n_axles) distances past each sensor; ``y[k]`` (n_k,) values.
    """

    passage: str
    xi: list
    y: list
    loads_N: np.ndarray
    first_vehicle: np.ndarray  # bool per axle
    nominal_N: np.ndarray


@dataclass
class InfluenceLine:
    """A fitted influence line ``g(xi)`` with what is needed to resample it."""

    nodes_m: np.ndarray
    g: np.ndarray  # per unit axle load
    normals: np.ndarray  # (P, K, n, n)
    rhs: np.ndarray  # (P, K, n)
    penalty: np.ndarray
    loads_N: list  # per passage, fitted axle loads
    residual_rms: float
    passages: list

    def __call__(self, xi):
        return np.interp(xi, self.nodes_m, self.g, left=0.0, right=0.0)

    def solve(self, passage_weights, sensor=None):
        """Re-solve with passages weighted (bootstrap counts) [and one sensor only]."""
        w = np.asarray(passage_weights, dtype=float)
        if sensor is None:
            N = np.einsum("p,pkij->ij", w, self.normals)
            b = np.einsum("p,pki->i", w, self.rhs)
        else:
            N = np.einsum("p,pij->ij", w, self.normals[:, sensor])
            b = np.einsum("p,pi->i", w, self.rhs[:, sensor])
        return np.linalg.solve(N + self.penalty, b)


def _penalty(n, strength):
    D = np.diff(np.eye(n), 2, axis=0)
    return strength * (D.T @ D)


def fit_influence(samples: list[PassageSamples], *, half_width_m=4.0, step_m=0.1, n_iter=3,
                  smooth=1e-3, fit_loads=True):
    """Estimate ``g`` on ``[-half_width_m, half_width_m]`` from passages (Eq. 1 above)."""
    nodes = np.arange(-half_width_m, half_width_m + 0.5 * step_m, step_m)
    n = nodes.size
    P = len(samples)
    K = max(len(s.xi) for s in samples)
    loads = [np.asarray(s.loads_N, dtype=float).copy() for s in samples]
    for s, L in zip(samples, loads):
        bad = ~np.isfinite(L)
        L[bad] = s.nominal_N[bad]
    g = None
    for it in range(n_iter if fit_loads else 1):
        normals = np.zeros((P, K, n, n))
        rhs = np.zeros((P, K, n))
        for p, s in enumerate(samples):
            for k, (xi, y) in enumerate(zip(s.xi, s.y)):
                m = np.isfinite(y)
                if m.sum() == 0:
                    continue
                A = design_matrix(xi[m], loads[p], nodes)
                normals[p, k] = A.T @ A
                rhs[p, k] = A.T @ y[m]
        N = normals.sum(axis=(0, 1))
        scale = np.trace(N) / n if np.trace(N) > 0 else 1.0
        pen = _penalty(n, smooth * scale)
        g = np.linalg.solve(N + pen, rhs.sum(axis=(0, 1)))
        if not fit_loads or it == n_iter - 1:
            break
        # loads of each passage given g (linear), then fix the scale by the first vehicle
        for p, s in enumerate(samples):
            B = np.vstack([axle_basis(xi, nodes, g)[np.isfinite(y)] for xi, y in zip(s.xi, s.y)])
            yy = np.concatenate([y[np.isfinite(y)] for y in s.y])
            sol, *_ = np.linalg.lstsq(B, yy, rcond=None)
            seen = np.abs(B).sum(axis=0) > 0
            loads[p] = np.where(seen, sol, loads[p])
        ref = np.concatenate([L[s.first_vehicle] / s.nominal_N[s.first_vehicle]
                              for s, L in zip(samples, loads)])
        ref = ref[np.isfinite(ref) & (ref > 0)]
        if ref.size:
            c = float(np.median(ref))
            loads = [L / c for L in loads]
    # residual RMS of the final fit
    ss, cnt = 0.0, 0
    for p, s in enumerate(samples):
        for xi, y in zip(s.xi, s.y):
            m = np.isfinite(y)
            r = y[m] - axle_basis(xi[m], nodes, g) @ loads[p]
            ss += float(r @ r)
            cnt += r.size
    return InfluenceLine(nodes, g, normals, rhs, pen, loads, float(np.sqrt(ss / max(cnt, 1))),
                         [s.passage for s in samples])
