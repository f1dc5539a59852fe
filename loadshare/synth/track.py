"""Structural model of a ballasted track: two FE rails on discrete rail seats.

Model (all SI, displacements positive downward)
-----------------------------------------------
* Each rail is an Euler–Bernoulli beam, ``EI w'''' + m_r w'' = q``, cut into
  ``elements_per_bay`` cubic Hermite elements per sleeper bay (DOFs per node:
  deflection ``w`` [m] and slope ``theta = dw/dx`` [-]).  Element matrices::

      K_e = EI/l^3 [[12, 6l, -12, 6l], [6l, 4l^2, -6l, 2l^2],
                    [-12, -6l, 12, -6l], [6l, 2l^2, -6l, 4l^2]]
      M_e = m_r l/420 [[156, 22l, 54, -13l], [22l, 4l^2, 13l, -3l^2],
                       [54, 13l, 156, -22l], [-13l, -3l^2, -22l, 4l^2]]

  The rail overhangs the first and last sleeper by one bay with free ends.
* Each sleeper is rigid with heave ``z`` [m] and roll ``phi`` [rad]; the
  vertical displacement of its point at lateral position ``y`` [m] (negative
  on the left) is ``z + y phi``.  Mass ``m_s`` [kg], roll inertia ``J_s``
  [kg m^2].
* Rail seat (railpad): spring ``k_p`` [N/m] and dashpot ``c_p`` [N s/m]
  between the rail node above the sleeper and the sleeper point ``y = ±y_r``.
* Ballast under each sleeper half: spring ``k_b`` [N/m] and dashpot ``c_b``
  [N s/m] at ``y = ±y_b`` (centroid of the half), one value per half so that
  support effects can act on single halves.  Its reaction
  ``R = k_b (z ± y_b phi) + c_b d/dt(z ± y_b phi)`` is the *support reaction*
  whose shares define the true load-sharing ratios.

Assembled: ``M u'' + C u' + K u = f(t)``.  A vertical force ``F`` at ``x`` on
a rail enters through the Hermite shape functions ``N(x)`` of the element
that holds ``x`` (``f += N(x)^T F``), and the rail deflection under it is
``N(x) u``.  DOFs are numbered by position along the track, so the matrices
are banded (half bandwidth about ``5 * elements_per_bay``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


@dataclass(frozen=True)
class TrackParams:
    """Physical parameters of the track (SI).

    The railpad and ballast values of the presets are chosen so that the
    single-axle sharing ratios match Table 1 of the reference paper (see
    :mod:`loadshare.synth.config`).
    """

    sleeper_spacing_m: float = 0.6
    n_sleepers: int = 41
    elements_per_bay: int = 2
    rail_E_Pa: float = 2.06e11
    rail_I_m4: float = 3217e-8
    rail_mass_kg_m: float = 60.64
    rail_seat_y_m: float = 0.75
    pad_k_N_m: float = 3.0e8
    pad_c_Ns_m: float = 5.0e4
    sleeper_mass_kg: float = 275.0
    sleeper_length_m: float = 2.5
    ballast_y_m: float = 0.625
    ballast_k_N_m: float = 3.60e7
    ballast_c_Ns_m: float = 4.0e4
    gauge_m: float = 1.435

    @property
    def rail_EI(self) -> float:
        return self.rail_E_Pa * self.rail_I_m4

    @property
    def sleeper_roll_inertia(self) -> float:
        """Roll inertia of a uniform rigid bar, ``m L^2 / 12`` [kg m^2]."""
        return self.sleeper_mass_kg * self.sleeper_length_m ** 2 / 12.0


def hermite(xi: float, le: float) -> np.ndarray:
    """Cubic Hermite shape functions at ``xi = (x - x_e)/l`` in [0, 1]."""
    x2, x3 = xi * xi, xi * xi * xi
    return np.array([1 - 3 * x2 + 2 * x3, le * (xi - 2 * x2 + x3), 3 * x2 - 2 * x3, le * (x3 - x2)])


class TrackModel:
    """Assembled FE track with per-half ballast stiffness and damping.

    Parameters
    ----------
    params : TrackParams
    x_first_sleeper : float
        Position of the first (lowest ``x``) sleeper [m].
    ballast_k, ballast_c : (n_sleepers, 2) arrays, optional
        Per-half ballast stiffness [N/m] and damping [N s/m] (column 0 left,
        1 right); default the uniform values of ``params``.
    """

    def __init__(self, params: TrackParams, x_first_sleeper: float, ballast_k=None, ballast_c=None):
        p = params
        self.params = p
        ns, ne, a = p.n_sleepers, p.elements_per_bay, p.sleeper_spacing_m
        self.x_sleepers = x_first_sleeper + a * np.arange(ns)
        self.le = a / ne
        n_el = (ns + 1) * ne
        self.x_nodes = x_first_sleeper - a + self.le * np.arange(n_el + 1)
        self.n_nodes = n_el + 1
        self.n_elements = n_el
        self.ballast_k = np.full((ns, 2), p.ballast_k_N_m) if ballast_k is None else np.asarray(ballast_k, float)
        self.ballast_c = np.full((ns, 2), p.ballast_c_Ns_m) if ballast_c is None else np.asarray(ballast_c, float)
        # DOF numbering by position: per rail node (wL, thL, wR, thR), and the
        # sleeper's (z, phi) right after the rail nodes above it.
        self.seat_node = ne * (np.arange(ns) + 1)
        dof = 0
        self.rail_dof = np.zeros((2, self.n_nodes, 2), dtype=np.int64)
        self.sleeper_dof = np.zeros((ns, 2), dtype=np.int64)
        sl_at = {int(nd): i for i, nd in enumerate(self.seat_node)}
        for nd in range(self.n_nodes):
            for r in range(2):
                self.rail_dof[r, nd] = (dof, dof + 1)
                dof += 2
            if nd in sl_at:
                self.sleeper_dof[sl_at[nd]] = (dof, dof + 1)
                dof += 2
        self.n_dof = dof
        self.elem_dof = np.zeros((2, n_el, 4), dtype=np.int64)
        for r in range(2):
            for e in range(n_el):
                self.elem_dof[r, e] = np.r_[self.rail_dof[r, e], self.rail_dof[r, e + 1]]
        self.y_rail = np.array([-p.rail_seat_y_m, p.rail_seat_y_m])
        self.y_ballast = np.array([-p.ballast_y_m, p.ballast_y_m])
        self._assemble()

    # ------------------------------------------------------------------ assembly
    def _assemble(self):
        p, le = self.params, self.le
        EI, m = p.rail_EI, p.rail_mass_kg_m
        ke = EI / le ** 3 * np.array([[12, 6 * le, -12, 6 * le], [6 * le, 4 * le ** 2, -6 * le, 2 * le ** 2],
                                      [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le ** 2, -6 * le, 4 * le ** 2]])
        me = m * le / 420 * np.array([[156, 22 * le, 54, -13 * le], [22 * le, 4 * le ** 2, 13 * le, -3 * le ** 2],
                                      [54, 13 * le, 156, -22 * le], [-13 * le, -3 * le ** 2, -22 * le, 4 * le ** 2]])
        rows, cols, kv, mv, cv = [], [], [], [], []

        def add(idx, w, kval, mval, cval):
            # adds coefficient * (w w^T) on the DOFs idx
            for i, wi in zip(idx, w):
                for j, wj in zip(idx, w):
                    rows.append(i); cols.append(j)
                    kv.append(kval * wi * wj); mv.append(mval * wi * wj); cv.append(cval * wi * wj)

        for r in range(2):
            for e in range(self.n_elements):
                d = self.elem_dof[r, e]
                for i in range(4):
                    for j in range(4):
                        rows.append(d[i]); cols.append(d[j])
                        kv.append(ke[i, j]); mv.append(me[i, j]); cv.append(0.0)
        for s in range(p.n_sleepers):
            z, ph = self.sleeper_dof[s]
            add([z], [1.0], 0.0, p.sleeper_mass_kg, 0.0)
            add([ph], [1.0], 0.0, p.sleeper_roll_inertia, 0.0)
            for r in range(2):
                wr = self.rail_dof[r, self.seat_node[s], 0]
                add([wr, z, ph], [1.0, -1.0, -self.y_rail[r]], p.pad_k_N_m, 0.0, p.pad_c_Ns_m)
                add([z, ph], [1.0, self.y_ballast[r]], self.ballast_k[s, r], 0.0, self.ballast_c[s, r])
        n = self.n_dof
        self.K = sp.csr_matrix((kv, (rows, cols)), shape=(n, n))
        self.M = sp.csr_matrix((mv, (rows, cols)), shape=(n, n))
        self.C = sp.csr_matrix((cv, (rows, cols)), shape=(n, n))
        coo = self.K + self.M
        coo = coo.tocoo()
        self.half_bandwidth = int(np.max(np.abs(coo.row - coo.col)))

    # ------------------------------------------------------------------ helpers
    def point(self, rail: int, x: float):
        """DOF indices and Hermite weights of the rail deflection at ``x``."""
        e = int(np.clip(np.floor((x - self.x_nodes[0]) / self.le), 0, self.n_elements - 1))
        xi = (x - self.x_nodes[e]) / self.le
        return self.elem_dof[rail, e], hermite(xi, self.le)

    def half(self, sleeper: int, side: int):
        """DOFs and weights of the ballast-half displacement ``z ± y_b phi``."""
        return self.sleeper_dof[sleeper], np.array([1.0, self.y_ballast[side]])

    def sleeper_point(self, sleeper: int, y: float):
        """DOFs and weights of the sleeper displacement at lateral ``y``."""
        return self.sleeper_dof[sleeper], np.array([1.0, float(y)])

    def seat(self, sleeper: int, rail: int):
        """DOFs and weights of the railpad compression (rail minus sleeper seat)."""
        z, ph = self.sleeper_dof[sleeper]
        return (np.array([self.rail_dof[rail, self.seat_node[sleeper], 0], z, ph]),
                np.array([1.0, -1.0, -self.y_rail[rail]]))

    def sleeper_index(self, x: float) -> int:
        i = int(round((x - self.x_sleepers[0]) / self.params.sleeper_spacing_m))
        if i < 0 or i >= self.params.n_sleepers or abs(self.x_sleepers[i] - x) > 1e-6:
            raise ValueError(f"no sleeper at x = {x} m")
        return i

    # ------------------------------------------------------------------ statics
    def static(self, loads, laws=None, tol=1e-9, max_iter=60):
        """Static response to wheel loads, with optional nonlinear support laws.

        ``loads``: iterable of ``(rail, x, P)`` (P [N], downward).  ``laws``:
        dict ``(sleeper, side) -> SupportLaw`` replacing the linear ballast
        spring of those halves (solved by Newton on the full stiffness).
        Returns ``(u, reactions)`` with ``reactions`` (n_sleepers, 2) the
        ballast support reactions [N] (upward on the sleeper, positive).
        """
        f = np.zeros(self.n_dof)
        for rail, x, P in loads:
            idx, w = self.point(int(rail), float(x))
            f[idx] += w * P
        K = self.K.tocsc()
        laws = laws or {}
        u = spla.spsolve(K, f)
        if laws:
            keys = list(laws)
            for _ in range(max_iter):
                # K contains k0 for every half; the law replaces that spring
                r = K @ u - f
                Kt = K.tolil(copy=True)
                for (s, side) in keys:
                    idx, wv = self.half(s, side)
                    w = float(wv @ u[idx])
                    law = laws[(s, side)]
                    k0 = self.ballast_k[s, side]
                    g, dg = law.force(w, 0.0, 0.0)
                    r[idx] += wv * (g - k0 * w)
                    for a_, wa in zip(idx, wv):
                        for b_, wb in zip(idx, wv):
                            Kt[a_, b_] += (dg - k0) * wa * wb
                du = spla.spsolve(Kt.tocsc(), -r)
                u += du
                if np.max(np.abs(du)) < tol:
                    break
        reac = np.zeros((self.params.n_sleepers, 2))
        for s in range(self.params.n_sleepers):
            for side in range(2):
                idx, wv = self.half(s, side)
                w = float(wv @ u[idx])
                if (s, side) in laws:
                    reac[s, side] = laws[(s, side)].force(w, 0.0, 0.0)[0]
                else:
                    reac[s, side] = self.ballast_k[s, side] * w
        return u, reac


@dataclass(frozen=True)
class SupportLaw:
    """Ballast support force of one sleeper half, ``R(w, w')`` [N].

    With the engaged compression ``e = w - gap`` [m]::

        e > 0:            R = k0 e (1 + (e / w_ref)^n) + c0 w'
        e <= 0, gap > 0:  R = 0            (voided: the sleeper hangs)
        e <= 0, gap = 0:  R = k0 e + c0 w' (linear, preloaded ballast)

    ``w_ref = inf`` gives the linear spring; ``k0`` [N/m], ``c0`` [N s/m].
    """

    k0: float
    c0: float
    gap: float = 0.0
    w_ref: float = np.inf
    n: float = 1.0

    def force(self, w, wdot, dwdot_dw):
        """``(R, dR/dw)`` where ``w'`` depends on ``w`` by ``dwdot_dw``."""
        e = w - self.gap
        if e > 0:
            if np.isfinite(self.w_ref):
                q = (e / self.w_ref) ** self.n
                return self.k0 * e * (1 + q) + self.c0 * wdot, self.k0 * (1 + (self.n + 1) * q) + self.c0 * dwdot_dw
            return self.k0 * e + self.c0 * wdot, self.k0 + self.c0 * dwdot_dw
        if self.gap > 0:
            return 0.0, 0.0
        return self.k0 * e + self.c0 * wdot, self.k0 + self.c0 * dwdot_dw

    def as_row(self):
        """Numeric row for the time-integration kernel."""
        return np.array([self.k0, self.c0, self.gap, self.w_ref if np.isfinite(self.w_ref) else -1.0, self.n])
