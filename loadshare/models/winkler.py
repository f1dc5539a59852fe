"""Continuous rail on a Winkler foundation (Winkler / Zimmermann).

An infinite Euler–Bernoulli beam (bending stiffness ``EI``, N m², one rail)
on a continuous elastic foundation of modulus ``u`` (N/m per m of rail,
i.e. N/m²) under a point load ``Q`` (N) at ``x = 0``::

    EI w'''' + u w = Q δ(x)
    w(x) = Q β / (2u) · e^{−β|x|} (cos β|x| + sin β|x|),   β = (u / 4EI)^{1/4}

``w`` in m, positive downward, ``β`` in 1/m.  Equilibrium ``∫ u w dx = Q``.
Zimmermann's equivalence for discrete sleepers at spacing ``a`` with a
support stiffness ``k`` (N/m per rail seat): ``u = k / a``; the reaction of
the sleeper at ``x_i`` is then ``R_i ≈ u a w(x_i) = k w(x_i)``.  Several
axles superpose linearly.

Default ``EI = 6.4e6 N m²``: one CHN60N rail (I ≈ 3.05e-5 m⁴, E = 210 GPa).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from loadshare.models._kernels import winkler_axles
from loadshare.models.base import TrackEstimator, check_positive
from loadshare.models.passage import as_passages, stack_measurements
from loadshare.sharing.ratios import RatioInputError

__all__ = ["CHN60N_EI", "winkler_beta", "winkler_modulus", "winkler_deflection",
           "winkler_reactions", "WinklerSharing", "WinklerBeam"]

#: Bending stiffness of one CHN60N rail, N m² (E = 2.1e11 Pa, I = 3.05e-5 m⁴).
CHN60N_EI = 6.4e6


def winkler_beta(u, EI=CHN60N_EI) -> np.ndarray:
    """β = (u / 4EI)^{1/4}, 1/m, for track modulus ``u`` (N/m²)."""
    return (check_positive("track modulus u", u) / (4.0 * check_positive("EI", EI))) ** 0.25


def winkler_modulus(beta, EI=CHN60N_EI) -> np.ndarray:
    """u = 4 EI β⁴, N/m², the inverse of :func:`winkler_beta`."""
    return 4.0 * check_positive("EI", EI) * check_positive("beta", beta) ** 4


def _shape(beta, x):
    bx = beta * np.abs(x)
    return np.exp(-bx) * (np.cos(bx) + np.sin(bx))


def winkler_deflection(x, Q=1.0, u=None, EI=CHN60N_EI, beta=None) -> np.ndarray:
    """Rail deflection w(x) (m) for a load ``Q`` (N) at x = 0.

    Give the track modulus ``u`` (N/m²); ``beta`` (1/m) may be given instead
    together with ``EI`` (then ``u = 4 EI β⁴``)."""
    if u is None and beta is None:
        raise RatioInputError("winkler_deflection needs the track modulus u or beta")
    if u is None:
        u = winkler_modulus(beta, EI)
    b = winkler_beta(u, EI)
    return Q * b / (2.0 * u) * _shape(b, np.asarray(x, dtype=float))


def winkler_reactions(x_sleepers, axle_x, loads, u, spacing, EI=CHN60N_EI) -> np.ndarray:
    """Sleeper reactions R_i = u a Σ_axles w(x_i − x_a) (N) of the Zimmermann model.

    ``x_sleepers`` (n,), ``axle_x`` (..., n_axles) and ``loads`` (n_axles,)
    in m and N; returns (..., n)."""
    xs = np.asarray(x_sleepers, dtype=float)
    xa = np.asarray(axle_x, dtype=float)
    q = np.broadcast_to(np.asarray(loads, dtype=float), xa.shape[-1:])
    a = float(check_positive("sleeper spacing", spacing))
    w = winkler_deflection(xs - xa[..., :, None], 1.0, u, EI)
    return u * a * np.einsum("...an,a->...n", w, q)


class _Winkler(TrackEstimator):
    """What both Winkler estimators share: the modulus ``u`` fitted in ``log u``
    by Levenberg-Marquardt, its Jacobian covariance, the derived ``beta_``
    and ``k_support_``."""

    def _check_settings(self) -> tuple[float, float]:
        EI = float(check_positive("EI", self.EI))
        u0 = float(check_positive("track modulus u", self.u))
        check_positive("spacing", self.spacing)
        return EI, u0

    def _solve(self, resid, p0, names, n_ok: int, EI: float):
        sol = least_squares(resid, p0, method="lm", xtol=1e-12, ftol=1e-12)
        dof = n_ok - len(p0)
        J = sol.jac
        s2 = 2.0 * sol.cost / dof if dof > 0 else np.nan
        try:
            cov = np.linalg.inv(J.T @ J) * s2  # scaled residuals: the scale cancels
        except np.linalg.LinAlgError:
            cov = np.full((len(p0), len(p0)), np.inf)
        self.param_names_ = tuple(names)
        self.params_ = np.asarray(sol.x, dtype=float)
        self.cov_ = cov
        self.u_ = float(np.exp(sol.x[0]))
        self.u_stderr_ = float(self.u_ * np.sqrt(cov[0, 0]))
        self.beta_ = float(winkler_beta(self.u_, EI))
        self.k_support_ = self.u_ * float(self.spacing)
        return sol, cov

    def _modulus(self) -> float:
        u = getattr(self, "u_", self.u)
        check_positive("track modulus u", u)
        return u

    def reactions(self, x_sleepers, axle_x, loads) -> np.ndarray:
        """Sleeper reactions (N) with the fitted (or given) modulus."""
        return winkler_reactions(x_sleepers, axle_x, loads, self._modulus(), self.spacing, self.EI)


class WinklerSharing(_Winkler):
    """Sharing ratios of the Winkler (Zimmermann) track, fitted to measured ratios.

    ``X`` = sleeper positions (n,) in m relative to the first axle, ``y`` =
    sharing ratios in %, (n,) or (m, n).  The predicted ratio is the
    Zimmermann reaction normalised like Eq. (2)::

        beta_i = total · Σ_a w(x_i − x_a) / Σ_j Σ_a w(x_j − x_a)

    with axles at ``axle_x_m`` (dual axle: ``(0, -1.8)``, ``total = 200``).
    Only the shape enters, so the load is not needed; ``fit`` finds β (and
    ``u = 4 EI β⁴`` with the given ``EI``).

    Parameters
    ----------
    EI : rail bending stiffness, N m² (one rail).
    spacing : sleeper spacing a, m (for reactions and ``k_support_``).
    u : starting (or, unfitted, the used) track modulus, N/m².
    axle_x_m : axle positions, m.
    total : what the ratios add up to (100 single axle, 200 dual).

    Attributes
    ----------
    u_, u_stderr_ : track modulus (N/m²) and its standard error.
    beta_ : β (1/m);  k_support_ = u_ · a (N/m, Zimmermann).
    params_, cov_ : ``log_u`` (``param_names_``) and its variance
        (Jacobian based, scaled by the residual variance).
    """

    fits_on = "ratios"  #: what ``fit`` takes: sharing ratios at positions, or passages

    def __init__(self, EI: float = CHN60N_EI, spacing: float = 0.6, u: float = 8.0e7,
                 axle_x_m=(0.0,), total: float = 100.0):
        self.EI = EI
        self.spacing = spacing
        self.u = u
        self.axle_x_m = axle_x_m
        self.total = total

    def _ratio_model(self, x, u):
        xa = np.atleast_1d(np.asarray(self.axle_x_m, dtype=float))
        w = winkler_deflection(x[:, None] - xa[None, :], 1.0, u, self.EI).sum(axis=1)
        return self.total * w / w.sum()

    def fit(self, X, y):
        EI, u0 = self._check_settings()
        x = np.asarray(X, dtype=float).reshape(-1)
        r = np.asarray(y, dtype=float)
        r2 = r[None, :] if r.ndim == 1 else r
        if r2.ndim != 2 or r2.shape[1] != x.size:
            raise RatioInputError(f"y has shape {r.shape}; expected ({x.size},) or (m, {x.size})")
        ok = np.isfinite(r2)

        def resid(p):
            return (np.broadcast_to(self._ratio_model(x, np.exp(p[0])), r2.shape) - r2)[ok]

        self._solve(resid, [np.log(u0)], ["log_u"], int(ok.sum()), EI)
        return self

    def predict(self, X):
        return self._ratio_model(np.asarray(X, dtype=float).reshape(-1), self._modulus())

    def _residuals(self, X, y):
        meas = np.asarray(y, dtype=float)
        pred = np.broadcast_to(self.predict(X), meas.shape)
        ok = np.isfinite(meas)
        return meas[ok], pred[ok]


class WinklerBeam(_Winkler):
    """Sleeper displacement histories of the Winkler (Zimmermann) track under passages.

    ``X`` = list of :class:`~loadshare.models.TrainPassage`, ``y`` =
    (n_samples, n_channels) per passage in m: the sleeper displacement is
    the rail deflection at the sleeper, superposed over the passage's axles
    at their positions ``x_a(t)``::

        y_ch(t) = f Σ_a Q_a w(x_ch − x_a(t))

    ``fit`` finds ``u`` (EI given) and, with ``fit_load=True``, the common
    factor ``f`` on every axle load (the load unknown up to its
    distribution).  Sharing ratios are :class:`WinklerSharing`'s job.

    Parameters
    ----------
    EI : rail bending stiffness, N m² (one rail).
    spacing : sleeper spacing a, m (for reactions and ``k_support_``).
    u : starting (or, unfitted, the used) track modulus, N/m².
    fit_load : fit the load factor ``f`` too.

    Attributes
    ----------
    u_, u_stderr_ : track modulus (N/m²) and its standard error.
    beta_ : β (1/m);  k_support_ = u_ · a (N/m, Zimmermann).
    load_factor_, load_factor_stderr_ : with ``fit_load``.
    params_, cov_ : the fitted parameters (``param_names_``: ``log_u`` [,
        ``load_factor``]) and their covariance (Jacobian based, scaled by
        the residual variance).
    """

    fits_on = "passages"  #: what ``fit`` takes: sharing ratios at positions, or passages

    def __init__(self, EI: float = CHN60N_EI, spacing: float = 0.6, u: float = 8.0e7,
                 fit_load: bool = False):
        self.EI = EI
        self.spacing = spacing
        self.u = u
        self.fit_load = fit_load

    @staticmethod
    def _passages(X):
        from loadshare.models.passage import TrainPassage

        if isinstance(X, TrainPassage) or (isinstance(X, (list, tuple)) and len(X) > 0
                                           and isinstance(X[0], TrainPassage)):
            return as_passages(X)
        raise RatioInputError("WinklerBeam takes passages (TrainPassage); "
                              "for sharing ratios at sleeper positions use WinklerSharing")

    def _passage_model(self, passages, u, factor=1.0):
        b = float(winkler_beta(u, self.EI))
        reach = 12.0 / b  # e^{-12} ≈ 6e-6 of the peak: beyond that an axle is not felt
        out = []
        for p in passages:
            xu, ch = np.unique(p.x_m, return_inverse=True)  # L, C, R channels share a sleeper
            y = np.zeros((p.n_samples, xu.size))
            lo, hi = p.x_m.min() - reach, p.x_m.max() + reach
            start, stop = p.axle_windows(lo, hi)
            winkler_axles(p.time_s, float(p.x_front0_m), float(p.direction * p.speed_mps), float(p.t_ref_s),
                          p.direction * p.axle_offsets_m, p.axle_loads_N, start, stop, xu,
                          b, factor * b / (2.0 * u), y)
            out.append(y[:, ch])
        return out

    def fit(self, X, y):
        EI, u0 = self._check_settings()
        ps = self._passages(X)
        meas = np.concatenate([m.ravel() for m in stack_measurements(ps, y)])
        ok = np.isfinite(meas)
        scale = np.nanstd(meas[ok]) or 1.0

        def resid(p):
            f = p[1] if self.fit_load else 1.0
            pr = np.concatenate([m.ravel() for m in self._passage_model(ps, np.exp(p[0]), f)])
            return (pr[ok] - meas[ok]) / scale

        p0 = [np.log(u0)] + ([1.0] if self.fit_load else [])
        names = ["log_u"] + (["load_factor"] if self.fit_load else [])
        sol, cov = self._solve(resid, p0, names, int(ok.sum()), EI)
        if self.fit_load:
            self.load_factor_ = float(sol.x[1])
            self.load_factor_stderr_ = float(np.sqrt(cov[1, 1]))
        return self

    def predict(self, X):
        """Displacement (m), the passages' samples stacked: (Σ n_samples, n_channels)."""
        return np.concatenate(self.predict_passages(X), axis=0)

    def predict_passages(self, X) -> list[np.ndarray]:
        """Displacement (m) per passage, (n_samples, n_channels) each."""
        u = self._modulus()
        return self._passage_model(self._passages(X), u, getattr(self, "load_factor_", 1.0))

    def _targets(self, X, y):
        return np.concatenate(stack_measurements(self._passages(X), y), axis=0)
