"""The dynamic wheel load: what each wheel carries beyond its static load, sample by sample.

A wheel does not press on the rail with a constant force.  The track's
vertical irregularity (fixed in space: every axle repeats it at the same
place) and the wheel's own out-of-roundness and the vehicle's bounce
(travelling with the wheel) add a force that changes faster than the
influence line of a sleeper: at 45 km/h a wavelength of 0.3 m is 42 Hz.
The quasi-static track answers it at once (its first resonance, a sleeper
on the ballast, lies near 100 Hz), so every wheel ``w`` of axle ``j`` adds

    dy_c(t) = b_j(t) Y_jc(t) + e_j(t) U_jc(t)                      [m]

to transducer ``c``, with ``Y_jc`` the response of the fitted model to the
axle's static load ``Q_j`` (influence line through the pad, the same
columns as :func:`loadshare.loop.baseline.refine_loads`,
:meth:`LoopModel.axle_columns`), ``U_jc`` the roll
response to an antisymmetric load of ``Q_j`` (left minus right), and the
dimensionless fluctuations

    b_j(t) = (dQ_L + dQ_R) / Q_j,    e_j(t) = (dQ_L - dQ_R) / Q_j.

At every sample the axles on the instrumented stretch are few and the
transducers many (three per sleeper), so ``b`` and ``e`` are estimated
sample by sample, by ridge regression: the fluctuation is a zero-mean
random process with standard deviation ``sigma`` (relative to the static
load), so with the noise floor ``s_n`` [m]

    (b, e)_t = argmin |r_t - X_t beta|^2 + (s_n / sigma)^2 |beta|^2.

``sigma`` is chosen by leave-one-channel-out cross-validation at every
sample (exact for ridge: ``e_i / (1 - H_ii)``), so the quoted held-out
RMSE is the error of predicting a transducer that did not take part in the
estimate: an honest measure, where the in-sample RMSE of so many
parameters would flatter.  Two further checks need nothing of the fit:

* the share of the estimated fluctuation that every axle repeats at the
  same place: the variance of the mean of ``b`` over all axles at each
  place along the track (bins of ``bin_m``, less what the visits' own
  scatter puts into a mean) against that of ``b``.  A roughness fixed in
  space drives each vehicle's unsprung mass its own way (a locomotive
  harder than a wagon, each at its speed), so this is a lower bound of what
  the track's irregularity causes, not a split of the causes;
* the rail-seat load cells: the fluctuation predicts how the measured
  reaction at a loaded sleeper departs from the static model (a load cell
  is no input of the estimate).

The transducers' zero levels were profiled by the static model, without
the fluctuation; what every wheel of the campaign carries alike (the
trains' common lean to one rail, below what the loop accepts as a
``lateral_imbalance`` of the track) went into them, and shows as a step
where no wheel is.  So they are profiled again with the fluctuation in
place, ``z_c <- z_c + mean_t(r_c - X_c beta)`` (``zero_rounds`` times, each
transducer from its own record, so the held-out figure stays honest).

Impacts (a wheel flat) are a dynamic wheel load too; they are located by
:mod:`loadshare.loop.impacts`, and appear here as large ``b`` and ``e`` on
that wheel.  Units: metres and newtons; ``b``, ``e`` and ``sigma``
dimensionless.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: prior standard deviations of the relative fluctuation tried by the cross-validation
SIGMA_GRID = (0.003, 0.006, 0.01, 0.02, 0.04, 0.08, 0.16)
#: an axle takes part at a sample where its response reaches this share of the largest one
ACTIVE_SHARE = 0.02
#: at most this many axles per sample (the nearest to the instrumented stretch)
MAX_AXLES = 10


@dataclass
class PassageLoad:
    """The dynamic load of one passage: ``b`` and ``e`` (n_t, n_axles), NaN where
    an axle took no part, and the residual after it (in-sample and held out)."""

    name: str
    b: np.ndarray
    e: np.ndarray
    fitted: np.ndarray
    heldout: np.ndarray


@dataclass
class DynamicLoad:
    """Result of :func:`estimate` (see the module docstring)."""

    sigma: float
    noise_floor_m: float
    rmse_before_m: float
    rmse_fitted_m: float
    rmse_heldout_m: float
    #: in-sample RMSE expected of pure noise with this many effective parameters
    rmse_noise_only_m: float
    effective_parameters: float
    samples: int
    cv: list
    passages: list = field(default_factory=list)
    fixed_in_space_share: float = float("nan")

    def to_dict(self) -> dict:
        f = self.noise_floor_m
        return {
            "model": "per wheel and sample: dy_c = b_j(t) Y_jc + e_j(t) U_jc, ridge prior sd sigma of the "
                     "relative fluctuation, sigma by leave-one-channel-out cross-validation",
            "sigma_relative": self.sigma,
            "rms_b": _rms(np.concatenate([p.b.ravel() for p in self.passages])) if self.passages else None,
            "rms_e": _rms(np.concatenate([p.e.ravel() for p in self.passages])) if self.passages else None,
            "fixed_in_space_share": self.fixed_in_space_share,
            "noise_floor_mm": 1e3 * f,
            "rmse_before_mm": 1e3 * self.rmse_before_m,
            "rmse_fitted_mm": 1e3 * self.rmse_fitted_m,
            "rmse_heldout_channel_mm": 1e3 * self.rmse_heldout_m,
            "rmse_noise_only_mm": 1e3 * self.rmse_noise_only_m,
            "heldout_over_floor": self.rmse_heldout_m / f if f > 0 else None,
            "fitted_over_floor": self.rmse_fitted_m / f if f > 0 else None,
            "effective_parameters": self.effective_parameters,
            "samples": self.samples,
            "cross_validation": [{"sigma_relative": s, "rmse_heldout_mm": 1e3 * v} for s, v in self.cv],
        }


def _rms(v):
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v * v))) if v.size else float("nan")


def _design(Y, U, n_t):
    """Stack the axles' columns as (n_t, n_channels, 2 K) with the K axles of
    largest response at each sample (zeros where fewer take part), and their
    indices (n_t, K), -1 where none."""
    use = [j for j, y in enumerate(Y) if y is not None]
    if not use:
        return None, None
    ys = np.stack([Y[j] for j in use], axis=2)
    us = np.stack([U[j] if U[j] is not None else np.zeros_like(Y[j]) for j in use], axis=2)
    size = np.sqrt(np.sum(ys**2, axis=1))  # (n_t, n_use)
    kk = min(MAX_AXLES, len(use))
    order = np.argsort(-size, axis=1)[:, :kk]
    top = np.take_along_axis(size, order, axis=1)
    live = top > ACTIVE_SHARE * np.maximum(top[:, :1], 1e-300)
    live &= top > 0
    idx = np.where(live, np.asarray(use)[order], -1)
    rows = np.arange(n_t)[:, None]
    Xs = ys[rows, :, order].transpose(0, 2, 1) * live[:, None, :]
    Xa = us[rows, :, order].transpose(0, 2, 1) * live[:, None, :]
    return np.concatenate([Xs, Xa], axis=2), idx


def _shifted(t, r, shift):
    """``r[:, c]`` read at ``t - shift[c]`` (NaN outside the record and where
    ``r`` is NaN)."""
    out = r.copy()
    for c in np.nonzero(shift)[0]:
        ok = np.isfinite(r[:, c])
        v = np.interp(t - shift[c], t[ok], r[ok, c], left=np.nan, right=np.nan) if ok.sum() > 1 else r[:, c]
        out[:, c] = np.where(np.interp(t - shift[c], t, ok.astype(float)) > 0.999, v, np.nan)
    return out


def _ridge(X, r, mask, lam):
    """Per-sample ridge (batched): coefficients, fitted residual and the
    leave-one-row-out residual (rows are channels; masked rows are out)."""
    Xm = X * mask[:, :, None]
    rm = np.where(mask, r, 0.0)
    n_p = X.shape[2]
    A = np.einsum("tci,tcj->tij", Xm, Xm) + lam * np.eye(n_p)[None, :, :]
    # columns that are all zero at a sample get the prior alone
    Ainv = np.linalg.inv(A)
    beta = np.einsum("tij,tj->ti", Ainv, np.einsum("tci,tc->ti", Xm, rm))
    fit = rm - np.einsum("tci,ti->tc", Xm, beta)
    h = np.einsum("tci,tij,tcj->tc", Xm, Ainv, Xm)
    loo = fit / np.maximum(1.0 - h, 1e-6)
    dof = h.sum()
    return beta, np.where(mask, fit, np.nan), np.where(mask, loo, np.nan), float(dof)


def estimate(model, theta, effects, passages, residuals, noise_floor_m, *, sigmas=SIGMA_GRID, bin_m=0.1,
             zero_rounds=2, progress=None) -> DynamicLoad:
    """Dynamic wheel loads of every passage from the residuals of a fitted
    model (``residuals`` per passage, (n_t, n_channels) [m], zero levels and
    timing shifts applied), ``sigma`` by leave-one-channel-out
    cross-validation over ``sigmas``."""
    if not noise_floor_m > 0:
        raise ValueError("the dynamic wheel load needs a positive noise floor")
    designs = []
    influence = model.axle_influence(theta, effects)
    gain = model.channel_gain(theta, effects)
    shifts = []
    for p, r in zip(passages, residuals):
        Y, U = model.axle_columns(influence, p)
        X, idx = _design(Y, U, r.shape[0])
        if X is not None:
            X = X * gain[None, :, None]
        # a channel on a clock offset by delta_c shows the fluctuation of time
        # t at t + delta_c: every channel is brought onto the model's time
        # before the samples are solved one by one
        shift = model.channel_shift(theta, effects, p)
        designs.append((p, _shifted(p.t, r, -shift), X, idx))
        shifts.append(shift)
        if progress:
            progress()
    zero = np.zeros(designs[0][1].shape[1]) if designs else np.zeros(0)
    for _ in range(1 + int(zero_rounds)):
        cv = []
        for s in sigmas:
            ss = n = 0.0
            for p, r, X, idx in designs:
                if X is None:
                    continue
                mask = np.isfinite(r)
                _, _, loo, _ = _ridge(X, r - zero, mask, (noise_floor_m / s) ** 2)
                ss += float(np.nansum(loo**2))
                n += int(mask.sum())
            cv.append((float(s), float(np.sqrt(ss / n)) if n else float("nan")))
        best = min(cv, key=lambda c: c[1] if np.isfinite(c[1]) else np.inf)[0]
        lam = (noise_floor_m / best) ** 2
        # the zero levels were profiled on a model without the dynamic load:
        # what every wheel carries alike (a train's common lean to one rail)
        # went into them and shows where no wheel is; profiled again with the
        # fluctuation in place, from the transducer's own record
        tot, cnt = np.zeros_like(zero), np.zeros_like(zero)
        for p, r, X, idx in designs:
            mask = np.isfinite(r)
            fit = r - zero if X is None else _ridge(X, r - zero, mask, lam)[1]
            tot += np.nansum(fit, axis=0)
            cnt += mask.sum(axis=0)
        zero = zero + tot / np.maximum(cnt, 1)
    before = [r[np.isfinite(r)] for _, r, _, _ in designs]
    designs = [(p, r - zero, X, idx) for p, r, X, idx in designs]
    out, fitted, held, dof, n_s = [], [], [], 0.0, 0
    xb, vb = [], []
    for (p, r, X, idx), shift in zip(designs, shifts):
        n_t, n_a = r.shape[0], p.load_N.size
        b = np.full((n_t, n_a), np.nan)
        e = np.full((n_t, n_a), np.nan)
        if X is None:
            fitted.append(r[np.isfinite(r)])
            held.append(r[np.isfinite(r)])
            out.append(PassageLoad(p.name, b, e, r.copy(), r.copy()))
            continue
        mask = np.isfinite(r)
        beta, fit, loo, d = _ridge(X, r, mask, lam)
        dof += d
        n_s += int(mask.sum())
        kk = idx.shape[1]
        rows, cols = np.nonzero(idx >= 0)
        b[rows, idx[rows, cols]] = beta[rows, cols]
        e[rows, idx[rows, cols]] = beta[rows, kk + cols]
        fitted.append(fit[mask])
        held.append(loo[mask])
        out.append(PassageLoad(p.name, b, e, _shifted(p.t, fit, shift), _shifted(p.t, loo, shift)))
        # where each axle was at the samples it took part in
        xa = p.x_axle[rows, idx[rows, cols]]
        xb.append(xa)
        vb.append(beta[rows, cols])
    share = float("nan")
    if xb:
        x = np.concatenate(xb)
        v = np.concatenate(vb)
        if v.size > 10 and np.var(v) > 0:
            key = np.floor((x - x.min()) / bin_m).astype(np.int64)
            cnt = np.bincount(key)
            mean = np.bincount(key, v) / np.maximum(cnt, 1)
            # the place's mean over few visits holds their noise too: use
            # bins that enough axles passed, and take the share as the
            # variance of the means beyond what independent visits would give
            good = cnt[key] >= 8
            if good.sum() > 10:
                vv = v[good]
                mm = mean[key[good]]
                within = np.mean((vv - mm) ** 2)
                n_per = cnt[key[good]]
                excess = np.mean(mm**2) - np.mean(within / np.maximum(n_per - 1, 1))
                share = float(np.clip(excess / np.mean(vv**2), 0.0, 1.0))
    n_all = max(n_s, 1)
    return DynamicLoad(
        sigma=float(best), noise_floor_m=float(noise_floor_m),
        rmse_before_m=_rms(np.concatenate(before)), rmse_fitted_m=_rms(np.concatenate(fitted)),
        rmse_heldout_m=_rms(np.concatenate(held)),
        rmse_noise_only_m=float(noise_floor_m * np.sqrt(max(1.0 - dof / n_all, 0.0))),
        effective_parameters=float(dof), samples=int(n_s), cv=cv, passages=out, fixed_in_space_share=share)


def rail_seat_check(model, predictions, residuals, dyn: DynamicLoad, loaded_share=0.1) -> list:
    """How much of the rail-seat load cells' departure from the static model
    the estimated dynamic wheel load predicts (the load cells are no input
    of the estimate).

    Per load channel at Sleeper k the displacement transducer of k on the
    same rail seat (else the centre one) gives the static model ``m`` and the
    dynamic increment ``d`` that the estimate adds there.  With the load's
    delay ``s``, zero ``a`` and scale ``b`` fitted to ``q ~ a + b m(t - s)``
    (:func:`loadshare.loop.clocks.load_delay`), the load cell's residual is
    ``e0 = q - a - b m(t - s)`` and with the dynamic load ``e1 = e0 - b d(t -
    s)``, where the sleeper is loaded (``|m|`` above ``loaded_share`` of its
    peak); returns per channel the RMS of both [kN] and the share of ``e0``'s
    variance explained, ``1 - var(e1) / var(e0)``."""
    from loadshare.loop.clocks import load_delay

    data = model.data
    if not data.clock_channels or not dyn.passages:
        return []
    out = []
    for ci, (name, label, _) in enumerate(data.clock_channels):
        side = data.clock_sides[ci] if ci < len(data.clock_sides) else "C"
        at = [i for i, c in enumerate(data.channels) if c.sleeper == label]
        if not at:
            continue
        pick = [i for i in at if data.channels[i].side == side] or [i for i in at if data.channels[i].side == "C"] or at
        c = pick[0]
        e0s, e1s = [], []
        for p, m, r, pl in zip(data.passages, predictions, residuals, dyn.passages):
            if p.clock_y is None:
                continue
            q = p.clock_y[:, ci]
            fit = load_delay(p.t, q, m[:, c])
            if fit is None:
                continue
            s, b, _ = fit
            ms = np.interp(p.t - s, p.t, m[:, c])
            d = np.where(np.isfinite(pl.fitted[:, c]), r[:, c] - pl.fitted[:, c], 0.0)
            ds = np.interp(p.t - s, p.t, d)
            ok = np.isfinite(q) & (np.abs(ms) > loaded_share * np.nanmax(np.abs(ms)))
            if ok.sum() < 20:
                continue
            a = float(np.mean(q[ok] - b * ms[ok]))
            e0 = q[ok] - a - b * ms[ok]
            e0s.append(e0)
            e1s.append(e0 - b * ds[ok])
        if not e0s:
            continue
        e0 = np.concatenate(e0s)
        e1 = np.concatenate(e1s)
        v0, v1 = float(np.var(e0)), float(np.var(e1))
        out.append({"channel": name, "sleeper": label, "side": side, "displacement_channel": data.channels[c].name,
                    "rms_static_residual_kN": 1e-3 * float(np.sqrt(np.mean(e0**2))),
                    "rms_with_dynamic_load_kN": 1e-3 * float(np.sqrt(np.mean(e1**2))),
                    "explained_share": 1.0 - v1 / v0 if v0 > 0 else float("nan"),
                    "samples": int(e0.size)})
    return out
