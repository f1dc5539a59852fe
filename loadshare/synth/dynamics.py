"""Vehicle–track dynamics of one passage (orchestration of the kernels).

The track of :mod:`loadshare.synth.track` carries moving wheels, each an
unsprung mass ``m_w`` with its static load ``P``, on a linearised Hertz
contact spring that may separate::

    m_w z_w'' = P - F,     F = k_H max(z_w - N(x_w) u - r(x_w), 0)

where ``r`` is the vertical irregularity under the wheel (rail roughness of
that rail plus, where present, the dip of a wheel flat).  ``M u'' + C u' +
K u = sum N^T F - sum L^T G``, ``G`` the deviations of nonlinear ballast
halves from their linear spring.  Integrated with Newmark's average
acceleration rule at the step ``dt`` (see :mod:`loadshare.synth.kernels`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from loadshare.synth.kernels import band_cholesky, newmark_passage
from loadshare.synth.track import TrackModel
from loadshare.synth.vehicles import hertz_stiffness


def to_band(A, p: int) -> np.ndarray:
    """Lower symmetric band storage ``ab[i-j, j] = A[i, j]`` of a sparse matrix."""
    coo = A.tocoo()
    keep = coo.row >= coo.col
    ab = np.zeros((p + 1, A.shape[0]))
    np.add.at(ab, (coo.row[keep] - coo.col[keep], coo.col[keep]), coo.data[keep])
    return ab


@dataclass
class Observables:
    """Linear read-outs of the state: ``c_u (w.u) + c_v (w.v) + c_a (w.a) [+ G_k]``."""

    names: list
    dof: np.ndarray
    w: np.ndarray
    c: np.ndarray
    nl: np.ndarray

    @classmethod
    def build(cls, rows):
        """``rows``: list of ``(name, dofs, weights, (c_u, c_v, c_a), nl_index)``."""
        n = len(rows)
        dof = np.zeros((n, 4), dtype=np.int64)
        w = np.zeros((n, 4))
        c = np.zeros((n, 3))
        nl = np.full(n, -1, dtype=np.int64)
        for i, (name, d, wt, cc, k) in enumerate(rows):
            dof[i, :len(d)] = d
            w[i, :len(wt)] = wt
            c[i] = cc
            nl[i] = -1 if k is None else k
        return cls([r[0] for r in rows], dof, w, c, nl)


class PassageSimulator:
    """Factorises the Newmark matrix of a track once; simulates passages.

    Parameters
    ----------
    track : TrackModel
    dt : float
        Time step [s].
    laws : dict ``(sleeper, side) -> SupportLaw``, optional
        Nonlinear ballast halves (the linear spring ``k0`` stays in ``K``).
    """

    def __init__(self, track: TrackModel, dt: float, laws=None):
        self.track = track
        self.dt = float(dt)
        p = track.half_bandwidth
        a0, a1 = 4.0 / dt ** 2, 2.0 / dt
        A = track.K + a0 * track.M + a1 * track.C
        L = to_band(A, p)
        band_cholesky(L)
        n = A.shape[0]
        self.Lt = np.zeros((n + p, p + 1))
        self.Lt[:n] = L.T
        for k in range(1, p + 1):
            self.Lt[n - k:n, k] = 0.0  # entries beyond the matrix
        self.dinv = 1.0 / L[0]
        self.Ainv = np.linalg.inv(A.toarray())
        pattern = (abs(track.M) + abs(track.C)).tocsr()
        pattern.sort_indices()
        self.indptr = pattern.indptr.astype(np.int64)
        self.indices = pattern.indices.astype(np.int64)
        self.m_data = _on_pattern(track.M, pattern)
        self.c_data = _on_pattern(track.C, pattern)
        self.laws = dict(laws or {})
        keys = list(self.laws)
        self.nl_keys = keys
        self.nl_dof = np.zeros((len(keys), 2), dtype=np.int64)
        self.nl_w = np.zeros((len(keys), 2))
        self.nl_par = np.zeros((len(keys), 5))
        for i, key in enumerate(keys):
            d, w = track.half(*key)
            self.nl_dof[i], self.nl_w[i] = d, w
            self.nl_par[i] = self.laws[key].as_row()

    def nl_index(self, sleeper: int, side: int):
        try:
            return self.nl_keys.index((sleeper, side))
        except ValueError:
            return None

    def run(self, wheels, speed, direction, x_front0, n_steps, rough, rough_x0, rough_dx, obs: Observables,
            ramp_len=3.0, accel=0.0):
        """Simulate ``n_steps`` steps; returns ``(out[n_steps, n_obs], max_newton_iterations)``.

        ``x_front0`` is the front coupler position at ``t = 0`` [m]; the
        train moves toward ``direction`` (+1/-1) at ``speed`` [m/s] at
        ``t = 0`` with the constant acceleration ``accel`` [m/s^2], so the
        front coupler is at ``x_front0 + direction (speed t + accel t^2 / 2)``
        (it must not stop within ``n_steps``).
        """
        t_end = n_steps * self.dt
        if speed <= 0.0 or speed + accel * t_end <= 0.0:
            raise ValueError(f"the train must keep moving: {speed} m/s at {accel} m/s2 for {t_end:.2f} s")
        tr = self.track
        x_min = tr.x_nodes[0] + 1e-9
        x_max = tr.x_nodes[-1] - 1e-9
        kH = np.array([hertz_stiffness(P, D) for P, D in zip(wheels.load_N, wheels.diameter_m)])
        out = np.zeros((int(n_steps), len(obs.names)))
        it = newmark_passage(self.Lt, self.dinv, self.indptr, self.indices, self.m_data, self.c_data, self.Ainv, self.dt, int(n_steps),
                             float(tr.x_nodes[0]), float(tr.le), tr.elem_dof,
                             wheels.rail.astype(np.int64), wheels.offset_m.astype(float),
                             wheels.load_N.astype(float), wheels.mass_kg.astype(float), kH,
                             wheels.flat_len_m, wheels.flat_depth_m, wheels.flat_phase_m,
                             np.pi * wheels.diameter_m,
                             float(x_front0), float(direction), float(speed), float(accel), x_min, x_max,
                             float(ramp_len),
                             np.ascontiguousarray(rough, dtype=float), float(rough_x0), float(rough_dx),
                             self.nl_dof, self.nl_w, self.nl_par,
                             obs.dof, obs.w, obs.c, obs.nl, out)
        return out, it



def _on_pattern(A, pattern):
    """Values of ``A`` on the (sorted) CSR pattern ``pattern`` (zeros elsewhere)."""
    A = A.tocsr()
    out = np.zeros(pattern.nnz)
    for i in range(pattern.shape[0]):
        lo, hi = pattern.indptr[i], pattern.indptr[i + 1]
        cols = pattern.indices[lo:hi]
        row = A.getrow(i)
        lut = dict(zip(row.indices, row.data))
        out[lo:hi] = [lut.get(c, 0.0) for c in cols]
    return out
