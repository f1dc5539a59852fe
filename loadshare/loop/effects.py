"""The library of candidate effects: small, documented extensions of the baseline.

Every effect has physical parameters (SI inside, field units in the report
keys), a place (``where``: a sleeper, a channel, a log file, or the whole
track) and acts on one stage of the forward model of
:mod:`loadshare.loop.model`:

``stiffness``  multiplies the support stiffness ``k_k`` of the sleepers
``support``    replaces the linear support law at one sleeper by a non-linear
               one, through its deficit ``D(w) = k w - R(w)`` (track Eq. 3)
``damping``    adds a viscous support force ``c dw/dt`` (first order in ``c``)
``channel``    acts on what a transducer reports: gain, drift, clock offset,
               roll of the sleeper under unequal wheel loads

Effects (displacement ``w`` [m], positive downward; reaction ``R`` [N]):

voided_sleeper(sleeper, both) R = k max(w - g, 0): the sleeper hangs in a gap
                             ``g`` [m] before it bears on the ballast.
voided_sleeper(sleeper, L|R) the gap under one half only: the rigid sleeper
                             heaves and rolls on its two bed halves, both
                             rails through their symmetric and antisymmetric
                             modes (see :class:`HalfVoid`).
support_stiffness(sleeper)   k_s = f k0 at one sleeper (``f`` stiffness ratio).
support_stiffness({})        k_b(x) = k_b0 (1 + g (x - x_c)): the ballast's
                             stiffness (below the pad) changing along the
                             track (``g`` [1/m]).
support_stiffness(profile)   k(x) = k0 exp(sum a_i phi_i(x)): a smooth profile
                             (Legendre P_1..P_3 over the zone) or a factor
                             at every instrumented sleeper at once.
support_stiffness(wave)      k_b(x) = k_b0 (1 + A sin(2 pi x / L + phi)): the
                             ballast stiffness (below the pad) varying
                             periodically along the whole track, ``L`` free.
support_stiffness(step)      k_b(x) = k_b0 (1 or r either side of x_s): a
                             transition in the ballast's stiffness.
nonlinear_support(sleeper|{}) R = k_b s (1 + (s / w_ref)^n) for s > 0: the
                             stiffening ballast (compression ``s``) under the
                             rail pad, ``n`` free, at one sleeper or over the
                             instrumented zone (two sleepers beyond each end).
support_damping(sleeper)     R = k w + (c0 + c) dw/dt at one sleeper, ``c``
                             [N s/m] the damping beyond the track's uniform
                             ``c0`` (a baseline parameter); quasi-static, to
                             first order: w = w_lin - F c dw_lin/dt.
transducer_drift(channel)    y = w + r (t - t_mid), ``r`` [m/s]; or settling,
                             y = w + A exp(-(t - t_first) / tau); or smooth,
                             y = w + sum_i c_i P_i(u), Legendre P_1..P_3 of
                             the time over the campaign (``u`` in [-1, 1]).
channel_gain(channel)        y = g w (calibration factor ``g``, 1 = right).
time_offset(file)            y(t) = w(t - delta): the file's clock runs
                             ``delta`` [s] ahead of the others.
lateral_imbalance({})        wheel loads Q_L,R = Q (1 +- e)/2; the antisymmetric
                             part rolls the rigid sleepers (bed reacting at the
                             centroid of each half, y = +-L/4), seen at the
                             transducer's lateral position ``y_c`` (negative
                             on the left); see the class.

The library is not a list: every effect is registered once, with the scope
of places it can act at (:func:`register_effect`; ``sleeper``, ``track``,
``channel``, ``clock``), and :func:`candidate_library` builds every
registered candidate at every place of a campaign.  A new effect is one
subclass of :class:`Effect` in a file of its own, registered there::

    @register_effect(scope="sleeper")
    class CrackedSleeper(Effect):
        name = "cracked_sleeper"
        ...
"""
from __future__ import annotations

import numpy as np

HOUR_S = 3600.0


class Effect:
    """A candidate effect: name, place, parameters and its hook on the model."""

    name = ""
    stage = ""
    param_names: tuple = ()
    #: starting points of the fit (internal SI values), tried in turn
    starts: tuple = ()
    lower: tuple = ()
    upper: tuple = ()
    #: parameters at which the effect does nothing
    null: tuple = ()
    #: typical size of each parameter (the optimiser works in these units)
    scale: tuple = ()

    def __init__(self, where: dict | None = None):
        self.where = dict(where or {})

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def key(self) -> tuple:
        return (self.name, tuple(sorted(self.where.items())))

    def label(self) -> str:
        w = ", ".join(f"{k} {v}" for k, v in self.where.items())
        return f"{self.name}({w})" if w else self.name

    def report(self, p, model) -> dict:
        """Parameters in field units, the unit in the key (SI names by default)."""
        return {n: float(v) for n, v in zip(self.param_names, p)}

    def bounds(self):
        return np.asarray(self.lower, float), np.asarray(self.upper, float)


class _SleeperEffect(Effect):
    def __init__(self, sleeper):
        super().__init__({"sleeper": str(sleeper)})
        self.sleeper = str(sleeper)


class VoidedSleeper(_SleeperEffect):
    """Gap ``g`` [m] under both halves of the sleeper: the bed bears only once
    the sleeper has moved ``g``; with the pad in series the support force is
    ``R = k max(w - g, 0)`` (``k`` pad and ballast in series, ``w`` the rail
    deflection; the sleeper hangs on the rail while ``w < g``)."""

    name = "voided_sleeper"
    stage = "support"
    param_names = ("gap_m",)
    starts = ((0.2e-3,), (0.6e-3,), (1.5e-3,))
    lower = (0.0,)
    upper = (6e-3,)
    scale = (1e-3,)
    null = (0.0,)

    def deficit(self, p, w, k, kp=np.inf):
        g = p[0]
        return k * np.minimum(w, g), k * (w < g)

    def __init__(self, sleeper):
        super().__init__(sleeper)
        self.where["side"] = "both"

    def report(self, p, model):
        return {"gap_mm": float(p[0] * 1e3)}


class NonlinearSupport(Effect):
    """Stiffening ballast with a free exponent, under the rail pad (series):

        R_b(s) = k_b s (1 + beta (s / s_ref)^n)     for s > 0,   R_b = k_b s otherwise

    ``s`` the ballast compression [m], ``k_b = (1/k - 1/k_pad)^-1`` the
    linear ballast stiffness, ``s_ref`` [m] a fixed reference compression
    (the baseline's static compression under a nominal axle, so that
    ``beta`` is the relative stiffening at the compressions the data
    reach), ``beta`` >= 0 and the exponent ``n`` > 0 free.  Reported as
    ``R_b = k_b s (1 + (s / w_ref)^n)`` with ``w_ref = s_ref beta^(-1/n)``.
    At one sleeper or (``where {}``) over the instrumented zone and two
    sleepers beyond each end.

    For a rail deflection ``w`` the compression solves
    ``k_pad (w - s) = R_b(s)`` (Newton from the linear ``s``); the support
    force is ``R = k_pad (w - s)``."""

    name = "nonlinear_support"
    stage = "support"
    param_names = ("beta", "n")
    starts = ((0.3, 2.0), (1.0, 2.0))
    # exponents of granular stiffening: 0.5 (Hertzian contacts, R ~ s^1.5)
    # to 4; beyond, the law would only fit the very top of a deflection
    lower = (0.0, 0.5)
    upper = (200.0, 4.0)
    scale = (0.3, 1.0)
    null = (0.0, 2.0)
    #: screened on ``beta`` alone (``n`` at its start); ``n`` is freed in the joint fit
    screen_index = 0

    def __init__(self, sleeper=None, s_ref_m=2e-4):
        super().__init__({} if sleeper is None else {"sleeper": str(sleeper)})
        self.sleeper = None if sleeper is None else str(sleeper)
        self.s_ref_m = float(s_ref_m)

    def deficit(self, p, w, k, kp=np.inf):
        beta, n = float(p[0]), float(p[1])
        kb = 1.0 / (1.0 / k - 1.0 / kp) if np.isfinite(kp) and kp > k else k
        kpp = kp if np.isfinite(kp) and kp > k else 1e6 * k
        sr = self.s_ref_m
        w = np.asarray(w, float)
        R = k * w
        dR = np.full(w.shape, float(k))
        on = w > 0
        if beta <= 0 or not np.any(on):
            return k * w - R, k - dR
        wo = w[on]
        s = wo * kpp / (kpp + kb)
        for _ in range(30):
            a = beta * np.exp(n * np.log(np.maximum(s, 1e-300) / sr))
            f = kb * s * (1 + a) - kpp * (wo - s)
            step = f / (kb * (1 + (n + 1) * a) + kpp)
            s = np.maximum(s - step, 0.5 * s)
            if np.max(np.abs(step)) < 1e-14:
                break
        a = beta * np.exp(n * np.log(np.maximum(s, 1e-300) / sr))
        tang = kb * (1 + (n + 1) * a)
        R[on] = kpp * (wo - s)
        dR[on] = kpp * tang / (tang + kpp)
        return k * w - R, k - dR

    def report(self, p, model):
        beta, n = float(p[0]), float(p[1])
        w_ref = self.s_ref_m * beta ** (-1.0 / n) if beta > 0 else float("inf")
        return {"w_ref_mm": float(w_ref * 1e3), "n": n, "beta": beta, "s_ref_mm": self.s_ref_m * 1e3}


class HalfVoid(_SleeperEffect):
    """A gap ``g`` [m] under one half of a sleeper (the ``side`` rail seat's
    half), the other half bearing as before.  The sleeper is rigid and
    massless; it heaves ``h`` and rolls (``rho`` = displacement of the left
    rail seat point relative to the centre, the sleeper at lateral ``y``
    moves ``h - 2 y rho / b``); each rail seat sits on its pad ``k_pad / 2``,
    each bed half (centroid ``y = -+ L/4``) is a spring ``k_b / 2``:

        F_L,R = k_pad/2 (w_L,R - h -+ rho)                         (pads)
        B = k_b/2 max(h +- c rho - g, 0)  (voided half),   c = L / (2 b)
        B = k_b/2 (h +- c rho)           (the other half, linear)
        F_L + F_R = B_L + B_R,   F_L - F_R = c (B_L - B_R)         (equilibrium)

    with ``g`` on the voided side and 0 on the other.  The rail pair enters as
    its symmetric part ``w_s = (w_L + w_R)/2`` (force ``R_s = F_L + F_R``) and
    its antisymmetric part ``w_a = (w_L - w_R)/2`` (force ``R_a = F_L - F_R``);
    the antisymmetric rail is the baseline beam on the roll supports of
    :class:`LateralImbalance`, so a one-sided void both softens the sleeper
    and rolls it, and the rails carry the roll to the neighbours."""

    name = "voided_sleeper"
    stage = "support"
    modes = 2
    param_names = ("gap_m",)
    starts = ((0.1e-3,), (0.4e-3,), (1.2e-3,))
    lower = (0.0,)
    upper = (6e-3,)
    scale = (1e-3,)
    null = (0.0,)

    def __init__(self, sleeper, side):
        super().__init__(sleeper)
        if side not in ("L", "R"):
            raise ValueError("side must be L or R")
        self.side = side
        self.where["side"] = side

    def forces(self, p, ws, wa, k, kp, c):
        """Rail-seat forces ``(R_s, R_a)`` [N] and their Jacobian
        ``d(R_s, R_a)/d(w_s, w_a)`` (n, 2, 2) for rail displacements ``ws, wa``."""
        g = float(p[0])
        kb = 1.0 / (1.0 / k - 1.0 / kp) if np.isfinite(kp) and kp > k else k
        kpp = kp if np.isfinite(kp) and kp > k else 1e6 * k
        gl, gr = (g, 0.0) if self.side == "L" else (0.0, g)
        kh = 0.5 * kb
        n = ws.size
        aL = np.ones(n, bool)
        aR = np.ones(n, bool)
        for _ in range(6):
            a, b_ = kh * aL, kh * aR
            # unknowns (h, rho): kpp (ws - h) = a (h + c rho - gl) + b (h - c rho - gr)
            #                    kpp (wa - rho) = c [a (h + c rho - gl) - b (h - c rho - gr)]
            m11 = kpp + a + b_
            m12 = c * (a - b_)
            m22 = kpp + c * c * (a + b_)
            r1 = kpp * ws + a * gl + b_ * gr
            r2 = kpp * wa + c * (a * gl - b_ * gr)
            det = m11 * m22 - m12 * m12
            h = (m22 * r1 - m12 * r2) / det
            rho = (m11 * r2 - m12 * r1) / det
            # only the voided half can leave the bed; the other is linear about
            # the dead-load state in both directions, as every baseline support
            nL = (h + c * rho > gl) if self.side == "L" else aL
            nR = (h - c * rho > gr) if self.side == "R" else aR
            if np.array_equal(nL, aL) and np.array_equal(nR, aR):
                break
            aL, aR = nL, nR
        Rs = kpp * (ws - h)
        Ra = kpp * (wa - rho)
        # d(h, rho)/d(ws, wa) = kpp M^-1
        inv = np.stack([np.stack([m22, -m12], -1), np.stack([-m12, m11], -1)], -2) / det[:, None, None]
        J = kpp * (np.eye(2)[None] - kpp * inv)
        return Rs, Ra, J

    def deficit2(self, p, ws, wa, k, ka, kp, c):
        """Deficits ``(k w_s - R_s, k_a w_a - R_a)`` and their Jacobian (n, 2, 2)."""
        Rs, Ra, J = self.forces(p, ws, wa, k, kp, c)
        dD = np.zeros_like(J)
        dD[:, 0, 0] = k
        dD[:, 1, 1] = ka
        return k * ws - Rs, ka * wa - Ra, dD - J

    def report(self, p, model):
        return {"gap_mm": float(p[0] * 1e3)}


class SleeperStiffness(_SleeperEffect):
    """Support stiffness of one sleeper ``k_s = f k0`` (parameter ``log f``)."""

    name = "support_stiffness"
    stage = "stiffness"
    param_names = ("log_ratio",)
    starts = ((np.log(0.6),), (np.log(1.6),))
    lower = (np.log(0.03),)
    upper = (np.log(30.0),)
    scale = (1.0,)
    null = (0.0,)

    def log_factor(self, p, model):
        out = np.zeros(model.n_model_sleepers)
        out[model.inst_model_idx[model.sleeper_index(self.sleeper)]] = p[0]
        return out

    def report(self, p, model):
        f = float(np.exp(p[0]))
        k = f * model.k0()
        kp = model.k_pad_fitted()
        kb0 = 1.0 / (1.0 / model.k0() - 1.0 / kp) if kp > model.k0() else float("nan")
        kb = 1.0 / (1.0 / k - 1.0 / kp) if kp > k else float("inf")
        return {"stiffness_ratio": f, "ballast_stiffness_ratio": float(kb / kb0), "k_kN_per_mm": k * 1e-6}


def series_log_ratio(f_b, k0: float, k_pad: float) -> np.ndarray:
    """``log(k / k0)`` of a rail-seat support whose ballast stiffness (below the
    pad, in series with it) is ``f_b`` times the baseline's: with
    ``k_b0 = (1/k0 - 1/k_pad)^-1``, ``k = (1/k_pad + 1/(f_b k_b0))^-1``.
    Where the pad is not stiffer than the support (no ballast share can be
    told), the factor is taken on the whole support."""
    f_b = np.asarray(f_b, float)
    if not k_pad > 1.0001 * k0:
        return np.log(f_b)
    kb0 = 1.0 / (1.0 / k0 - 1.0 / k_pad)
    return np.log(1.0 / (1.0 / k_pad + 1.0 / (f_b * kb0)) / k0)


class _BallastStiffness(Effect):
    """A support-stiffness effect written on the ballast below the pad: a
    subclass gives ``ballast_factor(p, model)`` on the model sleepers, and
    :meth:`LoopModel.stiffness` sets it in series with the parameter
    vector's own ``k0`` and pad (:func:`series_log_ratio`)."""

    name = "support_stiffness"
    stage = "stiffness"

    def log_factor(self, p, model):
        """At the last fitted ``k0`` and pad (for the reports)."""
        return series_log_ratio(self.ballast_factor(p, model), model.k0(), model.k_pad_fitted())


class StiffnessGradient(_BallastStiffness):
    """The ballast stiffness changing along the track at a steady rate,
    ``k_b(x) = k_b0 (1 + g (x - x_c))`` (``g`` [1/m], ``x_c`` the middle of
    the instrumented zone; at least 0.05 k_b0 far out), below the rail pad
    and in series with it (:func:`series_log_ratio`), over every model
    sleeper: a transition towards a stiffer or softer formation."""

    param_names = ("gradient_per_m",)
    starts = ((0.05,), (-0.05,))
    lower = (-0.5,)
    upper = (0.5,)
    scale = (0.05,)
    null = (0.0,)

    def __init__(self):
        super().__init__({})

    def ballast_factor(self, p, model):
        return np.maximum(1.0 + p[0] * (model.x_model - model.x_centre), 0.05)

    def report(self, p, model):
        x = np.asarray(model.data.sleeper_x_m, float)
        k = model.k0() * np.exp(self.log_factor(p, model))[model.inst_model_idx]
        lo, hi = int(np.argmin(x)), int(np.argmax(x))
        return {"ballast_gradient_per_m": float(p[0]),
                "change_per_m": float((k[hi] - k[lo]) / (model.k0() * (x[hi] - x[lo]))),
                "k_first_kN_per_mm": float(k[lo] * 1e-6), "k_last_kN_per_mm": float(k[hi] * 1e-6)}


class StiffnessProfile(Effect):
    """Support stiffness as a smooth profile along the track,

        k(x) = k0 exp( sum_i a_i phi_i(x) )

    over a basis ``phi`` of the model sleepers: ``basis="legendre"`` the
    Legendre polynomials ``P_1 .. P_order`` of ``xi = (x - x_c) / h``
    (``h`` half the instrumented span plus one spacing; ``xi`` held at +-1
    beyond, so the ends continue level), or ``basis="per_sleeper"`` one
    factor at every instrumented sleeper and at the ``reach`` unmeasured
    sleepers beyond each end (the sleepers farther out keep ``k0``: the
    support of an end sleeper's neighbours shapes its deflection too).
    ``a`` are log stiffness ratios (0: uniform)."""

    name = "support_stiffness"
    stage = "stiffness"

    def __init__(self, model, basis="legendre", order=3, reach=0):
        self.basis = basis
        d = model.data
        x = model.x_model
        if basis == "legendre":
            h = 0.5 * float(np.ptp(d.sleeper_x_m)) + d.spacing_m
            xi = np.clip((x - model.x_centre) / h, -1.0, 1.0)
            self.B = np.stack([np.polynomial.legendre.Legendre.basis(i)(xi) for i in range(1, order + 1)], 1)
            names = tuple(f"a{i}" for i in range(1, order + 1))
            super().__init__({"profile": f"legendre{order}"})
        elif basis == "per_sleeper":
            idx = np.asarray(model.inst_model_idx)
            order_x = np.argsort(x[idx])
            first, last = d.sleeper_labels[order_x[0]], d.sleeper_labels[order_x[-1]]
            lo, hi = int(idx.min()), int(idx.max())
            cols = list(idx) + [lo - k for k in range(1, reach + 1)] + [hi + k for k in range(1, reach + 1)]
            labels = list(d.sleeper_labels) + [f"beyond_{first}" + (f"_{k}" if k > 1 else "")
                                               for k in range(1, reach + 1)] \
                + [f"beyond_{last}" + (f"_{k}" if k > 1 else "") for k in range(1, reach + 1)]
            self.B = np.zeros((x.size, len(cols)))
            for j, v in enumerate(cols):
                self.B[v, j] = 1.0
            self.labels = labels
            names = tuple(f"log_ratio_{lab}" for lab in labels)
            super().__init__({"profile": "per_sleeper" if reach == 0 else f"per_sleeper+{reach}"})
        else:
            raise ValueError(f"unknown basis {basis!r}")
        self.param_names = names
        self.labels = getattr(self, "labels", list(d.sleeper_labels))
        m = len(names)
        self.starts = (tuple([0.0] * m),)
        self.lower = tuple([np.log(0.05)] * m)
        self.upper = tuple([np.log(20.0)] * m)
        self.scale = tuple([0.3] * m)
        self.null = tuple([0.0] * m)
        self._inst = model.inst_model_idx

    def log_factor(self, p, model):
        return self.B @ np.asarray(p, float)

    def start_from_sleepers(self, log_ratios):
        """Coefficients whose profile best matches per-sleeper log ratios
        (instrumented sleepers, label order) in least squares."""
        A = self.B[self._inst]
        a, *_ = np.linalg.lstsq(A, np.asarray(log_ratios, float), rcond=None)
        n = len(self._inst)
        if self.basis == "per_sleeper" and self.B.shape[1] > n:
            # an unmeasured neighbour starts level with the end sleeper it adjoins
            ends = {int(v): float(r) for v, r in zip(self._inst, log_ratios)}
            for j in range(n, self.B.shape[1]):
                v = int(np.argmax(self.B[:, j]))
                a[j] = ends[min(ends, key=lambda e: abs(e - v))]
        return np.clip(a, self.lower, self.upper)

    def report(self, p, model):
        idx = list(model.inst_model_idx) + [int(np.argmax(self.B[:, j]))
                                            for j in range(len(model.data.sleeper_labels), self.B.shape[1])]
        f = np.exp(self.B @ np.asarray(p, float))[idx]
        kp = model.k_pad_fitted()
        k = f * model.k0()
        kb0 = 1.0 / (1.0 / model.k0() - 1.0 / kp) if kp > model.k0() else float("nan")
        with np.errstate(divide="ignore"):
            kb = np.where(kp > k, 1.0 / np.maximum(1.0 / k - 1.0 / kp, 1e-300), np.inf)
        out = {f"stiffness_ratio_{lab}": float(v) for lab, v in zip(self.labels, f)}
        out.update({f"ballast_stiffness_ratio_{lab}": float(v / kb0) for lab, v in zip(self.labels, kb)})
        return out


class StiffnessWave(_BallastStiffness):
    """The ballast stiffness varying periodically along the track,

        k_b(x) = k_b0 (1 + a sin(2 pi q x) + b cos(2 pi q x))
               = k_b0 (1 + A sin(2 pi x / L + phi)),

    ``A = hypot(a, b)``, ``phi = atan2(b, a)`` at the campaign's ``x = 0``,
    ``L = 1/q`` [m], over every model sleeper (a wave does not stop at the
    instruments: the unmeasured neighbours shape the end sleepers'
    deflection).  It acts on the ballast below the rail pad, in series with
    it (:func:`series_log_ratio`), so the support's own ratio is not a
    sinusoid when the pad takes a share.  ``L`` runs from two sleeper
    spacings (the shortest wave the sleepers sample) to twice the
    instrumented span plus two spacings: a longer wave shows the
    instruments less than half a period, a trend that the gradient and the
    smooth profile describe without claiming a period.  Its fit starts from
    a few wavelengths in turn.  Parameters ``(a, b, q)``, ``q`` [1/m]."""

    param_names = ("a", "b", "inverse_wavelength_per_m")
    scale = (0.1, 0.1, 0.05)

    def __init__(self, model):
        super().__init__({"profile": "wave"})
        s = float(model.data.spacing_m)
        q_max = 1.0 / (2.0 * s)
        q_min = 1.0 / (2.0 * (float(np.ptp(model.data.sleeper_x_m)) + s))
        self.lower = (-0.9, -0.9, q_min)
        self.upper = (0.9, 0.9, q_max)
        self.starts = tuple((0.0, 0.0, float(np.clip(1.0 / (n * s), q_min, q_max))) for n in (2.5, 4.0, 6.5, 10.5))
        self.null = (0.0, 0.0, self.starts[1][2])

    def ballast_factor(self, p, model):
        ph = 2.0 * np.pi * p[2] * model.x_model
        return np.maximum(1.0 + p[0] * np.sin(ph) + p[1] * np.cos(ph), 0.05)

    def report(self, p, model):
        a, b, q = (float(v) for v in p)
        f = self.ballast_factor(p, model)[model.inst_model_idx]
        out = {"amplitude": float(np.hypot(a, b)), "wavelength_m": 1.0 / q,
               "wavelength_sleepers": 1.0 / (q * float(model.data.spacing_m)),
               "phase_rad_at_x0": float(np.arctan2(b, a))}
        k = np.exp(self.log_factor(p, model))[model.inst_model_idx]
        labels = model.data.sleeper_labels
        out.update({f"stiffness_ratio_{lab}": float(v) for lab, v in zip(labels, k)})
        out.update({f"ballast_stiffness_ratio_{lab}": float(v) for lab, v in zip(labels, f)})
        return out


class StiffnessStep(_BallastStiffness):
    """A step in the ballast stiffness along the track (a transition: bridge
    or culvert approach, a change of formation, a renewed length):

        k_b(x) = k_b0 (1 + (r - 1) S((x - x_s) / w)),   S(u) = 1 / (1 + exp(-u))

    ``r`` the ratio beyond the step (towards larger ``x``) to the support
    before it, ``x_s`` [m] the step's place, ``w`` a tenth of the sleeper
    spacing (sharp: the sleepers either side take 1 and ``r`` within 1 %),
    over every model sleeper, below the pad and in series with it
    (:func:`series_log_ratio`).  ``x_s`` lies within one spacing of the
    instrumented zone; its fit starts in the middle of each bay between
    instrumented sleepers in turn.  Parameters ``(log r, x_s)``."""

    param_names = ("log_ratio", "x_step_m")

    def __init__(self, model):
        super().__init__({"profile": "step"})
        s = float(model.data.spacing_m)
        x = np.sort(np.asarray(model.data.sleeper_x_m, float))
        self.width_m = 0.1 * s
        self.lower = (np.log(0.05), float(x[0] - s))
        self.upper = (np.log(20.0), float(x[-1] + s))
        self.scale = (0.3, 0.5 * s)
        self.starts = tuple((0.0, float(0.5 * (a + b))) for a, b in zip(x[:-1], x[1:]))
        self.null = (0.0, self.starts[0][1])

    def ballast_factor(self, p, model):
        u = np.clip((model.x_model - p[1]) / self.width_m, -60.0, 60.0)
        return 1.0 + np.expm1(p[0]) / (1.0 + np.exp(-u))

    def report(self, p, model):
        d = model.data
        k = np.exp(self.log_factor(p, model))[model.inst_model_idx]
        out = {"ballast_ratio_beyond_step": float(np.exp(p[0])), "x_step_m": float(p[1])}
        out.update({f"stiffness_ratio_{lab}": float(v) for lab, v in zip(d.sleeper_labels, k)})
        return out


class SupportDamping(Effect):
    """Viscous support ``c`` [N s/m] at one sleeper, or at every sleeper (``where {}``)."""

    name = "support_damping"
    stage = "damping"
    param_names = ("c_N_s_per_m",)
    starts = ((5e4,),)
    lower = (-2e6,)
    upper = (2e7,)
    scale = (1e5,)
    null = (0.0,)

    def __init__(self, sleeper=None):
        super().__init__({} if sleeper is None else {"sleeper": str(sleeper)})
        self.sleeper = None if sleeper is None else str(sleeper)

    def report(self, p, model):
        return {"c_kN_s_per_m": float(p[0] * 1e-3)}


class _ChannelEffect(Effect):
    stage = "channel"

    def __init__(self, channel):
        super().__init__({"channel": str(channel)})
        self.channel = str(channel)


class ChannelGain(_ChannelEffect):
    """Calibration factor of one channel, ``y = g w`` (parameter ``g - 1``)."""

    name = "channel_gain"
    param_names = ("gain_minus_1",)
    starts = ((0.0,),)
    lower = (-0.9,)
    upper = (5.0,)
    scale = (0.1,)
    null = (0.0,)
    linear = True

    def factor(self, p, model):
        out = np.ones(model.n_channels)
        out[model.channel_index(self.channel)] = 1.0 + p[0]
        return out

    def report(self, p, model):
        return {"gain": float(1.0 + p[0])}


class TransducerDrift(_ChannelEffect):
    """Zero drift of one channel, ``y = w + r (t - t_mid)`` (``r`` [m/s])."""

    name = "transducer_drift"
    param_names = ("rate_m_per_s",)
    starts = ((0.0,),)
    lower = (-1e-5,)
    upper = (1e-5,)
    scale = (1e-7,)
    null = (0.0,)
    linear = True

    def add(self, p, model, passage):
        out = np.zeros((passage.n_samples, model.n_channels))
        out[:, model.channel_index(self.channel)] = p[0] * (passage.t - model.t_mid)
        return out

    def report(self, p, model):
        return {"drift_mm_per_h": float(p[0] * 1e3 * HOUR_S)}


class ExponentialDrift(_ChannelEffect):
    """Zero drift of one channel settling exponentially (a transducer coming
    to temperature): ``y = w + A exp(-(t - t_first) / tau)``, ``t_first``
    the start of the first passage.

    The constant part of ``A (1 - exp(-(t - t_on)/tau))`` is the channel's
    zero level, fitted anyway, so the onset ``t_on`` is not a separate
    parameter: the amplitude left at ``t_first``, ``A`` [m], and the rate
    ``lambda = 1/tau`` [1/s] are.  For ``tau`` much longer than the campaign
    it becomes the linear drift."""

    name = "transducer_drift"
    param_names = ("amplitude_m", "rate_per_s")
    starts = ((0.0, 1.0 / 300.0), (0.0, 1.0 / 1200.0))
    lower = (-2e-3, 1.0 / 86400.0)
    upper = (2e-3, 1.0 / 20.0)
    scale = (1e-5, 1e-3)
    null = (0.0, 1.0 / 300.0)
    screen_index = 0

    def __init__(self, channel):
        super().__init__(channel)
        self.where["form"] = "exponential"

    def add(self, p, model, passage):
        out = np.zeros((passage.n_samples, model.n_channels))
        out[:, model.channel_index(self.channel)] = p[0] * np.exp(-(passage.t - model.t_first) * p[1])
        return out

    def report(self, p, model):
        lam = float(p[1])
        return {"amplitude_at_first_passage_mm": float(p[0] * 1e3), "tau_s": float(1.0 / lam),
                "drift_mm_per_h_at_first_passage": float(-p[0] * lam * 1e3 * HOUR_S)}


class SmoothDrift(_ChannelEffect):
    """Zero drift of one channel as a smooth function of time over the campaign
    (a transducer or its amplifier following the temperature of a day):

        y = w + sum_{i=1..m} c_i P_i(u),   u = 2 (t - t_first) / (t_last - t_first) - 1

    ``P_i`` the Legendre polynomials, ``c_i`` [m] (``P_0`` is the channel's
    zero level, fitted anyway), ``m`` = ``order`` (3 by default: a slope, a
    bow and an S, what a drift that is neither straight nor settling
    shows over the passages of a campaign).  The linear and settling forms
    are its one- and two-parameter relatives, and are preferred where they
    explain as much (:func:`loadshare.loop._parsimony_penalty`).  A drift
    that wanders faster than the passages come (a random walk) is only
    followed as far as its slow part; the rest stays in the residual.

    Linear in ``c``: the screen solves it in closed form (:meth:`basis`)."""

    name = "transducer_drift"
    #: the screen fits ``c`` in closed form on this channel (``basis``)
    closed_form_screen = True

    def __init__(self, channel, order=3):
        super().__init__(channel)
        self.order = int(order)
        self.where["form"] = f"legendre{self.order}"
        self.param_names = tuple(f"c{i}_m" for i in range(1, self.order + 1))
        self.starts = ((0.0,) * self.order,)
        self.lower = (-2e-3,) * self.order
        self.upper = (2e-3,) * self.order
        self.scale = (1e-5,) * self.order
        self.null = (0.0,) * self.order

    def _legendre(self, model, t) -> np.ndarray:
        """``P_i(u(t))`` (n_t, order) at the times ``t`` [s]."""
        span = max(model.t_last - model.t_first, 1e-9)
        u = 2.0 * (np.asarray(t, float) - model.t_first) / span - 1.0
        return np.stack([np.polynomial.legendre.Legendre.basis(i)(u) for i in range(1, self.order + 1)], 1)

    def basis(self, model, passage) -> np.ndarray:
        """``P_i(u(t))`` (n_t, order) on ``passage``'s samples."""
        return self._legendre(model, passage.t)

    def add(self, p, model, passage):
        out = np.zeros((passage.n_samples, model.n_channels))
        out[:, model.channel_index(self.channel)] = self.basis(model, passage) @ np.asarray(p, float)
        return out

    def report(self, p, model):
        d = self._legendre(model, np.linspace(model.t_first, model.t_last, 201)) @ np.asarray(p, float)
        out = {f"c{i + 1}_mm": float(c * 1e3) for i, c in enumerate(p)}
        out["range_mm"] = float((np.max(d) - np.min(d)) * 1e3)
        return out


class TimeOffset(Effect):
    """Clock offset of one log file or of one DAQ stream (all its files):
    ``y(t) = w(t - delta)`` for its channels (``delta`` [s]).

    Every passage's timing is itself estimated, so only relative offsets
    exist: a stream's offset is against the stream with most channels, a
    file's against the other files of its passage."""

    name = "time_offset"
    stage = "channel"
    param_names = ("delta_s",)
    starts = ((0.0,), (0.02,), (-0.02,))
    lower = (-0.5,)
    upper = (0.5,)
    scale = (0.01,)
    null = (0.0,)

    def __init__(self, file=None, stream=None):
        super().__init__({"file": str(file)} if file is not None else {"stream": str(stream)})
        self.file = None if file is None else str(file)
        self.stream = None if stream is None else str(stream)

    def shift(self, p, model, passage):
        if self.file is not None:
            return np.array([p[0] if f == self.file else 0.0 for f in passage.files])
        return np.array([p[0] if c.stream == self.stream else 0.0 for c in model.data.channels])

    def passages_touched(self, model):
        if self.file is None:
            return None
        return [i for i, p in enumerate(model.data.passages) if self.file in p.files]

    def report(self, p, model):
        return {"offset_ms": float(p[0] * 1e3)}


class LateralImbalance(Effect):
    """Unequal wheel loads ``Q_L,R = Q (1 +- e)/2`` rolling the sleepers.

    The antisymmetric part ``+- e Q / 2`` deflects the rails oppositely; each
    rail seat is then supported by its pad in series with the roll of the
    sleeper, whose bed reacts at the centroid of each half (``y = +-L/4``):
    per seat ``k_roll = 2 k_b (L/4)^2 / b^2``.  The rail pair is the
    baseline beam with supports ``(1/k_pad + 1/(2 k_roll))^-1`` under loads
    ``e Q``; the sleeper point at ``y`` moves by ``-2 y / b`` times the seat's
    roll displacement ``R_anti / (2 k_roll)``.  Computed by
    :meth:`LoopModel.roll_response`."""

    name = "lateral_imbalance"
    stage = "channel"
    param_names = ("e",)
    starts = ((0.0,),)
    lower = (-0.9,)
    upper = (0.9,)
    scale = (0.1,)
    null = (0.0,)
    linear = True

    def __init__(self):
        super().__init__({})

    roll = True

    def report(self, p, model):
        return {"imbalance_fraction": float(p[0]), "left_fraction": float(0.5 * (1.0 + p[0]))}


# ---------------------------------------------------------------- the registry
#: where an effect can act; the library lists its candidates scope by scope
#: in this order, and within a scope in the order the effects were registered
SCOPES = ("sleeper", "track", "channel", "clock")

_REGISTRY: list[tuple[str, str, object]] = []  # (effect name, scope, candidates(model, place))


def register_effect(cls=None, *, scope: str, candidates=None):
    """Make an effect class a candidate of the library at every place of ``scope``.

    ``scope``: ``"sleeper"`` (one candidate per instrumented sleeper,
    ``place`` its label), ``"channel"`` (per transducer, ``place`` its
    name), ``"track"`` or ``"clock"`` (once, ``place`` None).
    ``candidates(model, place) -> list[Effect]`` builds them; by default
    ``cls(place)`` (``cls()`` once).  One class may be registered in
    several scopes.  Usable as a decorator: ``@register_effect(scope="sleeper")``.
    """
    if scope not in SCOPES:
        raise ValueError(f"unknown effect scope {scope!r} (scopes: {', '.join(SCOPES)})")

    def deco(c):
        if not (isinstance(c, type) and issubclass(c, Effect) and c.name):
            raise TypeError(f"{c!r} is not a named Effect subclass")
        make = candidates or (lambda model, place: [c(place)] if place is not None else [c()])
        _REGISTRY.append((c.name, scope, make))
        return c

    return deco(cls) if cls is not None else deco


def effect_names() -> tuple[str, ...]:
    """Names of the registered effects (what ``LoopSettings.effects`` may list)."""
    return tuple(dict.fromkeys(name for name, _, _ in _REGISTRY))


def __getattr__(name):
    if name == "LIBRARY_NAMES":  # the registry now, not a list frozen at import
        return effect_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _clock_candidates(model, place) -> list[Effect]:
    # clock offsets are relative: a stream (DAQ module) against the others,
    # or one log file against the rest of its stream
    # (the stream with most channels is the reference clock)
    d = model.data
    count = {}
    for c in d.channels:
        count[c.stream] = count.get(c.stream, 0) + 1
    streams = sorted(count, key=lambda s: (-count[s], s))
    out: list[Effect] = []
    if len(streams) > 1:
        out += [TimeOffset(stream=s) for s in streams[1:]]
    files = sorted({f for p in d.passages for f in p.files if f})
    if len(files) > len(streams):
        out += [TimeOffset(file=f) for f in files]
    return out


def _s_ref(model) -> float:
    return float(getattr(model, "s_ref_m", 2e-4))


register_effect(VoidedSleeper, scope="sleeper")
register_effect(HalfVoid, scope="sleeper", candidates=lambda model, s: [HalfVoid(s, "L"), HalfVoid(s, "R")])
register_effect(SleeperStiffness, scope="sleeper")
register_effect(NonlinearSupport, scope="sleeper", candidates=lambda model, s: [NonlinearSupport(s, _s_ref(model))])
register_effect(SupportDamping, scope="sleeper")
register_effect(StiffnessGradient, scope="track")
register_effect(StiffnessProfile, scope="track", candidates=lambda model, _: [
    StiffnessProfile(model, "legendre", 3), StiffnessProfile(model, "per_sleeper"),
    StiffnessProfile(model, "per_sleeper", reach=1), StiffnessWave(model), StiffnessStep(model)])
register_effect(NonlinearSupport, scope="track", candidates=lambda model, _: [NonlinearSupport(None, _s_ref(model))])
register_effect(LateralImbalance, scope="track")
register_effect(ChannelGain, scope="channel")
register_effect(TransducerDrift, scope="channel")
register_effect(ExponentialDrift, scope="channel")
register_effect(SmoothDrift, scope="channel")
register_effect(TimeOffset, scope="clock", candidates=_clock_candidates)


def candidate_library(model, names=None) -> list[Effect]:
    """Every registered candidate at every place the campaign allows.

    ``names`` restricts the library to those effect names.
    """
    d = model.data
    places = {"sleeper": list(d.sleeper_labels), "track": [None], "channel": list(d.channel_names), "clock": [None]}
    wanted = None if names is None else set(names)
    out: list[Effect] = []
    for scope in SCOPES:
        entries = [(n, make) for n, sc, make in _REGISTRY if sc == scope and (wanted is None or n in wanted)]
        for place in places[scope]:
            for _, make in entries:
                out += make(model, place)
    return out
