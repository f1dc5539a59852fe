"""Rail on discrete sleeper supports, condensed to the sleeper displacements.

The track is one Euler-Bernoulli beam of bending stiffness ``EI`` [N m^2]
(both rails together) resting on point supports at the sleepers
``x_k`` [m], one support spring ``k_k`` [N/m] per sleeper (both rail seats
together).  Quasi-static equilibrium, with the beam condensed onto the
vertical displacement ``w_k`` of the rail above each sleeper:

    S w + R(w) = T(x)^T P                                          (1)

``S`` is the beam's stiffness condensed onto the sleeper DOFs (Hermite
cubic elements between and at the sleepers, every other DOF statically
condensed), ``T(x)`` is the load transfer row of a unit point load at ``x``
(the exact share of the condensed beam's nodal load; it sums to 1), ``P``
the axle load [N].  For linear supports ``R = K w`` with ``K = diag(k)``:

    w = F T^T P,   F = (S + K)^{-1}        (flexibility, m/N)       (2)

and the influence line of sleeper ``k`` for a unit load at ``x`` is
``G_k(x) = [T(x) F]_k``.  The support reaction is ``R_k = k_k w_k`` and the
reactions of one unit load sum to one (vertical equilibrium; tested).

A support law that departs from linear at a few sleepers ``V`` is written
as the *deficit* ``D_v(w_v) = k_v w_v - R_v(w_v)`` and (1) becomes

    w = w_lin + F[:, V] D_V(w_V)                                    (3)

a small nonlinear system in ``w_V`` only (Woodbury), solved per time sample.
The sleeper is taken rigidly fastened to the rail, so the sleeper
displacement is ``w_k`` (rail pad compliance lumped into ``k_k``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: second moment of area of one rail [m^4]
RAIL_I_M4 = {"CHN60N": 3.217e-5, "CHN60": 3.217e-5, "60": 3.217e-5, "UIC60": 3.055e-5,
             "60E1": 3.038e-5, "CHN50": 2.037e-5, "50": 2.037e-5, "CHN75": 4.489e-5}
RAIL_E_PA = 2.06e11


def track_bending_stiffness(rail: str | None) -> float:
    """Bending stiffness of the two rails of a track, ``2 E I`` [N m^2].

    Unknown rail names fall back to the 60 kg/m rail (CHN60N).
    """
    key = (rail or "").upper().replace(" ", "").replace("KG", "")
    return 2.0 * RAIL_E_PA * RAIL_I_M4.get(key, RAIL_I_M4["CHN60N"])


def _element_stiffness(EI: float, L: float) -> np.ndarray:
    c = EI / L**3
    return c * np.array([[12, 6 * L, -12, 6 * L],
                         [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                         [-12, -6 * L, 12, -6 * L],
                         [6 * L, 2 * L * L, -6 * L, 4 * L * L]])


def _hermite(xi: np.ndarray, L: float) -> np.ndarray:
    """Cubic Hermite shape functions at local coordinate ``xi`` in [0, 1]."""
    return np.stack([1 - 3 * xi**2 + 2 * xi**3, L * (xi - 2 * xi**2 + xi**3),
                     3 * xi**2 - 2 * xi**3, L * (-xi**2 + xi**3)], axis=-1)


@dataclass
class CondensedBeam:
    """Beam on the sleeper grid ``x_sleeper_m``, condensed onto the sleepers.

    Parameters
    ----------
    x_sleeper_m : increasing sleeper positions [m]
    EI : bending stiffness of the track (two rails) [N m^2]
    elements_per_bay : beam elements between two sleepers
    grid_per_bay : load positions per bay on which the influence is tabulated
    """

    x_sleeper_m: np.ndarray
    EI: float
    elements_per_bay: int = 4
    grid_per_bay: int = 24

    def __post_init__(self):
        xs = np.asarray(self.x_sleeper_m, float)
        if xs.ndim != 1 or xs.size < 3 or np.any(np.diff(xs) <= 0):
            raise ValueError("sleeper positions must be an increasing list of at least 3")
        self.x_sleeper_m = xs
        bay = float(np.median(np.diff(xs)))
        m = self.elements_per_bay
        # nodes: sleepers, m-1 interior nodes per bay, half a bay of overhang each end
        nodes = [xs[0] - bay / 2]
        for a, b in zip(xs[:-1], xs[1:]):
            nodes.extend(np.linspace(a, b, m + 1)[:-1])
        nodes.extend([xs[-1], xs[-1] + bay / 2])
        nodes = np.asarray(nodes)
        n = nodes.size
        K = np.zeros((2 * n, 2 * n))
        for e in range(n - 1):
            L = nodes[e + 1] - nodes[e]
            idx = np.arange(2 * e, 2 * e + 4)
            K[np.ix_(idx, idx)] += _element_stiffness(self.EI, L)
        sleeper_node = np.searchsorted(nodes, xs)
        r = 2 * sleeper_node
        c = np.setdiff1d(np.arange(2 * n), r)
        Kcc_inv_Kcr = np.linalg.solve(K[np.ix_(c, c)], K[np.ix_(c, r)])
        self.S = K[np.ix_(r, r)] - K[np.ix_(r, c)] @ Kcc_inv_Kcr
        self.S = 0.5 * (self.S + self.S.T)
        # load transfer on a fine grid of positions
        xg = np.linspace(nodes[0], nodes[-1], int(round((nodes[-1] - nodes[0]) / bay * self.grid_per_bay)) + 1)
        e = np.clip(np.searchsorted(nodes, xg, side="right") - 1, 0, n - 2)
        Le = nodes[e + 1] - nodes[e]
        N = _hermite((xg - nodes[e]) / Le, 1.0) * np.stack([np.ones_like(Le), Le, np.ones_like(Le), Le], -1)
        f = np.zeros((xg.size, 2 * n))
        rows = np.arange(xg.size)
        for a in range(4):
            f[rows, 2 * e + a] += N[:, a]
        # condensed nodal load: f_r - K_rc K_cc^-1 f_c
        self.T_grid = f[:, r] - f[:, c] @ Kcc_inv_Kcr
        self.x_grid = xg
        self.dx_grid = float(xg[1] - xg[0])
        self.bay_m = bay

    @property
    def n_sleepers(self) -> int:
        return self.x_sleeper_m.size

    def flexibility(self, k: np.ndarray) -> np.ndarray:
        """``F = (S + diag(k))^{-1}`` [m/N] for support stiffnesses ``k`` [N/m]."""
        k = np.broadcast_to(np.asarray(k, float), (self.n_sleepers,))
        return np.linalg.inv(self.S + np.diag(k))

    def influence(self, k: np.ndarray, cols=None) -> np.ndarray:
        """Sleeper displacement per unit load at every grid position [m/N].

        Shape ``(n_grid, n_cols)``; ``cols`` selects sleepers (default all).
        """
        F = self.flexibility(k)
        if cols is not None:
            F = F[:, cols]
        return self.T_grid @ F

    def load_matrix(self, x_axle_m: np.ndarray, load_N: np.ndarray):
        """Sparse ``A`` (n_samples x n_grid): ``A @ G`` superposes the axles.

        ``x_axle_m`` (n_samples, n_axles) axle positions at each sample [m],
        ``load_N`` (n_axles,) axle loads [N]; axles off the modelled beam
        contribute nothing.  Linear interpolation between grid points.
        """
        from scipy import sparse

        x = np.asarray(x_axle_m, float)
        q = np.broadcast_to(np.asarray(load_N, float), x.shape)
        u = (x - self.x_grid[0]) / self.dx_grid
        ok = np.isfinite(u) & (u >= 0) & (u < self.x_grid.size - 1)
        rows = np.nonzero(ok)[0]
        i = np.floor(u[ok]).astype(int)
        fr = u[ok] - i
        qq = q[ok]
        data = np.concatenate([qq * (1 - fr), qq * fr])
        rr = np.concatenate([rows, rows])
        cc = np.concatenate([i, i + 1])
        return sparse.csr_matrix((data, (rr, cc)), shape=(x.shape[0], self.x_grid.size))

    def static_response(self, k, x_load_m, load_N):
        """Sleeper displacements [m] and reactions [N] of loads at ``x_load_m``
        (linear supports).  Used for the sharing ratios and the tests."""
        k = np.broadcast_to(np.asarray(k, float), (self.n_sleepers,))
        A = self.load_matrix(np.atleast_1d(np.asarray(x_load_m, float))[None, :], np.atleast_1d(load_N))
        w = np.asarray(A @ self.influence(k))[0]
        return w, k * w
