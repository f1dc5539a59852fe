"""Gaussian descriptions of the sharing ratios: the paper's Eqs. (1) and (3).

Both estimators take ``X`` = positions of the sleepers relative to the wheel,
``x_i`` in metres ((n,) or (n, 1)), and ``y`` = sharing ratios in percent,
(n,) for one set of ratios or (m, n) for m sets (passages) at the same
positions, fitted together.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.optimize import curve_fit, least_squares

from loadshare.models.base import TrackEstimator, check_positive
from loadshare.sharing.ratios import RatioInputError

__all__ = ["gaussian_sharing", "GaussianSharing", "paper_gaussian", "PaperGaussian"]


def _positions(X) -> np.ndarray:
    x = np.asarray(X, dtype=float)
    if x.ndim == 2 and x.shape[1] == 1:
        x = x[:, 0]
    if x.ndim != 1 or x.size == 0 or np.any(~np.isfinite(x)):
        raise RatioInputError("X must be the sleeper positions, a finite (n,) or (n, 1) array in m")
    return x


def _ratios(y, n: int) -> np.ndarray:
    r = np.asarray(y, dtype=float)
    if r.ndim == 1:
        r = r[None, :]
    if r.ndim != 2 or r.shape[1] != n:
        raise RatioInputError(f"y has shape {np.shape(y)}; expected ({n},) or (m, {n}): one ratio per position")
    return r


def gaussian_sharing(x, sigma: float, total: float = 100.0) -> np.ndarray:
    """Eq. (1): alpha_i = exp(-x_i²/2σ²) / Σ_j exp(-x_j²/2σ²), times ``total``.

    ``x`` (m) are the sleepers carrying the wheel load, relative to the wheel
    contact point (the paper: n = 5 with the wheel above a sleeper, 6 between
    sleepers); ``sigma`` (m) is the shape parameter."""
    x = np.asarray(x, dtype=float)
    s = float(check_positive("sigma", sigma))
    e = np.exp(-(x ** 2) / (2.0 * s * s))
    return total * e / e.sum()


class _RatioEstimator(TrackEstimator):
    """Estimators of sharing ratios at sleeper positions: ``y`` is one row of
    ratios (n,) or one row per passage (m, n), compared with ``predict(X)`` broadcast."""

    fits_on = "ratios"  #: what ``fit`` takes: sharing ratios at positions, or passages

    def _targets(self, X, y):
        r = _ratios(y, _positions(X).size)
        return r[0] if np.ndim(y) == 1 else r

    def _residuals(self, X, y):
        meas = self._targets(X, y)
        pred = np.broadcast_to(self.predict(X), meas.shape)
        ok = np.isfinite(meas)
        return meas[ok], pred[ok]


class GaussianSharing(_RatioEstimator):
    """Eq. (1) (Lv et al.): sharing ratios as a normalised Gaussian of position.

        alpha_i = exp(-x_i² / 2σ²) / Σ_j exp(-x_j² / 2σ²)          [× total, %]

    ``x_i`` in m relative to the wheel, σ in m.  ``fit`` finds σ by ordinary
    least squares on the ratios themselves, ``min_σ Σ (total·α_i(σ) − y_i)²``
    (absolute residuals in percentage points).  This is the definition that
    reproduces the reference values σ = 0.738 m (clean) and 0.520 m (sandy)
    for Table 1 at 0.6 m spacing; a fit on relative or logarithmic residuals
    gives 0.736 / 0.476 m instead, since it weights the small end shares.

    Parameters
    ----------
    total : what the ratios add up to (100 %).
    sigma : σ (m); used as the starting value of ``fit``, and by ``predict``
        without fitting.
    bounds : search interval for σ, m.

    Attributes
    ----------
    sigma_ : fitted σ, m.
    sigma_stderr_ : its standard error from the Jacobian, residual variance
        with ``N − 1`` degrees of freedom (NaN when N = 1).
    """

    def __init__(self, total: float = 100.0, sigma: float = 0.6, bounds=(0.02, 10.0)):
        self.total = total
        self.sigma = sigma
        self.bounds = bounds

    def fit(self, X, y):
        x = _positions(X)
        r = _ratios(y, x.size)
        ok = np.isfinite(r)
        if not np.any(ok):
            raise RatioInputError("no finite sharing ratio to fit")
        lo, hi = (float(b) for b in check_positive("bounds", self.bounds))
        s0 = float(np.clip(check_positive("sigma", self.sigma), lo * 1.0001, hi * 0.9999))

        def resid(p):
            return (np.broadcast_to(gaussian_sharing(x, p[0], self.total), r.shape) - r)[ok]

        sol = least_squares(resid, [s0], bounds=([lo], [hi]), x_scale=[s0], xtol=1e-14, ftol=1e-14)
        self.sigma_ = float(sol.x[0])
        dof = int(ok.sum()) - 1
        J = sol.jac
        jtj = float(J[:, 0] @ J[:, 0])
        self.sigma_stderr_ = (float(np.sqrt(2.0 * sol.cost / dof / jtj))
                              if dof > 0 and jtj > 0 else float("nan"))
        self.n_obs_ = int(ok.sum())
        return self

    def predict(self, X) -> np.ndarray:
        s = getattr(self, "sigma_", self.sigma)
        return gaussian_sharing(_positions(X), s, self.total)



def paper_gaussian(x, a: float, b: float, x0: float, c: float) -> np.ndarray:
    """Eq. (3): y = a / (b √(2π)) · exp(−(x − x0)² / (2 b²)) + c.

    The printed Eq. (3) has ``e^{+(x−x0)²/2b²}``; the minus sign was lost in
    typesetting (with a plus the curve would grow without bound away from
    the wheel, contradicting Fig. 8).  ``x``, ``x0`` and ``b`` in m, ``y``
    and ``c`` in %, ``a`` in % · m."""
    x = np.asarray(x, dtype=float)
    return a / (b * np.sqrt(2.0 * np.pi)) * np.exp(-((x - x0) ** 2) / (2.0 * b * b)) + c


class PaperGaussian(_RatioEstimator):
    """Eq. (3): the paper's nonlinear fit of the single-axle ratios.

        y_i = a / (b √(2π)) · exp(−(x_i − x0)² / (2 b²)) + c          [%]

    (the minus sign in the exponent restored, see :func:`paper_gaussian`).
    ``a`` (% · m) scales the amplitude, ``b`` (m) is the width (the standard
    deviation), ``x0`` (m) the wheel position, ``c`` (%) an offset that
    adjusts the end sleepers.

    ``fit`` uses ``scipy.optimize.curve_fit`` (Levenberg–Marquardt); the
    covariance is scaled by the residual variance
    ``Σ r² / (N − n_params)`` (``absolute_sigma=False``), so ``stderr_`` is
    the usual standard error of a least-squares fit with unknown noise.

    Parameters
    ----------
    x0 : None to fit the wheel position, or a fixed value (m).
    p0 : optional starting values ``(a, b, x0, c)``.

    Attributes
    ----------
    params_ : array ``(a, b, x0, c)`` (order ``param_names_``).
    cov_ : (4, 4) covariance of ``params_`` (zero row and column for a
        fixed ``x0``; ``inf`` when the fit is exact, N = number of free
        parameters, and the residual variance is undefined).
    stderr_ : (4,) standard errors, ``sqrt(diag(cov_))``.
    """

    def __init__(self, x0: float | None = None, p0=None):
        self.x0 = x0
        self.p0 = p0

    def fit(self, X, y):
        x = _positions(X)
        r = _ratios(y, x.size)
        xx = np.broadcast_to(x, r.shape)
        ok = np.isfinite(r)
        xs, ys = xx[ok], r[ok]
        n_par = 3 if self.x0 is not None else 4
        if xs.size < n_par:
            raise RatioInputError(f"Eq. (3) has {n_par} free parameters but only {xs.size} ratios were given")
        if self.p0 is not None:
            a0, b0, m0, c0 = (float(v) for v in self.p0)
        else:
            c0 = float(ys.min())
            w = np.clip(ys - c0, 0, None) + 1e-12
            m0 = float(np.sum(w * xs) / np.sum(w)) if self.x0 is None else float(self.x0)
            b0 = float(np.sqrt(np.sum(w * (xs - m0) ** 2) / np.sum(w))) or 0.5
            a0 = float((ys.max() - c0) * b0 * np.sqrt(2 * np.pi))
        if self.x0 is None:
            f, p0 = paper_gaussian, [a0, b0, m0, c0]
        else:
            fx = float(self.x0)
            f = lambda xv, a, b, c: paper_gaussian(xv, a, b, fx, c)  # noqa: E731
            p0 = [a0, b0, c0]
        with warnings.catch_warnings():
            # an exact fit (N == n_params) gives an infinite covariance: reported as inf, not warned
            warnings.simplefilter("ignore")
            popt, pcov = curve_fit(f, xs, ys, p0=p0, absolute_sigma=False, maxfev=20000)
        popt = np.asarray(popt, dtype=float)
        popt[1] = abs(popt[1])  # b enters squared except in the amplitude, keep it positive
        free = [0, 1, 2, 3] if self.x0 is None else [0, 1, 3]
        full = np.zeros(4)
        full[free] = popt
        if self.x0 is not None:
            full[2] = float(self.x0)
        cov = np.zeros((4, 4))
        cov[np.ix_(free, free)] = np.asarray(pcov, dtype=float)
        self.param_names_ = ("a", "b", "x0", "c")
        self.params_ = full
        self.cov_ = cov
        self.stderr_ = np.sqrt(np.clip(np.diag(cov), 0, None))
        self.n_obs_ = int(xs.size)
        return self

    def predict(self, X) -> np.ndarray:
        self._check_fitted("params_")
        a, b, x0, c = self.params_
        return paper_gaussian(_positions(X), a, b, x0, c)

