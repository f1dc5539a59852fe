"""Rail on discrete elastic sleeper supports, quasi-static, solved exactly.

One rail is an Euler–Bernoulli beam (bending stiffness ``EI``, N m²) resting
on one spring per sleeper at positions ``x_i`` (m); the spring is the rail
seat's railpad and the ballast/subgrade under it in series, stiffness ``k_i``
(N/m per rail seat).  Vertical wheel loads ``Q_a`` (N, downward) act at
``x_a``; deflection ``w`` (m) is positive downward.

Between two neighbouring supports the unloaded beam satisfies
``EI w'''' = 0``, so its deflection is a cubic and the cubic Hermite beam
element (nodes at the supports, two degrees of freedom ``w, θ = w'`` per
node) is exact.  A point load inside an element enters through its
consistent nodal loads ``Q · [N1, N2, N3, N4](ξ)`` (the Hermite shape
functions at the load's relative position ``ξ``), which makes the nodal
displacements exact as well::

    (K_rail + Σ_i k_i e_i e_iᵀ) u = Σ_a Q_a N(x_a)
    w_i = u[2i],   R_i = k_i w_i,   Σ_i R_i = Σ_a Q_a

The rail extends a number of sleepers beyond the instrumented ones and ends
free; with enough extra sleepers (default: the Winkler decay ``e^{-β L}``
down to ``e^{-12}``) the ends are indistinguishable from an infinite rail.

Everything is linear in the loads, so a passage's nodal load history is a
parameter-free sparse matrix ``F`` (samples × degrees of freedom) built once,
and the sleeper displacement histories are ``F @ C`` with the compliance
``C = K⁻¹`` — the cost of a prediction is one sparse product.  The
stiffness derivatives are analytic too:
``∂w_j/∂k_i = −C_ji w_i`` (from ``∂K⁻¹ = −K⁻¹ ∂K K⁻¹``).

The same rail condensed onto its support deflections (the residual loop's
track, :meth:`DiscreteRail.condense`): the rail is meshed with
``elements_per_bay`` Hermite elements per bay and half a bay of free
overhang at each end, every degree of freedom but the support deflections
``w`` is condensed statically, and a unit load at ``x`` enters through its
condensed transfer row ``T(x)`` (tabulated on a grid, it sums to 1)::

    S w + K w = T(x)ᵀ P,   S = K_rr − K_rc K_cc⁻¹ K_cr,   T = f_r − f_c K_cc⁻¹ K_cr
    w = F Tᵀ P,   F = (S + diag(k))⁻¹ [m/N],   G_k(x) = [T(x) F]_k
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares

from loadshare.models._kernels import superpose_axles
from loadshare.models.base import TrackEstimator, check_positive
from loadshare.models.passage import TrainPassage, as_passages, stack_measurements
from loadshare.models.support import LinearSupport, check_support, series_stiffness
from loadshare.models.winkler import CHN60N_EI, winkler_beta
from loadshare.sharing.ratios import RatioInputError

__all__ = ["hermite_load", "DiscreteRail", "passage_load_matrix", "superpose", "DiscreteBeam"]


def hermite_load(xi, L) -> np.ndarray:
    """Consistent nodal loads of a unit point load at ``ξ = (x − x_e)/L`` of an element.

    Returns (m, 4) for the element's (w1, θ1, w2, θ2): the cubic Hermite
    shape functions ``1 − 3ξ² + 2ξ³``, ``L ξ (1 − ξ)²``, ``3ξ² − 2ξ³``,
    ``−L ξ² (1 − ξ)`` (N, N m per N)."""
    xi = np.asarray(xi, dtype=float)
    L = np.asarray(L, dtype=float)
    x2 = xi * xi
    x3 = x2 * xi
    return np.stack([1 - 3 * x2 + 2 * x3, L * (xi - 2 * x2 + x3), 3 * x2 - 2 * x3, L * (x3 - x2)], axis=-1)


def _element_stiffness(EI: float, L: float) -> np.ndarray:
    """Euler–Bernoulli Hermite element (w1, θ1, w2, θ2) of length ``L`` [m]."""
    c = EI / L ** 3
    return c * np.array([[12, 6 * L, -12, 6 * L],
                         [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                         [-12, -6 * L, 12, -6 * L],
                         [6 * L, 2 * L * L, -6 * L, 4 * L * L]])


def _beam_stiffness(EI: float, nodes: np.ndarray) -> np.ndarray:
    """Free beam through ``nodes`` (2n × 2n), N/m, N, N m."""
    K = np.zeros((2 * nodes.size, 2 * nodes.size))
    for e, L in enumerate(np.diff(nodes)):
        K[2 * e:2 * e + 4, 2 * e:2 * e + 4] += _element_stiffness(EI, L)
    return K


class DiscreteRail:
    """The mechanical system: a free rail on springs at ``x_nodes``.

    Parameters
    ----------
    x_nodes : (n,) support positions, m, strictly increasing, n >= 2.
    EI : rail bending stiffness, N m².
    support : a support law (:mod:`loadshare.models.support`) for the n
        nodes, or an array of n linear stiffnesses (N/m).  It may be left
        out for the condensed use (:meth:`condense`), whose methods take
        the stiffnesses per call.
    """

    def __init__(self, x_nodes, EI=CHN60N_EI, support=None):
        x = np.asarray(x_nodes, dtype=float)
        if x.ndim != 1 or x.size < 2 or np.any(~np.isfinite(x)) or np.any(np.diff(x) <= 0):
            raise RatioInputError("support positions must be finite, strictly increasing, at least two")
        self.x_nodes = x
        self.EI = float(check_positive("EI", EI))
        if support is not None:
            if not hasattr(support, "force"):
                support = LinearSupport(support)
            check_support(support, x.size)
        self._support = support
        self._C = None

    @property
    def support(self):
        if self._support is None:
            raise RatioInputError("this DiscreteRail was built without support stiffnesses")
        return self._support

    @property
    def n_nodes(self) -> int:
        return self.x_nodes.size

    @property
    def n_dof(self) -> int:
        return 2 * self.x_nodes.size

    def rail_stiffness_matrix(self) -> np.ndarray:
        """Bending stiffness of the free rail alone (2n × 2n), N/m, N, N m."""
        return _beam_stiffness(self.EI, self.x_nodes)

    def stiffness_matrix(self, tangent=None) -> np.ndarray:
        """Rail plus supports; ``tangent`` (n,) overrides the linear stiffnesses."""
        K = self.rail_stiffness_matrix()
        k = self.support.stiffness if tangent is None else tangent
        K[np.arange(0, self.n_dof, 2), np.arange(0, self.n_dof, 2)] += k
        return K

    def compliance(self) -> np.ndarray:
        """C = K⁻¹ (2n × 2n) of the linear (or initial-tangent) system, cached."""
        if self._C is None:
            C = np.linalg.inv(self.stiffness_matrix())
            self._C = 0.5 * (C + C.T)  # symmetric by Maxwell–Betti; remove round-off asymmetry
        return self._C

    def locate(self, x):
        """Element index, relative position ξ and a mask of loads on the rail."""
        x = np.asarray(x, dtype=float)
        on = (x >= self.x_nodes[0]) & (x <= self.x_nodes[-1])
        e = np.clip(np.searchsorted(self.x_nodes, x, side="right") - 1, 0, self.n_nodes - 2)
        L = self.x_nodes[e + 1] - self.x_nodes[e]
        return e, (x - self.x_nodes[e]) / L, L, on

    def load_vectors(self, x, Q=1.0) -> np.ndarray:
        """Nodal load vectors (m, 2n) of point loads ``Q`` (N) at ``x`` (m).

        A load off the modelled rail contributes nothing."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        e, xi, L, on = self.locate(x)
        N = hermite_load(xi, L) * (np.broadcast_to(Q, x.shape) * on)[:, None]
        f = np.zeros((x.size, self.n_dof))
        rows = np.arange(x.size)[:, None]
        f[rows, 2 * e[:, None] + np.arange(4)] = N
        return f

    def solve(self, f) -> np.ndarray:
        """Nodal displacements u (m, 2n) for nodal loads f (m, 2n).

        Linear support: ``u = C f``.  Otherwise Newton's method per load
        case on ``K_rail u + Pᵀ F(P u) = f`` (P picks the deflections),
        started from the linear solution; it stops when the update is below
        1e-12 m."""
        f = np.atleast_2d(np.asarray(f, dtype=float))
        u = f @ self.compliance()
        if self.support.linear:
            return u
        Kr = self.rail_stiffness_matrix()
        wd = np.arange(0, self.n_dof, 2)
        for r in range(f.shape[0]):
            ur = u[r]
            for _ in range(100):
                w = ur[wd]
                res = Kr @ ur - f[r]
                res[wd] += self.support.force(w)
                J = Kr.copy()
                J[wd, wd] += self.support.tangent(w)
                du = np.linalg.solve(J, res)
                ur = ur - du
                if np.max(np.abs(du)) < 1e-12:
                    break
            else:
                raise RatioInputError("support law did not converge (Newton, 100 iterations)")
            u[r] = ur
        return u

    def influence_displacement(self, x_load, nodes=None) -> np.ndarray:
        """Influence lines of sleeper displacement: (m, n_sel), m per N.

        Row ``r`` holds the deflection at the support nodes ``nodes``
        (indices, default all) under a unit load at ``x_load[r]``."""
        nodes = np.arange(self.n_nodes) if nodes is None else np.asarray(nodes)
        u = self.solve(self.load_vectors(x_load))
        return u[:, 2 * nodes]

    def influence_reaction(self, x_load, nodes=None) -> np.ndarray:
        """Influence lines of the support reactions R_i (N per N of load)."""
        nodes = np.arange(self.n_nodes) if nodes is None else np.asarray(nodes)
        w = self.influence_displacement(x_load)
        return self.support.force(w)[:, nodes]

    def static(self, axle_x, loads, nodes=None):
        """Deflection (m) and reactions (N) at the nodes for axles at ``axle_x``.

        ``axle_x`` (..., n_axles) in m, ``loads`` (n_axles,) in N; returns
        two arrays (..., n_sel)."""
        xa = np.asarray(axle_x, dtype=float)
        q = np.broadcast_to(np.asarray(loads, dtype=float), xa.shape[-1:])
        flat = xa.reshape(-1, xa.shape[-1])
        f = np.zeros((flat.shape[0], self.n_dof))
        for a in range(flat.shape[1]):
            f += self.load_vectors(flat[:, a], q[a])
        u = self.solve(f)
        w = u[:, 0::2]
        R = self.support.force(w)
        nodes = np.arange(self.n_nodes) if nodes is None else np.asarray(nodes)
        shp = xa.shape[:-1] + (nodes.size,)
        return w[:, nodes].reshape(shp), R[:, nodes].reshape(shp)

    # ------------------------------------------------ condensed onto the supports
    def condense(self, elements_per_bay: int = 4, grid_per_bay: int = 24) -> "DiscreteRail":
        """Condense the rail onto its support deflections (module docstring).

        Sets ``S`` (n × n, N/m), the transfer table ``T_grid`` (n_grid × n)
        on the load positions ``x_grid`` (spacing ``dx_grid``, m) and
        ``bay_m``; returns ``self``.  Needs at least three supports."""
        xs = self.x_nodes
        if xs.size < 3:
            raise RatioInputError("sleeper positions must be an increasing list of at least 3")
        bay = float(np.median(np.diff(xs)))
        m = int(elements_per_bay)
        # nodes: sleepers, m-1 interior nodes per bay, half a bay of overhang each end
        nodes = [xs[0] - bay / 2]
        for a, b in zip(xs[:-1], xs[1:]):
            nodes.extend(np.linspace(a, b, m + 1)[:-1])
        nodes.extend([xs[-1], xs[-1] + bay / 2])
        nodes = np.asarray(nodes)
        n = nodes.size
        K = _beam_stiffness(self.EI, nodes)
        r = 2 * np.searchsorted(nodes, xs)
        c = np.setdiff1d(np.arange(2 * n), r)
        Kcc_inv_Kcr = np.linalg.solve(K[np.ix_(c, c)], K[np.ix_(c, r)])
        S = K[np.ix_(r, r)] - K[np.ix_(r, c)] @ Kcc_inv_Kcr
        self.S = 0.5 * (S + S.T)
        xg = np.linspace(nodes[0], nodes[-1], int(round((nodes[-1] - nodes[0]) / bay * grid_per_bay)) + 1)
        e = np.clip(np.searchsorted(nodes, xg, side="right") - 1, 0, n - 2)
        Le = nodes[e + 1] - nodes[e]
        N = _tabulated_hermite((xg - nodes[e]) / Le) * np.stack([np.ones_like(Le), Le, np.ones_like(Le), Le], -1)
        f = np.zeros((xg.size, 2 * n))
        rows = np.arange(xg.size)
        for a in range(4):
            f[rows, 2 * e + a] += N[:, a]
        self.T_grid = f[:, r] - f[:, c] @ Kcc_inv_Kcr  # condensed nodal load f_r - K_rc K_cc^-1 f_c
        self.x_grid = xg
        self.dx_grid = float(xg[1] - xg[0])
        self.bay_m = bay
        return self

    @property
    def x_sleeper_m(self) -> np.ndarray:
        return self.x_nodes

    @property
    def n_sleepers(self) -> int:
        return self.n_nodes

    def flexibility(self, k) -> np.ndarray:
        """``F = (S + diag(k))^{-1}`` [m/N] of the condensed rail for support stiffnesses ``k`` [N/m]."""
        k = np.broadcast_to(np.asarray(k, float), (self.n_nodes,))
        return np.linalg.inv(self.S + np.diag(k))

    def influence(self, k, cols=None) -> np.ndarray:
        """Support deflection per unit load at every grid position [m/N], (n_grid, n_cols);
        ``cols`` selects supports (default all)."""
        F = self.flexibility(k)
        if cols is not None:
            F = F[:, cols]
        return self.T_grid @ F

    def load_matrix(self, x_axle_m, load_N) -> sp.csr_matrix:
        """Sparse ``A`` (n_samples × n_grid): ``A @ influence(k)`` superposes the axles.

        ``x_axle_m`` (n_samples, n_axles) axle positions at each sample [m],
        ``load_N`` (n_axles,) axle loads [N]; axles off the condensed rail
        contribute nothing.  Linear interpolation between grid points."""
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
        return sp.csr_matrix((data, (rr, cc)), shape=(x.shape[0], self.x_grid.size))

    def static_response(self, k, x_load_m, load_N):
        """Support deflections [m] and reactions [N] of the condensed rail under loads
        ``load_N`` at ``x_load_m`` (linear supports ``k`` [N/m])."""
        k = np.broadcast_to(np.asarray(k, float), (self.n_nodes,))
        A = self.load_matrix(np.atleast_1d(np.asarray(x_load_m, float))[None, :], np.atleast_1d(load_N))
        w = np.asarray(A @ self.influence(k))[0]
        return w, k * w


def _tabulated_hermite(xi: np.ndarray) -> np.ndarray:
    """Hermite shape functions on a unit element (the rotation ones per unit length).

    Written with powers, not :func:`hermite_load`'s products: the condensed
    table was built so, and powers and products differ in the last bit."""
    return np.stack([1 - 3 * xi**2 + 2 * xi**3, xi - 2 * xi**2 + xi**3,
                     3 * xi**2 - 2 * xi**3, -xi**2 + xi**3], axis=-1)


def passage_load_matrix(rail: DiscreteRail, passage: TrainPassage, stride: int = 1) -> sp.csr_matrix:
    """The passage's nodal load history, a sparse (n_samples, 2n) matrix in N.

    Row ``t`` is ``Σ_a Q_a N(x_a(t))``; only the samples during which an
    axle is on the modelled rail are evaluated (found by bisection)."""
    t_idx = np.arange(0, passage.n_samples, stride)
    rows, cols, vals = [], [], []
    lo, hi = rail.x_nodes[0], rail.x_nodes[-1]
    for a in range(passage.axle_offsets_m.size):
        q = passage.axle_loads_N[a]
        sl = passage.time_window(a, lo, hi)
        if q == 0 or sl.stop <= sl.start:
            continue
        r = np.arange((sl.start + stride - 1) // stride, (sl.stop + stride - 1) // stride)
        if r.size == 0:
            continue
        x = passage.front_x_m(passage.time_s[t_idx[r]]) - passage.direction * passage.axle_offsets_m[a]
        e, xi, L, on = rail.locate(x)
        N = hermite_load(xi, L) * (q * on)[:, None]
        rows.append(np.repeat(r, 4))
        cols.append((2 * e[:, None] + np.arange(4)).ravel())
        vals.append(N.ravel())
    n = t_idx.size
    if not rows:
        return sp.csr_matrix((n, rail.n_dof))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n, rail.n_dof))


def superpose(rail: DiscreteRail, passage: TrainPassage, columns) -> np.ndarray:
    """``passage_load_matrix(rail, passage) @ columns`` without forming the matrix.

    ``columns`` (2n, r), e.g. compliance columns ``C[:, 2 i]`` (m/N) giving
    the displacement histories of nodes ``i``; returns (n_samples, r).  Each
    axle adds its four shape-function-weighted rows of ``columns`` over the
    samples it spends on the rail: the cost is that of the output."""
    cols = np.ascontiguousarray(columns, dtype=float)
    if cols.ndim != 2 or cols.shape[0] != rail.n_dof:
        raise RatioInputError(f"columns must be ({rail.n_dof}, r), got {cols.shape}")
    out = np.zeros((passage.n_samples, cols.shape[1]))
    lo, hi = rail.x_nodes[0], rail.x_nodes[-1]
    start, stop = passage.axle_windows(lo, hi)
    superpose_axles(passage.time_s, float(passage.x_front0_m), float(passage.direction * passage.speed_mps),
                    float(passage.t_ref_s), passage.direction * passage.axle_offsets_m,
                    passage.axle_loads_N, start, stop, rail.x_nodes, cols, out)
    return out


class DiscreteBeam(TrackEstimator):
    """Discretely supported rail (:class:`DiscreteRail`) fitted to passages.

    ``X`` is a list of :class:`~loadshare.models.TrainPassage` (all with the
    same channels ``x_m``), ``y`` the measured displacement of each passage,
    (n_samples, n_channels) in m (a list, or the passages stacked along the
    samples as ``predict`` returns them).  Each channel is the deflection of
    the rail seat at its sleeper: ``w_{s(ch)}(t) = Σ_a Q_a IL_s(x_a(t))``.

    The model's sleepers are the distinct ``x_m`` (to 0.1 mm) of the
    channels, gaps wider than 1.5 spacings filled with sleepers at the
    spacing, plus ``n_extra`` sleepers on each side.  Unmeasured sleepers
    have the *background* stiffness.

    Parameters
    ----------
    EI : rail bending stiffness, N m² (one rail).
    spacing : sleeper spacing of the unmeasured sleepers, m.
    k_support : support stiffness per rail seat, N/m: a scalar, or one per
        measured sleeper (in the order the channels ``x_m`` first name the
        sleepers); starting value of ``fit``.
    k_pad, k_ballast : railpad and ballast stiffness (N/m) in series; when
        both are given they replace ``k_support``; ``k_pad`` alone makes
        ``fit`` also report ``k_ballast_`` (the ballast spring in series
        with the given pad).
    stiffness : ``"per_sleeper"`` (one stiffness per measured sleeper) or
        ``"common"`` (one stiffness for every sleeper).
    background : ``"mean"`` (unmeasured sleepers take the mean of the
        measured ones; the per-sleeper result is then a common stiffness
        ``k_common_`` with per-sleeper ``factors_``) or a fixed stiffness, N/m.
    n_extra : extra sleepers beyond the outermost measured ones (default
        from the Winkler decay length of ``k_support``).
    fit_stride : fit on every ``fit_stride``-th sample.  The Jacobian holds
        samples × channels × parameters doubles (10 passages of 2 600
        samples, 7 channels, 7 stiffnesses: 10 MB); quasi-static signals
        are smooth, so 100–200 Hz is plenty for the fit.

    Attributes
    ----------
    sleeper_x_ : (n_s,) measured sleeper positions, m, in the order the
        channels first name them (so Sleepers 1 ... 7 for channels listed
        1 ... 7); every per-sleeper attribute follows this order.
    k_, k_stderr_ : fitted stiffness per measured sleeper and its standard
        error, N/m (from the Jacobian, residual variance scaled; samples of
        a passage are correlated, so treat it as a lower bound and prefer
        :func:`loadshare.sharing.ratios.bootstrap_ci` over passages for intervals).
    k_background_ : stiffness of the unmeasured sleepers, N/m.
    k_common_, factors_ : mean measured stiffness and ``k_ / k_common_``.
    params_, cov_ : fitted ``log k`` parameters (``param_names_``, k in N/m)
        and their covariance.
    rail_ : the fitted :class:`DiscreteRail`.
    sse_ : sum of squared residuals, m²; ``n_obs_`` the finite samples used.

    Extension: :meth:`make_support` builds the support law from the node
    stiffnesses; a subclass returning a nonlinear law (gap, nonlinear
    spring) is solved by Newton's method and fitted with finite-difference
    Jacobians.
    """

    fits_on = "passages"  #: what ``fit`` takes: sharing ratios at positions, or passages

    def __init__(self, EI: float = CHN60N_EI, spacing: float = 0.6, k_support=5.0e7,
                 k_pad=None, k_ballast=None, stiffness: str = "per_sleeper", background="mean",
                 n_extra: int | None = None, fit_stride: int = 1):
        self.EI = EI
        self.spacing = spacing
        self.k_support = k_support
        self.k_pad = k_pad
        self.k_ballast = k_ballast
        self.stiffness = stiffness
        self.background = background
        self.n_extra = n_extra
        self.fit_stride = fit_stride

    # ------------------------------------------------------------ layout
    def _start_k(self) -> np.ndarray:
        if self.k_pad is not None and self.k_ballast is not None:
            return np.atleast_1d(series_stiffness(self.k_pad, self.k_ballast))
        return np.atleast_1d(check_positive("k_support", self.k_support))

    def layout(self, x_m):
        """Sleeper layout for channel positions ``x_m``.

        Returns ``(node_x, meas_nodes, channel_sleeper, sleeper_x)``: all
        node positions (m), the node index of each measured sleeper, the
        measured-sleeper index of each channel, and the measured positions."""
        a = float(check_positive("spacing", self.spacing))
        x = np.asarray(x_m, dtype=float)
        key = np.round(x / 1e-4).astype(np.int64)
        uniq, first, ch = np.unique(key, return_index=True, return_inverse=True)
        order = np.argsort(first)  # measured sleepers in the order the channels name them
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        ch = rank[ch]
        xs = np.array([x[key == u].mean() for u in uniq[order]])
        xs_sorted = np.sort(xs)
        k0 = self._start_k()
        kb = float(np.mean(k0)) if isinstance(self.background, str) else float(check_positive("background", self.background))
        beta = float(winkler_beta(kb / a, self.EI))
        n_extra = self.n_extra if self.n_extra is not None else max(20, math.ceil(12.0 / (beta * a)))
        if int(n_extra) < 1:
            raise RatioInputError("n_extra must be at least 1")
        nodes = [xs_sorted[0] - a * j for j in range(int(n_extra), 0, -1)] + [xs_sorted[0]]
        for x0, x1 in zip(xs_sorted[:-1], xs_sorted[1:]):
            m = int(round((x1 - x0) / a))
            if m >= 2 and (x1 - x0) > 1.5 * a:
                nodes += list(x0 + (x1 - x0) * np.arange(1, m) / m)
            nodes.append(x1)
        nodes += [xs_sorted[-1] + a * j for j in range(1, int(n_extra) + 1)]
        node_x = np.asarray(nodes)
        meas = np.searchsorted(node_x, xs)
        if np.any(np.abs(node_x[meas] - xs) > 1e-9) or np.any(np.diff(node_x) <= 0.05 * a):
            raise RatioInputError("measured sleepers closer than 5 % of the spacing cannot be separated")
        return node_x, meas, ch, xs

    def make_support(self, k_nodes, node_x):
        """Support law for the node stiffnesses ``k_nodes`` (N/m) at ``node_x`` (m).

        Linear here; the extension point for other support laws (a subclass
        may place a void or a nonlinear spring by position)."""
        return LinearSupport(k_nodes)

    def _node_k(self, k_meas, n_nodes, meas, k_bg=None):
        if k_bg is None:
            k_bg = float(np.mean(k_meas)) if isinstance(self.background, str) else float(self.background)
        k = np.full(n_nodes, k_bg)
        k[meas] = k_meas
        return k

    def _check_x(self, ps):
        x0 = ps[0].x_m
        for p in ps[1:]:
            if p.x_m.shape != x0.shape or np.any(np.abs(p.x_m - x0) > 1e-6):
                raise RatioInputError(f"passage {p.name or ''} has other channel positions x_m than the first; "
                                      "one model serves one sensor layout")
        return x0

    # ------------------------------------------------------------ fit
    def fit(self, X, y):
        if self.stiffness not in ("per_sleeper", "common"):
            raise RatioInputError(f"stiffness must be 'per_sleeper' or 'common', got {self.stiffness!r}")
        if not (isinstance(self.background, str) and self.background == "mean"):
            check_positive("background", self.background)
        stride = int(self.fit_stride)
        if stride < 1:
            raise RatioInputError("fit_stride must be at least 1")
        ps = as_passages(X)
        x_m = self._check_x(ps)
        ys = stack_measurements(ps, y)
        node_x, meas, ch, xs = self.layout(x_m)
        n_s = xs.size
        k0 = self._start_k()
        if k0.size not in (1, n_s):
            raise RatioInputError(f"{k0.size} starting stiffnesses for {n_s} measured sleepers")
        k0 = np.broadcast_to(k0, (n_s,)).astype(float)
        rail0 = DiscreteRail(node_x, self.EI, self.make_support(self._node_k(k0, node_x.size, meas), node_x))
        F = sp.vstack([passage_load_matrix(rail0, p, stride) for p in ps]).tocsr()
        Y = np.concatenate([v[::stride] for v in ys], axis=0)
        ok = np.isfinite(Y)
        if ok.sum() == 0:
            raise RatioInputError("no finite displacement sample to fit")
        scale = float(np.std(Y[ok])) or 1.0
        wd = 2 * np.arange(node_x.size)
        bg = np.setdiff1d(np.arange(node_x.size), meas)
        per = self.stiffness == "per_sleeper"
        tied = isinstance(self.background, str)

        def k_nodes(theta):
            if per:
                return self._node_k(np.exp(theta), node_x.size, meas)
            return np.full(node_x.size, float(np.exp(theta[0])))

        cache = {}

        def state(theta):
            key = theta.tobytes()
            if key not in cache:
                cache.clear()
                rail = DiscreteRail(node_x, self.EI, self.make_support(k_nodes(theta), node_x))
                C = rail.compliance()
                Wm = np.asarray(F @ C[:, wd[meas]])  # (n_t, n_s) measured-sleeper histories
                cache[key] = (rail, C, Wm)
            return cache[key]

        def resid(theta):
            rail, C, Wm = state(theta)
            return ((Wm[:, ch] - Y) / scale)[ok]

        def jac(theta):
            rail, C, Wm = state(theta)
            G = C[np.ix_(wd, wd)]  # deflection at node j for a unit load at node i
            k = k_nodes(theta)
            if per:
                J = np.empty(Y.shape + (n_s,))
                Gm = G[np.ix_(meas, meas)]
                for i in range(n_s):
                    J[..., i] = -k[meas[i]] * Gm[ch, i][None, :] * Wm[:, [i]]
                if tied and bg.size:
                    Bh = np.asarray(F @ (C[:, wd[bg]] @ G[np.ix_(bg, meas)]))  # Σ_b G_sb w_b(t)
                    for i in range(n_s):
                        J[..., i] -= (k[meas[i]] / n_s) * Bh[:, ch]
            else:
                Ah = np.asarray(F @ (C[:, wd] @ G[:, meas]))
                J = (-k[0] * Ah[:, ch])[..., None]
            return J[ok] / scale

        theta0 = np.log(k0) if per else np.log([float(np.mean(k0))])
        linear = self.make_support(k_nodes(theta0), node_x).linear
        if not linear:
            resid, jac = self._nonlinear_closures(node_x, meas, ch, ps, stride, k_nodes, ok, Y, scale)
        sol = least_squares(resid, theta0, jac=jac if linear else "2-point", method="trf",
                            x_scale=1.0, xtol=1e-10, ftol=1e-12, gtol=1e-12, max_nfev=200)
        dof = int(ok.sum()) - theta0.size
        Jf = sol.jac
        s2 = 2.0 * sol.cost / dof if dof > 0 else np.nan
        try:
            cov = np.linalg.inv(Jf.T @ Jf) * s2
        except np.linalg.LinAlgError:
            cov = np.full((theta0.size, theta0.size), np.inf)
        kn = k_nodes(sol.x)
        self.sleeper_x_ = xs
        self.node_x_ = node_x
        self.measured_nodes_ = meas
        self.channel_sleeper_ = ch
        self.x_m_ = x_m.copy()
        self.param_names_ = (tuple(f"log_k[{i}]" for i in range(n_s)) if per else ("log_k",))
        self.params_ = np.asarray(sol.x, dtype=float)
        self.cov_ = cov
        se = np.sqrt(np.clip(np.diag(cov), 0, None))
        if per:
            self.k_ = kn[meas].copy()
            self.k_stderr_ = self.k_ * se
        else:
            self.k_ = np.full(n_s, kn[0])
            self.k_stderr_ = np.full(n_s, kn[0] * se[0])
        self.k_background_ = float(kn[bg].mean()) if bg.size else float(np.mean(self.k_))
        self.k_common_ = float(np.mean(self.k_))
        self.factors_ = self.k_ / self.k_common_
        if self.k_pad is not None and self.k_ballast is None:
            kp = float(check_positive("k_pad", self.k_pad))
            with np.errstate(divide="ignore", invalid="ignore"):
                self.k_ballast_ = np.where(self.k_ < kp, 1.0 / (1.0 / self.k_ - 1.0 / kp), np.inf)
        self.rail_ = DiscreteRail(node_x, self.EI, self.make_support(kn, node_x))
        self.n_obs_ = int(ok.sum())
        self.sse_ = float(sol.cost * scale ** 2 * 2.0)
        return self

    def _nonlinear_closures(self, node_x, meas, ch, ps, stride, k_nodes, ok, Y, scale):
        def resid(theta):
            rail = DiscreteRail(node_x, self.EI, self.make_support(k_nodes(theta), node_x))
            pred = np.concatenate([self._histories(rail, p, stride)[:, meas][:, ch] for p in ps], axis=0)
            return ((pred - Y) / scale)[ok]

        return resid, None

    # ------------------------------------------------------------ predict
    def _rail_for(self, x_m):
        if hasattr(self, "rail_"):
            if x_m.shape != self.x_m_.shape or np.any(np.abs(x_m - self.x_m_) > 1e-6):
                raise RatioInputError("these passages have other channel positions x_m than the fitted ones")
            return self.rail_, self.measured_nodes_, self.channel_sleeper_
        node_x, meas, ch, xs = self.layout(x_m)
        k0 = self._start_k()
        if k0.size not in (1, xs.size):
            raise RatioInputError(f"{k0.size} stiffnesses for {xs.size} measured sleepers")
        k = self._node_k(np.broadcast_to(k0, (xs.size,)), node_x.size, meas)
        return DiscreteRail(node_x, self.EI, self.make_support(k, node_x)), meas, ch

    @staticmethod
    def _histories(rail, passage, stride=1):
        if rail.support.linear and stride == 1:
            return superpose(rail, passage, rail.compliance()[:, 0::2])
        F = passage_load_matrix(rail, passage, stride)
        if rail.support.linear:
            return np.asarray(F @ rail.compliance()[:, 0::2])
        u = np.zeros((F.shape[0], rail.n_dof))
        active = np.flatnonzero(np.diff(F.indptr) > 0)
        if active.size:
            u[active] = rail.solve(F[active].toarray())
        return u[:, 0::2]

    def predict_passages(self, X) -> list[np.ndarray]:
        """Displacement (m) per passage, (n_samples, n_channels) each."""
        ps = as_passages(X)
        rail, meas, ch = self._rail_for(self._check_x(ps))
        out = []
        for p in ps:
            if rail.support.linear:
                out.append(superpose(rail, p, rail.compliance()[:, 2 * meas])[:, ch])
            else:
                out.append(self._histories(rail, p)[:, meas][:, ch])
        return out

    def predict(self, X) -> np.ndarray:
        """Displacement (m), the passages' samples stacked: (Σ n_samples, n_channels)."""
        return np.concatenate(self.predict_passages(X), axis=0)

    def reactions_passages(self, X) -> list[np.ndarray]:
        """Support reaction (N) of each measured sleeper, (n_samples, n_sleepers) per passage."""
        ps = as_passages(X)
        rail, meas, ch = self._rail_for(self._check_x(ps))
        return [rail.support.force(self._histories(rail, p))[:, meas] for p in ps]

    def influence_lines(self, x_load, quantity: str = "displacement", sleepers: str = "measured") -> np.ndarray:
        """Influence lines for a unit load at ``x_load`` (m): (m, n_sel).

        ``quantity``: ``"displacement"`` (m/N) or ``"reaction"`` (N/N);
        ``sleepers``: ``"measured"`` or ``"all"`` (every model node)."""
        self._check_fitted("rail_")
        nodes = self.measured_nodes_ if sleepers == "measured" else None
        if sleepers not in ("measured", "all"):
            raise RatioInputError(f"sleepers must be 'measured' or 'all', got {sleepers!r}")
        if quantity == "displacement":
            return self.rail_.influence_displacement(x_load, nodes)
        if quantity == "reaction":
            return self.rail_.influence_reaction(x_load, nodes)
        raise RatioInputError(f"quantity must be 'displacement' or 'reaction', got {quantity!r}")

    def _targets(self, X, y):
        return np.concatenate(stack_measurements(as_passages(X), y), axis=0)
