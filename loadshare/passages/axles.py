"""Axles from the data: train kinematics, the train's signature along the track, axle detection.

A train is a set of axles at fixed distances ``s_j`` [m] behind its first
axle.  Let ``X(t)`` [m] be the distance the first axle has travelled past
the reference sleeper (at ``x_ref``) in the direction of travel ``d``.
Axle ``j`` is above the sensor at ``x_k`` when

    X(t_jk) = s_j + d (x_k - x_ref)                                      (1)

and a quasi-static sleeper response is a sum of one influence line ``g``
per axle, scaled by the axle load,

    w_k(t) = sum_j A_j g(X(t) - s_j - d (x_k - x_ref))                  (2)

Equation (2) turns every sensor into a view of the same function of one
coordinate, ``xi = X(t) - d (x_k - x_ref)``: the train's *signature*
``f(xi) = sum_j A_j g(xi - s_j)``, a sparse non-negative impulse train
convolved with the influence line.  Axles are found by inverting that
convolution, without any consist in mind:

1. **Kinematics.**  The lag of each sleeper behind the reference one, in
   sliding windows, gives the speed ``v(t) = |x_k - x_ref| / lag`` along the
   passage; a polynomial ``v(t)`` (trains accelerate and brake) integrates
   to ``X(t)`` (:class:`Kinematics`).
2. **Signature.**  Every displacement channel and every rail-seat load
   channel (the pad force is proportional to the rail-seat deflection, so
   it has the same influence line) is put on a common grid of ``xi`` and
   averaged, each scaled to the displacement it stands for
   (:func:`signature`).
3. **Deconvolution.**  ``f = g * a`` with ``a >= 0`` sparse (an L1 penalty),
   solved by FISTA with FFT convolutions; ``g`` is the Winkler influence
   line ``exp(-beta|xi|)(cos beta xi + sin beta xi)`` [Zimmermann], whose
   ``beta`` [1/m] is the one that explains the signature best.  Clusters of
   ``a`` are the axles: position = centroid, size = sum
   (:func:`detect_axles`).  An empty wagon's axle (a quarter of a loaded
   one) stands far above the residual of the deconvolution.

Units: metres, seconds, m/s; amplitudes in the units of the signature
(metres of displacement per axle).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


# --------------------------------------------------------------------------- kinematics


def _xcorr_lag(a, b, dt, max_lag_s):
    """Lag (s) of ``b`` behind ``a`` by FFT cross-correlation with parabolic refinement."""
    a = np.nan_to_num(a - np.nanmean(a))
    b = np.nan_to_num(b - np.nanmean(b))
    n = a.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    c = np.fft.irfft(np.fft.rfft(b, nfft) * np.conj(np.fft.rfft(a, nfft)), nfft)
    m = int(max_lag_s / dt)
    c = np.concatenate([c[-m:], c[: m + 1]])
    return (_peak_index(c) - m) * dt


def _peak_index(c) -> float:
    """Index of the maximum of ``c`` refined by the parabola through it and its neighbours."""
    i = int(np.argmax(c))
    if 0 < i < c.size - 1:
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        if den != 0:
            return i + 0.5 * (c[i - 1] - c[i + 1]) / den
    return float(i)


@dataclass(frozen=True)
class Kinematics:
    """Distance travelled by the first axle past the reference sleeper.

    ``X(t) = sum_i c_i (t - t_mid)^i`` [m] for ``t`` in seconds, ``c`` the
    polynomial coefficients lowest order first (``c[1]`` is the speed at
    ``t_mid`` [m/s], ``2 c[2]`` the acceleration [m/s^2]).  ``X`` must be
    increasing over the passage (a train does not reverse).
    """

    c: tuple
    t_mid: float

    def x(self, t):
        """``X(t)`` [m]."""
        tau = np.asarray(t, dtype=float) - self.t_mid
        return np.polynomial.polynomial.polyval(tau, self.c)

    def v(self, t):
        """Speed ``dX/dt`` [m/s]."""
        tau = np.asarray(t, dtype=float) - self.t_mid
        dc = np.polynomial.polynomial.polyder(self.c)
        return np.polynomial.polynomial.polyval(tau, dc)

    @property
    def accel_mps2(self) -> float:
        """Acceleration at ``t_mid`` [m/s^2] (positive: speeding up)."""
        return 2.0 * float(self.c[2]) if len(self.c) > 2 else 0.0

    def t_of(self, X, t_lo, t_hi):
        """Inverse ``t(X)`` [s] on ``[t_lo, t_hi]``, extrapolated at the local speed outside."""
        tg = np.linspace(t_lo, t_hi, 4001)
        xg = self.x(tg)
        X = np.asarray(X, dtype=float)
        if not np.all(np.diff(xg) > 0):
            raise ValueError("train kinematics are not increasing over the passage")
        t = np.interp(X, xg, tg)
        v0, v1 = self.v(t_lo), self.v(t_hi)
        t = np.where(X < xg[0], t_lo + (X - xg[0]) / v0, t)
        return np.where(X > xg[-1], t_hi + (X - xg[-1]) / v1, t)

    @classmethod
    def constant(cls, v, t_ref, t_mid=None):
        """Constant speed ``v`` with ``X(t_ref) = 0``."""
        t_mid = t_ref if t_mid is None else t_mid
        return cls((v * (t_mid - t_ref), v), t_mid)


def _window_lag(a, b_ext, m):
    """Lag [samples] of ``b`` behind ``a``, where ``b_ext`` is ``b`` over ``a``'s window extended by
    ``m`` samples on each side, so that no lag up to ``m`` loses overlap (an unpadded window biases
    the lag toward zero)."""
    a = a - np.mean(a)
    c = np.correlate(b_ext - np.mean(b_ext), a, mode="valid")  # c[l] = sum a[i] b[i + l - m]
    return _peak_index(c) - m


def windowed_lags(t, W, x, k_ref, direction, v_guess, *, window_s=1.0, hop_s=0.25, min_level=0.1):
    """Sliding-window speed estimates ``(t_centre [s], v [m/s], weight)``.

    In each window the lag of every sleeper behind the reference one is
    found by cross-correlation (sub-sample parabola), and the speed is the
    slope of ``|x_k - x_ref|`` against lag through the origin.  Windows whose
    signal level is below ``min_level`` of the passage's peak carry no
    weight (no axle near the instrumented sleepers).
    """
    dt = float(np.median(np.diff(t)))
    n_w = max(8, int(round(window_s / dt)))
    hop = max(1, int(round(hop_s / dt)))
    dx = direction * (x - x[k_ref])
    span = np.max(np.abs(dx))
    max_lag = 1.5 * span / max(v_guess, 1.0) + 5 * dt
    level = np.nanmax(np.abs(np.nanmean(W, axis=1)))
    out = []
    for i0 in range(0, t.size - n_w, hop):
        seg = W[i0:i0 + n_w]
        ref = seg[:, k_ref]
        lvl = np.nanmax(np.abs(ref)) if np.isfinite(ref).any() else 0.0
        if not np.isfinite(lvl) or lvl < min_level * level:
            continue
        lags, xs = [], []
        m = int(np.ceil(max_lag / dt))
        j0, j1 = i0 - m, i0 + n_w + m
        if j0 < 0 or j1 > t.size:
            continue
        for k in range(W.shape[1]):
            if k == k_ref or abs(dx[k]) < 1e-9 or not np.isfinite(W[j0:j1, k]).all():
                continue
            lags.append(_window_lag(ref, W[j0:j1, k], m) * dt)
            xs.append(dx[k])
        if len(lags) < 2:
            continue
        lags, xs = np.asarray(lags), np.asarray(xs)
        if np.sum(lags * xs) <= 0:
            continue
        slope = np.sum(lags * xs) / np.sum(xs * xs)  # lag = dx / v
        res = lags - slope * xs
        out.append((t[i0 + n_w // 2], 1.0 / slope, lvl / level / (1e-4 + np.sqrt(np.mean(res ** 2)))))
    if not out:
        return np.empty(0), np.empty(0), np.empty(0)
    a = np.asarray(out)
    return a[:, 0], a[:, 1], a[:, 2]


def fit_speed_profile(tc, v, wgt, t_first, *, degree=1, clip=3.0):
    """Robust weighted polynomial ``v(t)`` (degree 1: constant acceleration) -> :class:`Kinematics`
    with ``X(t_first) = 0``."""
    t_mid = float(np.average(tc, weights=wgt)) if tc.size else t_first
    keep = np.ones(tc.size, bool)
    deg = min(degree, max(0, tc.size - 2))
    coef = np.array([np.median(v) if v.size else np.nan])
    for _ in range(4):
        if keep.sum() <= deg:
            break
        coef = np.polynomial.polynomial.polyfit(tc[keep] - t_mid, v[keep], deg, w=np.sqrt(wgt[keep]))
        r = v - np.polynomial.polynomial.polyval(tc - t_mid, coef)
        s = 1.4826 * np.median(np.abs(r[keep])) + 1e-6 * np.median(v)
        new = np.abs(r) < clip * s
        if np.array_equal(new, keep):
            break
        keep = new
    c = np.concatenate([[0.0], np.polynomial.polynomial.polyint(coef)[1:]])
    kin = Kinematics(tuple(c), t_mid)
    x0 = float(kin.x(t_first))
    return Kinematics((c[0] - x0, *c[1:]), t_mid)


def fit_kinematics_to_axles(t_axle, s_axle, *, max_degree=2, t_mid=None):
    """``X(t)`` through the axle passing times at the reference sleeper.

    ``X(t_j) = s_j`` (eq. 1 at the reference sleeper) is linear in the
    coefficients; the degree (1: constant speed, 2: constant acceleration,
    3: a changing one) is the lowest one beyond which the fit does not
    improve by more than a chance amount (F-test at 1 %).
    """
    from scipy import stats

    t_axle, s_axle = np.asarray(t_axle, float), np.asarray(s_axle, float)
    t_mid = float(np.mean(t_axle)) if t_mid is None else t_mid
    best = None
    for deg in range(1, max_degree + 1):
        if t_axle.size <= deg + 1:
            break
        c = np.polynomial.polynomial.polyfit(t_axle - t_mid, s_axle, deg)
        rss = float(np.sum((np.polynomial.polynomial.polyval(t_axle - t_mid, c) - s_axle) ** 2))
        if best is not None:
            dof = t_axle.size - deg - 1
            F = (best[1] - rss) / max(rss / max(dof, 1), 1e-30)
            if F < stats.f.ppf(0.99, 1, max(dof, 1)):
                break
        best = (c, rss)
    c = best[0] if best is not None else np.polynomial.polynomial.polyfit(t_axle - t_mid, s_axle, 1)
    return Kinematics(tuple(float(v) for v in c), t_mid)


# --------------------------------------------------------------------------- signature


def signature(t, W, dx, kin: Kinematics, h_m=0.05, weights=None):
    """The train's signature ``f(xi)`` on a grid of ``h_m`` [m] (eq. 2).

    ``W`` (n_t, n_sensors) sensor signals on time base ``t`` (NaN missing),
    ``dx`` (n_sensors,) the along-travel offsets ``d (x_k - x_ref)`` [m].
    Returns ``(xi [m], f, count)``: the block mean over sensors and samples
    that fall into each cell of the grid.
    """
    X = kin.x(t)
    xi = X[:, None] - np.asarray(dx)[None, :]
    lo, hi = np.nanmin(xi), np.nanmax(xi)
    n = int(np.floor((hi - lo) / h_m)) + 1
    idx = np.floor((xi - lo) / h_m).astype(np.int64)
    w = np.ones(W.shape[1]) if weights is None else np.asarray(weights, float)
    good = np.isfinite(W)
    ww = np.broadcast_to(w, W.shape)[good]
    s = np.bincount(idx[good], weights=W[good] * ww, minlength=n)
    c = np.bincount(idx[good], weights=ww, minlength=n)
    f = np.where(c > 0, s / np.maximum(c, 1e-12), np.nan)
    grid = lo + (np.arange(n) + 0.5) * h_m
    if np.isnan(f).any() and np.isfinite(f).sum() > 2:
        ok = np.isfinite(f)
        f = np.interp(grid, grid[ok], f[ok])
    return grid, f, c


# --------------------------------------------------------------------------- deconvolution


def winkler_line(xi, beta):
    """Winkler (Zimmermann) influence line ``exp(-beta|xi|)(cos beta|xi| + sin beta|xi|)``, peak 1."""
    z = beta * np.abs(xi)
    return np.exp(-z) * (np.cos(z) + np.sin(z))


def _kernel(beta, h_m, half_m=None):
    half = half_m if half_m is not None else 2.5 * np.pi / beta
    n = int(np.ceil(half / h_m))
    return winkler_line(np.arange(-n, n + 1) * h_m, beta), n


def deconvolve(f, g, n_half, *, lam, n_iter=400):
    """Non-negative sparse ``a`` with ``g * a ~ f``: FISTA on
    ``1/2 ||g * a - f||^2 + lam sum(a)``, ``a >= 0`` (FFT convolution, 'same' alignment).
    Returns ``(a, residual)``."""
    n = f.size
    nfft = 1 << int(np.ceil(np.log2(n + g.size)))
    G = np.fft.rfft(g, nfft)
    Gc = np.conj(G)

    def conv(a):
        return np.fft.irfft(np.fft.rfft(a, nfft) * G, nfft)[n_half:n_half + n]

    def corr(r):
        # adjoint of conv: correlate with g (g is symmetric, so the same filter shifted)
        full = np.zeros(nfft)
        full[n_half:n_half + n] = r
        return np.fft.irfft(np.fft.rfft(full, nfft) * Gc, nfft)[:n]

    L = float(np.max(np.abs(G)) ** 2) * 1.01
    a = np.zeros(n)
    y = a.copy()
    tk = 1.0
    for _ in range(n_iter):
        grad = corr(conv(y) - f)
        a_new = np.maximum(y - (grad + lam) / L, 0.0)
        t_new = 0.5 * (1 + np.sqrt(1 + 4 * tk * tk))
        y = a_new + (tk - 1) / t_new * (a_new - a)
        a, tk = a_new, t_new
    return a, f - conv(a)


@dataclass
class AxleCandidates:
    """Axles found in a signature: position ``xi_m`` [m] on the signature grid
    (increasing), size ``amp`` (signature units per axle), the influence line's
    ``beta`` [1/m] and the relative misfit of the deconvolution."""

    xi_m: np.ndarray
    amp: np.ndarray
    beta: float
    misfit: float


def _clusters(a, grid, h_m, min_spacing_m):
    """Axles of an impulse density ``a``: one per maximum of ``a`` smoothed over a third of the
    closest spacing (maxima at least half that spacing apart), bounded by the minima between
    maxima and by the runs where ``a`` is non-zero.  Returns ``(positions [m], sizes)``."""
    from scipy.signal import find_peaks

    w = max(1, int(round(min_spacing_m / 3.0 / h_m)))
    a_s = np.convolve(a, np.ones(w) / w, mode="same")
    if not np.any(a_s > 0):
        return np.empty(0), np.empty(0)
    pk, _ = find_peaks(np.concatenate([[0.0], a_s, [0.0]]), distance=max(1, int(0.5 * min_spacing_m / h_m)),
                       height=1e-3 * a_s.max())
    pk = pk - 1
    if pk.size == 0:
        return np.empty(0), np.empty(0)
    bounds = [0] + [p + int(np.argmin(a_s[p:q + 1])) for p, q in zip(pk[:-1], pk[1:])] + [a.size]
    xs, amps = [], []
    for b0, b1 in zip(bounds[:-1], bounds[1:]):
        m = a[b0:b1]
        if m.sum() <= 0:
            continue
        xs.append(float(np.sum(grid[b0:b1] * m) / m.sum()))
        amps.append(float(m.sum()))
    return np.asarray(xs), np.asarray(amps)


def detect_axles(grid, f, noise, *, h_m, min_spacing_m=1.2, betas=None, beta=None, rel_floor=0.06):
    """Axles in the signature ``f(grid)`` (see the module docstring, step 3).

    ``noise`` is the standard deviation of ``f`` where no axle is near;
    ``min_spacing_m`` the closest axle spacing of any vehicle in the
    manifest.  The influence line's ``beta`` is given, or chosen among
    ``betas`` by the Bayesian information criterion of the deconvolution
    (``N log(RSS/N) + 2 n_axles log N``): a too narrow line explains one
    axle by several impulses and pays for each of them, a too wide one
    leaves a misfit.  A cluster is an axle when its size is at least
    ``rel_floor`` of the largest axle's and stands above the noise.
    """
    peak = float(np.nanmax(f))
    lam = 1e-3 * peak
    N = f.size

    def run(b, n_iter):
        g, nh = _kernel(b, h_m)
        a, r = deconvolve(f, g, nh, lam=lam * np.sum(g), n_iter=n_iter)
        xs, amps = _clusters(a, grid, h_m, min_spacing_m)
        if amps.size:
            keep = (amps >= rel_floor * amps.max()) & (amps > 6.0 * noise)
            xs, amps = xs[keep], amps[keep]
        return xs, amps, r

    if beta is None:
        betas = np.geomspace(0.6, 3.5, 12) if betas is None else betas
        best = None
        for b in betas:  # a short search for the influence line, then one full deconvolution
            xs, amps, r = run(b, 400)
            bic = N * np.log(max(float(np.mean(r ** 2)), 1e-300)) + 2.0 * xs.size * np.log(N)
            if best is None or bic < best[0]:
                best = (bic, b)
        beta = best[1]
    xs, amps, r = run(beta, 500)
    misfit = float(np.sqrt(np.mean(r ** 2)) / max(peak, 1e-30))
    return AxleCandidates(xs, amps, float(beta), misfit)
