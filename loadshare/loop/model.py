"""The loop's forward model: baseline track plus any set of effects.

Stages, for parameters ``theta = (log k0, log k_pad, c0, effect params...)``:

1. support stiffnesses ``k = k0 exp(sum of the stiffness effects' log factors)``
   on the model sleeper grid (the instrumented sleepers plus
   ``margin_sleepers`` each side);
2. linear sleeper displacements ``w_lin(t) = sum_j Q_j G(x_j(t))`` by
   superposition of the influence lines of :mod:`loadshare.loop.track`
   (Eq. 2 there), a sparse product per passage;
3. non-linear support laws at a few sleepers ``V`` (Eq. 3 there), solved
   per sample by semi-smooth Newton on ``w_V - w_lin,V - F_VV D(w_V) = 0``;
4. viscous support forces, first order in the damping: ``w -= F C dw/dt``
   with ``C = c0 I`` (every sleeper's ballast damps, ``c0`` [N s/m], part of
   the baseline) plus the damping effects at single sleepers;
5. the sleeper sits below the rail pad (stiffness ``k_pad`` per sleeper, both
   rail seats): ``s = w - R / k_pad`` with ``R = k w - D`` the support force;
6. what the transducers report: ``y_c = g_c w_s(c)(t - delta_c) + a_c(t) + o_c``
   with gains/roll factors ``g_c``, additive drifts ``a_c``, clock offsets
   ``delta_c`` and one zero level ``o_c`` per channel for the whole
   campaign, profiled out in closed form (the mean residual).

Displacements in m, loads in N, stiffness in N/m, time in s.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from loadshare.loop.data import LoopData
from loadshare.loop.effects import Effect, series_log_ratio
from loadshare.loop.track import CondensedBeam


@dataclass
class Fit:
    """A fitted model: effects, the full parameter vector and its residual."""

    effects: list
    theta: np.ndarray
    rss: float
    n: int
    cov: np.ndarray | None = None
    #: indices of ``theta`` that were free (rows/columns of ``cov``)
    free: list | None = None

    @property
    def rmse(self) -> float:
        return float(np.sqrt(self.rss / max(self.n, 1)))


class LoopModel:
    """Baseline discrete-support track with pluggable effects, on a :class:`LoopData`."""

    N_BASE = 3

    def __init__(self, data: LoopData, margin_sleepers: int = 12):
        self.data = data
        s = data.spacing_m
        x_inst = np.asarray(data.sleeper_x_m, float)
        # model grid aligned with the instrumented sleepers
        x0 = x_inst.max()
        n_hi = margin_sleepers
        n_lo = int(np.ceil((x0 - x_inst.min()) / s - 1e-6)) + margin_sleepers
        self.x_model = x0 + s * np.arange(-n_lo, n_hi + 1)
        self.inst_model_idx = np.array([int(np.argmin(np.abs(self.x_model - x))) for x in x_inst])
        self.x_centre = float(np.mean(x_inst))
        self.beam = CondensedBeam(self.x_model, data.EI)
        #: the condensed beam at the rail section's nominal ``data.EI``
        self.S_nominal = self.beam.S.copy()
        self.S0 = self.S_nominal.copy()
        #: the rails' bending stiffness relative to the nominal (see :meth:`set_bending_stiffness`)
        self.ei_factor = 1.0
        self._label_idx = {lab: i for i, lab in enumerate(data.sleeper_labels)}
        self._chan_idx = {c.name: i for i, c in enumerate(data.channels)}
        self.chan_sleeper = np.array([self._label_idx[c.sleeper] for c in data.channels])
        self.roll_coefficient = np.array([self._roll(c) for c in data.channels])
        self._A = {}
        ts = [p.t for p in data.passages]
        self.t_mid = float(0.5 * (min(t[0] for t in ts) + max(t[-1] for t in ts))) if ts else 0.0
        self.t_first = float(min(t[0] for t in ts)) if ts else 0.0
        self.t_last = float(max(t[-1] for t in ts)) if ts else 0.0
        #: reference ballast compression [m] of the stiffening law (set from the baseline)
        self.s_ref_m = 2e-4
        self.theta_base0 = np.array([np.log(6e7), np.log(6e8), 0.0])
        self._fitted_k0 = np.exp(self.theta_base0[0])
        self._fitted_kpad = np.exp(self.theta_base0[1])

    # ------------------------------------------------------------- helpers
    def _roll(self, c):
        """Displacement of the transducer per unit roll displacement of the
        left rail seat: ``-2 y / b`` (``y`` negative on the left)."""
        b = self.data.rail_centres_m
        y = c.y_m
        if not np.isfinite(y):
            y = {"L": -b / 2, "R": b / 2}.get(c.side, 0.0)
        return -2.0 * y / b

    def roll_response(self, theta, effects, passages):
        """Roll displacement of the left rail seat [m] per unit imbalance ``e``
        (n_t, n_inst) per passage (see :class:`effects.LateralImbalance`)."""
        return self._roll_of(theta, effects, passages, self.load_matrix)

    def wheel_roll(self, theta, effects, passages):
        """Roll displacement of the left rail seat [m] (n_t, n_inst) from every
        axle's own wheel split ``e_j`` (``PassageData.wheel_split``): the
        antisymmetric loads ``e_j Q_j`` on the rail pair of
        :class:`effects.LateralImbalance`; ``None`` for a passage without one."""
        out = [None] * len(passages)
        idx = [i for i, p in enumerate(passages) if p.wheel_split is not None]
        if idx:
            U = self._roll_of(theta, effects, [passages[i] for i in idx], self.split_load_matrix)
            for i, u in zip(idx, U):
                out[i] = u
        return out

    def split_load_matrix(self, passage):
        """Load matrix of the antisymmetric wheel loads ``e_j Q_j`` of ``passage``."""
        key = ("split", id(passage))
        hit = self._A.get(key)
        if hit is not None and hit[0] is passage:
            return hit[1]
        A = self.beam.load_matrix(passage.x_axle, passage.load_N * passage.wheel_split)
        self._A[key] = (passage, A)
        return A

    def roll_influence(self, theta, effects):
        """``G_a`` (n_grid, n_inst): the roll displacement of the left rail
        seat [m] of each instrumented sleeper per unit antisymmetric load on
        the condensed rail grid (see :class:`effects.LateralImbalance`): the
        rail pair on supports ``(1/k_pad + 1/(2 k_roll))^-1``, ``k_roll = 2
        k_b (L/4)^2 / b^2``, of which the roll takes ``k_anti / (2 k_roll)``."""
        k = self.stiffness(theta, effects)
        kp = self.k_pad(theta)
        kb = 1.0 / np.maximum(1.0 / k - 1.0 / kp, 1e-15)
        b, L = self.data.rail_centres_m, self.data.sleeper_length_m
        k_roll = 2.0 * kb * (L / 4.0) ** 2 / b**2
        k_anti = 1.0 / (1.0 / kp + 1.0 / (2.0 * k_roll))
        F = self.flexibility(theta, k_anti)
        fac = (k_anti / (2.0 * k_roll))[self.inst_model_idx]
        return (self.beam.T_grid @ F[:, self.inst_model_idx]) * fac[None, :]

    def axle_influence(self, theta, effects, wheels=True):
        """What :meth:`axle_columns` needs of a fit, once per fit: the sleeper
        influence through the pad (``G`` times ``1 - k / k_pad``) and, with
        ``wheels``, :meth:`roll_influence`."""
        k = self.stiffness(theta, effects)
        F = self.flexibility(theta, k)
        G = self.beam.T_grid @ F[:, self.inst_model_idx]
        pad = 1.0 - k[self.inst_model_idx] / self.k_pad(theta)
        return G * pad[None, :], (self.roll_influence(theta, effects) if wheels else None)

    def axle_columns(self, influence, passage):
        """Per axle ``j`` of ``passage``: ``Y_j`` (n_t, n_channels) [m], the
        transducers' linear response to its load ``Q_j``, and ``U_j``, their
        roll response to an antisymmetric load ``Q_j`` (left minus right;
        ``None`` without the roll influence); ``None`` for an axle that never
        reaches the modelled beam.  ``influence`` is :meth:`axle_influence`."""
        Gp, Ga = influence
        Y, U = [], []
        for j in range(passage.load_N.size):
            A = self.beam.load_matrix(passage.x_axle[:, [j]], passage.load_N[[j]])
            if A.nnz == 0:
                Y.append(None)
                U.append(None)
                continue
            Y.append(np.asarray(A @ Gp)[:, self.chan_sleeper])
            U.append(np.asarray(A @ Ga)[:, self.chan_sleeper] * self.roll_coefficient[None, :]
                     if Ga is not None else None)
        return Y, U

    def _roll_of(self, theta, effects, passages, load_matrix):
        Ga = self.roll_influence(theta, effects)
        return [np.asarray(load_matrix(p) @ Ga) for p in passages]

    @property
    def n_model_sleepers(self) -> int:
        return self.x_model.size

    @property
    def n_channels(self) -> int:
        return len(self.data.channels)

    def sleeper_index(self, label) -> int:
        return self._label_idx[str(label)]

    def channel_index(self, name) -> int:
        return self._chan_idx[str(name)]

    def k0(self) -> float:
        return float(self._fitted_k0)

    def k_pad_fitted(self) -> float:
        return float(self._fitted_kpad)

    def forget(self, passage):
        """Drop the cached load matrix of ``passage`` (its loads changed)."""
        self._A.pop(id(passage), None)
        self._A.pop(("split", id(passage)), None)

    def load_matrix(self, passage):
        # keyed by identity; the passage is kept with its matrix so that a
        # recycled id() of a dead passage object can never match
        hit = self._A.get(id(passage))
        if hit is not None and hit[0] is passage:
            return hit[1]
        A = self.beam.load_matrix(passage.x_axle, passage.load_N)
        if len(self._A) > 4 * max(len(self.data.passages), 8):
            self._A = {k: v for k, v in self._A.items() if any(v[0] is p for p in self.data.passages)}
        self._A[id(passage)] = (passage, A)
        return A

    @staticmethod
    def layout(effects) -> list:
        """Slices of ``theta`` per effect (after the base parameters)."""
        out, i = [], LoopModel.N_BASE
        for e in effects:
            out.append(slice(i, i + e.n_params))
            i += e.n_params
        return out

    # ------------------------------------------------------------- stages
    def stiffness(self, theta, effects) -> np.ndarray:
        logk = np.full(self.n_model_sleepers, theta[0])
        for e, sl in zip(effects, self.layout(effects)):
            if e.stage == "stiffness" and hasattr(e, "ballast_factor"):
                # the ballast's share, in series with this parameter vector's own pad
                logk = logk + series_log_ratio(e.ballast_factor(theta[sl], self), float(np.exp(theta[0])),
                                               self.k_pad(theta))
            elif e.stage == "stiffness":
                logk = logk + e.log_factor(theta[sl], self)
        return np.exp(logk)

    def flexibility(self, theta, k):
        return np.linalg.inv(self.S0 + np.diag(k))

    def set_bending_stiffness(self, factor: float) -> None:
        """Take the rails' bending stiffness as ``factor`` times the nominal
        ``data.EI``.  The condensed beam is linear in ``EI`` (every element
        stiffness is, and the condensation's ratio ``K_cc^-1 K_cr`` is not
        changed by a common factor), so ``S = factor S_nominal`` and the load
        transfer table ``T`` stays as it is."""
        self.ei_factor = float(factor)
        self.S0 = self.ei_factor * self.S_nominal

    @property
    def EI(self) -> float:
        """The rails' bending stiffness the model uses [N m^2] (both rails)."""
        return float(self.data.EI * self.ei_factor)

    def k_pad(self, theta) -> float:
        """Rail-pad stiffness per sleeper (both rail seats) [N/m]."""
        return float(np.exp(theta[1]))

    def support_sleepers(self, effect) -> list:
        """Model-grid indices at which a support-law effect acts."""
        if getattr(effect, "sleeper", None) is not None:
            return [int(self.inst_model_idx[self.sleeper_index(effect.sleeper)])]
        lo, hi = self.inst_model_idx.min() - 2, self.inst_model_idx.max() + 2
        return list(range(max(lo, 0), min(hi, self.n_model_sleepers - 1) + 1))

    def anti_stiffness(self, theta, effects):
        """Support of the antisymmetric rail mode per sleeper [N/m]: the pad in
        series with twice the roll stiffness of the rigid sleeper on its two
        bed halves, ``k_anti = (1/k_pad + 1/(2 k_roll))^-1``,
        ``k_roll = 2 k_b (L/4)^2 / b^2`` (see :class:`effects.LateralImbalance`)."""
        k = self.stiffness(theta, effects)
        kp = self.k_pad(theta)
        kb = 1.0 / np.maximum(1.0 / k - 1.0 / kp, 1e-15)
        b, L = self.data.rail_centres_m, self.data.sleeper_length_m
        k_roll = 2.0 * kb * (L / 4.0) ** 2 / b**2
        return 1.0 / (1.0 / kp + 1.0 / (2.0 * k_roll))

    def sleeper_response(self, theta, effects, passages, all_sleepers=False, rail=False, with_roll=False):
        """Sleeper displacements (n_t, n_inst) per passage (every model sleeper
        with ``all_sleepers``; the rail above them with ``rail``), and ``k``.

        The support spring ``k`` is the rail pad and the ballast in series;
        the sleeper sits below the pad: ``s = w - R / k_pad``.  With
        ``with_roll`` a third item is returned: per passage the roll ``rho``
        (n_t, n_cols) [m] of each sleeper (displacement of its left rail seat
        point relative to its centre) that one-sided support laws cause
        (``None`` where there is none); ``rho = w_a - R_a / k_pad`` from the
        antisymmetric rail displacement ``w_a`` and force ``R_a``."""
        k = self.stiffness(theta, effects)
        F = self.flexibility(theta, k)
        kp = self.k_pad(theta)
        cols = np.arange(self.n_model_sleepers) if all_sleepers else self.inst_model_idx
        sl = self.layout(effects)
        support = [(e, theta[s]) for e, s in zip(effects, sl) if e.stage == "support"]
        damping = [(e, theta[s]) for e, s in zip(effects, sl) if e.stage == "damping"]
        V = sorted({v for e, _ in support for v in self.support_sleepers(e)})
        Va = sorted({v for e, _ in support if getattr(e, "modes", 1) == 2 for v in self.support_sleepers(e)})
        ka = Fa = None
        if Va:
            ka = self.anti_stiffness(theta, effects)
            Fa = np.linalg.inv(self.S0 + np.diag(ka))
        c0 = float(theta[2])
        glob_damp = c0 != 0.0
        need = np.unique(np.concatenate([cols, V, np.arange(self.n_model_sleepers) if glob_damp else []]).astype(int))
        G = self.beam.T_grid @ F[:, need]
        pos = {int(j): i for i, j in enumerate(need)}
        out, rolls = [], []
        for p in passages:
            W = np.asarray(self.load_matrix(p) @ G)
            D = np.zeros_like(W)
            roll = None
            if V:
                W, Dv, Da = self._support_laws(W, F, k, V, support, pos, need, kp, Va, ka, Fa)
                D[:, [pos[v] for v in V]] = Dv
                if Va:
                    wa = Da @ Fa[np.ix_(cols, Va)].T
                    Ra = ka[cols][None, :] * wa
                    col_of = {int(j): i for i, j in enumerate(cols)}
                    for i, v in enumerate(Va):
                        if v in col_of:
                            Ra[:, col_of[v]] -= Da[:, i]
                    roll = wa - Ra / kp
            if (damping or glob_damp) and W.shape[0] > 1:
                dW = np.gradient(W, p.t, axis=0)
                corr = np.zeros_like(W)
                if glob_damp:
                    src = np.array([pos[j] for j in range(self.n_model_sleepers)])
                    corr -= c0 * dW[:, src] @ F[np.ix_(np.arange(self.n_model_sleepers), need)]
                for e, q in damping:
                    v = self.inst_model_idx[self.sleeper_index(e.sleeper)]
                    corr -= q[0] * dW[:, [pos[v]]] * F[v, need][None, :]
                W = W + corr
            if not rail:
                W = W - (k[need][None, :] * W - D) / kp
            out.append(W[:, [pos[int(j)] for j in cols]])
            rolls.append(roll)
        if with_roll:
            return out, k, rolls
        return out, k

    def _support_laws(self, W, F, k, V, support, pos, need, kp=np.inf, Va=(), ka=None, Fa=None):
        """Solve Eq. 3 of :mod:`track` at the sleepers ``V`` (and, for laws that
        couple the two rails, in the antisymmetric rail mode at ``Va``, whose
        linear part is zero: wheel loads are symmetric here); returns the rail
        displacements and the deficits ``D_V`` and ``D_a,Va``."""
        iv = [pos[v] for v in V]
        m, ma = len(V), len(Va)
        nz = m + ma
        zl = np.concatenate([W[:, iv], np.zeros((W.shape[0], ma))], axis=1)
        Fzz = np.zeros((nz, nz))
        Fzz[:m, :m] = F[np.ix_(V, V)]
        if ma:
            Fzz[m:, m:] = Fa[np.ix_(list(Va), list(Va))]
        laws, laws2 = {}, []
        c = self.data.sleeper_length_m / (2.0 * self.data.rail_centres_m)
        for e, q in support:
            for v in self.support_sleepers(e):
                if getattr(e, "modes", 1) == 2:
                    laws2.append((e, q, V.index(v), m + list(Va).index(v), v))
                else:
                    laws.setdefault(V.index(v), []).append((e, q))

        def deficit(z):
            D = np.zeros_like(z)
            dD = np.zeros(z.shape + (nz,))
            for i, lst in laws.items():
                for e, q in lst:
                    d, dd = e.deficit(q, z[:, i], k[V[i]], kp)
                    D[:, i] += d
                    dD[:, i, i] += dd
            for e, q, i, j, v in laws2:
                ds, da, J = e.deficit2(q, z[:, i], z[:, j], k[v], ka[v], kp, c)
                D[:, i] += ds
                D[:, j] += da
                dD[:, i, i] += J[:, 0, 0]
                dD[:, i, j] += J[:, 0, 1]
                dD[:, j, i] += J[:, 1, 0]
                dD[:, j, j] += J[:, 1, 1]
            return D, dD

        z = zl.copy()
        eye = np.eye(nz)
        for _ in range(40):
            D, dD = deficit(z)
            h = z - zl - D @ Fzz.T
            if np.max(np.abs(h)) < 1e-13:
                break
            J = eye[None, :, :] - np.einsum("ab,nbc->nac", Fzz, dD)
            z = z - np.linalg.solve(J, h[:, :, None])[:, :, 0]
        D, _ = deficit(z)
        return W + D[:, :m] @ F[np.ix_(need, V)].T, D[:, :m], D[:, m:]

    def reactions(self, theta, effects, x_load_m, load_N):
        """Static sleeper displacements [m] and support reactions [N] of every
        model sleeper under loads at ``x_load_m`` (every accepted support law;
        no damping)."""
        from loadshare.loop.data import PassageData

        x = np.atleast_1d(np.asarray(x_load_m, float))[None, :]
        p = PassageData("static", np.zeros(1), np.zeros((1, self.n_channels)), x,
                        np.atleast_1d(np.asarray(load_N, float)), 1, 1.0, np.zeros(x.shape[1], int),
                        np.zeros(x.shape[1], int), [""] * self.n_channels)
        stat = [e for e in effects if e.stage != "damping"]
        th = np.concatenate([theta[:2], [0.0]] + [theta[s] for e, s in zip(effects, self.layout(effects))
                                                   if e.stage != "damping"])
        Wr, k = self.sleeper_response(th, stat, [p], all_sleepers=True, rail=True)
        Ws, _ = self.sleeper_response(th, stat, [p], all_sleepers=True)
        self._A.pop(id(p), None)
        w, s = Wr[0][0], Ws[0][0]
        R = (w - s) * self.k_pad(th)
        return s, R

    def predict(self, theta, effects, passages, sleeper_cache=None):
        """Modelled transducer signals (n_t, n_channels) per passage, zero level excluded."""
        sl = self.layout(effects)
        key = None
        if sleeper_cache is not None:
            key = (tuple(np.round(theta[:3], 14)),) + tuple(
                (e.key, tuple(theta[s])) for e, s in zip(effects, sl) if e.stage != "channel")
        if sleeper_cache is not None and key in sleeper_cache:
            Ws, Rho = sleeper_cache[key]
        else:
            Ws, _, Rho = self.sleeper_response(theta, effects, passages, with_roll=True)
            split = self.wheel_roll(theta, effects, passages)
            Rho = [s if r is None else (r if s is None else r + s) for r, s in zip(Rho, split)]
            if sleeper_cache is not None:
                sleeper_cache.clear()
                sleeper_cache[key] = (Ws, Rho)
        chan = [(e, theta[s]) for e, s in zip(effects, sl) if e.stage == "channel"]
        gain = self.channel_gain(theta, effects)
        rolls = [(e, q) for e, q in chan if getattr(e, "roll", False)]
        U = self.roll_response(theta, effects, passages) if rolls else None
        out = []
        for ip, (p, W) in enumerate(zip(passages, Ws)):
            Y = W[:, self.chan_sleeper]
            if Rho[ip] is not None:
                Y = Y + Rho[ip][:, self.chan_sleeper] * self.roll_coefficient[None, :]
            for e, q in rolls:
                Y = Y + q[0] * U[ip][:, self.chan_sleeper] * self.roll_coefficient[None, :]
            Y = Y * gain[None, :]
            shift = self.channel_shift(theta, effects, p)
            for c in np.nonzero(shift)[0]:
                Y[:, c] = np.interp(p.t - shift[c], p.t, Y[:, c])
            for e, q in chan:
                if hasattr(e, "add"):
                    Y = Y + e.add(q, self, p)
            out.append(Y)
        return out

    def channel_gain(self, theta, effects):
        """``g_c`` (n_channels,): the product of the channel effects' gains."""
        gain = np.ones(self.n_channels)
        for e, s in zip(effects, self.layout(effects)):
            if e.stage == "channel" and hasattr(e, "factor"):
                gain = gain * e.factor(theta[s], self)
        return gain

    def channel_shift(self, theta, effects, passage):
        """``delta_c`` (n_channels,) [s]: the channel effects' clock offsets on
        ``passage`` (``y_c(t) = g_c w(t - delta_c)``)."""
        shift = np.zeros(self.n_channels)
        for e, s in zip(effects, self.layout(effects)):
            if e.stage == "channel" and hasattr(e, "shift"):
                shift = shift + e.shift(theta[s], self, passage)
        return shift

    def residuals(self, theta, effects, passages, offsets=None, sleeper_cache=None, timing=True):
        """Measured minus modelled per passage, with the per-channel zero levels
        ``offsets`` [m] (profiled from these passages when ``None``) and, with
        ``timing``, one timing correction per passage.

        The axle times of a passage are estimates (from the logs, or a crew
        clock), so each passage carries a nuisance time shift ``tau_p`` and
        a stretch ``kappa_p`` (an error of the speed the axles were spaced
        with): ``y(t) ~ m(t - tau_p - kappa_p (t - t_c))``, profiled by one
        linearised least-squares step (:meth:`timing_fit`), ``r <- r +
        (tau_p + kappa_p (t - t_c)) m'``.  A clock offset is therefore only
        ever seen *relative* to the other channels.

        Returns (list of residual arrays, offsets)."""
        Y = self.predict(theta, effects, passages, sleeper_cache)
        R = [p.y - m for p, m in zip(passages, Y)]
        if offsets is None:
            offsets = self._offsets(R)
        R = [r - offsets[None, :] for r in R]
        if timing:
            for i, (p, m, r) in enumerate(zip(passages, Y, R)):
                tau, kappa, dm = self.timing_fit(p, m, r)
                if tau or kappa:
                    R[i] = r + (tau + kappa * (p.t - p.t.mean()))[:, None] * dm
        return R, offsets

    @staticmethod
    def timing_fit(passage, m, r):
        """The passage's nuisance timing [s, -]: a shift ``tau_p`` and a
        stretch ``kappa_p`` about the window's middle ``t_c``,

            y(t) ~ m(t - tau_p - kappa_p (t - t_c)),

        by one linearised least-squares step on ``m'`` and ``(t - t_c) m'``
        from the residual ``r`` before it; returns ``(tau_p, kappa_p, m')``.
        The shift is the passage's clock against the axle times; the
        stretch is an error of the speed the axle times were placed with:
        the passage finder spaces a train's axles by its speed, so 0.04 %
        (a clock 4 ms off on three of seven sleepers bends the speed that
        much) moves the first and last axles of a 20 s train 4 ms apart,
        which one shift cannot follow."""
        if m.shape[0] < 3:
            return 0.0, 0.0, None
        dm = np.gradient(m, passage.t, axis=0)
        ok = np.isfinite(r)
        a = np.where(ok, dm, 0.0)
        # sums over the channels at each sample, then over time with weights 1, w, w^2
        saa = np.einsum("ij,ij->i", a, a)
        sar = np.einsum("ij,ij->i", a, np.where(ok, r, 0.0))
        w = passage.t - passage.t.mean()
        G = np.array([[saa.sum(), w @ saa], [w @ saa, (w * w) @ saa]])
        h = -np.array([sar.sum(), w @ sar])
        if not (G[0, 0] > 0):
            return 0.0, 0.0, dm
        if np.linalg.det(G) <= 1e-12 * G[0, 0] * max(G[1, 1], 1e-300):
            return float(h[0] / G[0, 0]), 0.0, dm
        tau, kappa = np.linalg.solve(G, h)
        return float(tau), float(kappa), dm

    @classmethod
    def timing_shift(cls, passage, m, r):
        """The passage's nuisance time shift ``tau_p`` [s] of :meth:`timing_fit`
        (at the window's middle) and ``m'``."""
        tau, _, dm = cls.timing_fit(passage, m, r)
        return tau, dm

    def _offsets(self, R):
        s = np.zeros(self.n_channels)
        c = np.zeros(self.n_channels)
        for r in R:
            ok = np.isfinite(r)
            s += np.where(ok, r, 0).sum(0)
            c += ok.sum(0)
        return s / np.maximum(c, 1)
