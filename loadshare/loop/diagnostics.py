"""Residual diagnostics: where the misfit lives, when, and what it looks like.

The residual ``r = measured - model`` is kept per passage as an array
(samples x channels, metres).  Diagnostics (all displacement results in mm):

where   RMSE per channel, per sleeper, per passage, per log file.
when    drift: the quiet-part zero level of each channel against time
        (slope in mm/h); the residual locked to the nearest axle (mean
        residual against the signed distance of that axle past the
        channel's sleeper, before/at/after it); residual energy of loaded
        against light axles; residual energy per axle of the train (a
        defective wheel shows on one axle of every passage).
how     lag: the time shift that best explains the residual,
        ``delta_c = -<r, m'> / <m', m'>`` (``m'`` the model's time derivative);
        gain-like proportionality ``beta_c = <r, m> / <m, m>``; L/R asymmetry
        (mean ``beta`` of left minus right transducers); spectral lines of the
        residual (periodogram peaks standing above the median level); periodicity
        in distance travelled (the same in cycles per metre); whiteness
        (Ljung-Box on the residual, lags 1..20, after thinning by the
        correlation length).

The noise floor is the standard deviation of the measured signal on the
quiet parts of the logs (no axle within ``quiet_m`` of any instrumented
sleeper), after the mean of each quiet stretch is removed.
"""
from __future__ import annotations

import numpy as np
from scipy import stats

MM = 1e3


def quiet_mask(data, passage, quiet_m=8.0) -> np.ndarray:
    """Samples with no axle within ``quiet_m`` [m] of any instrumented sleeper."""
    x = passage.x_axle
    lo, hi = data.sleeper_x_m.min() - quiet_m, data.sleeper_x_m.max() + quiet_m
    near = (x > lo) & (x < hi)
    return ~near.any(axis=1)


def noise_floor(data, quiet_m=8.0) -> float:
    """Noise floor [m]: pooled quiet-part standard deviation of every channel."""
    ss = n = 0.0
    for p in data.passages:
        q = quiet_mask(data, p, quiet_m)
        # contiguous quiet stretches: before and after the train
        idx = np.nonzero(q)[0]
        if idx.size < 4:
            continue
        cuts = np.nonzero(np.diff(idx) > 1)[0] + 1
        for seg in np.split(idx, cuts):
            if seg.size < 4:
                continue
            y = p.y[seg]
            y = y - np.nanmean(y, axis=0)[None, :]
            ok = np.isfinite(y)
            ss += float(np.sum(y[ok] ** 2))
            n += ok.sum() - y.shape[1]
    return float(np.sqrt(ss / n)) if n > 0 else float("nan")


def _rms(v):
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v * v))) if v.size else float("nan")


def nearest_axle(data, passage, channel_x):
    """Index and signed distance [m] (``d (x_axle - x_sensor)``, positive once the
    axle is past) of the axle nearest to ``channel_x`` at every sample."""
    dx = passage.x_axle - channel_x
    j = np.argmin(np.abs(dx), axis=1)
    return j, passage.direction * dx[np.arange(dx.shape[0]), j]


def ljung_box(r, lags=20):
    """Ljung-Box statistic and p-value of one series."""
    x = r[np.isfinite(r)]
    n = x.size
    if n < 3 * lags:
        return float("nan"), float("nan")
    x = x - x.mean()
    v = x @ x
    if v <= 0:
        return 0.0, 1.0
    ac = np.array([x[:-k] @ x[k:] / v for k in range(1, lags + 1)])
    q = n * (n + 2) * np.sum(ac**2 / (n - np.arange(1, lags + 1)))
    return float(q), float(stats.chi2.sf(q, lags))


def spectral_lines(series, fs, n_lines=3, ratio=20.0):
    """Frequencies [Hz] of the strongest spectral peaks standing ``ratio`` times
    above the median level, with that ratio; ``series`` a list of 1-D arrays on
    one rate ``fs`` [Hz].

    The spectrum is Welch's (Hann windows of up to 1024 samples, half
    overlapping), summed over the series with each weighted by its number of
    segments, so a long series counts as much as the windows it holds.  The
    two lowest bins (the mean and the window's own width) are left out, and
    peaks closer than three bins give way to the stronger one.
    """
    from scipy.signal import find_peaks, welch

    segs = [s[np.isfinite(s)] for s in series]
    segs = [s - s.mean() for s in segs if s.size >= 64]
    if not segs:
        return []
    n = min(1024, min(s.size for s in segs))
    step = n - n // 2
    acc = 0.0
    for s in segs:
        freq, p = welch(s, fs=fs, window="hann", nperseg=n, noverlap=n // 2, detrend="constant")
        acc = acc + p * (1 + (s.size - n) // step)
    acc, freq = acc[2:], freq[2:]
    med = np.median(acc)
    peaks, _ = find_peaks(acc, height=ratio * med, distance=3)
    strongest = peaks[np.argsort(acc[peaks])[::-1][:n_lines]]
    return [(float(freq[i]), float(acc[i] / med)) for i in strongest]


def diagnose(data, model_Y, R, tau=1.0) -> dict:
    """All diagnostics of residuals ``R`` for predictions ``model_Y`` (lists per passage)."""
    chans = data.channels
    nc = len(chans)
    out = {}
    allr = np.concatenate([r for r in R]) if R else np.empty((0, nc))
    out["rmse_mm"] = _rms(allr.ravel()) * MM
    out["per_channel_rmse_mm"] = {c.name: _rms(allr[:, i]) * MM for i, c in enumerate(chans)}
    per_s = {}
    for lab in data.sleeper_labels:
        cols = [i for i, c in enumerate(chans) if c.sleeper == lab]
        per_s[lab] = _rms(allr[:, cols].ravel()) * MM
    out["per_sleeper_rmse_mm"] = per_s
    out["per_passage_rmse_mm"] = {p.name: _rms(r.ravel()) * MM for p, r in zip(data.passages, R)}
    files = {}
    for p, r in zip(data.passages, R):
        for i, f in enumerate(p.files):
            files.setdefault(f or "(one file)", []).append(r[:, i])
    out["per_file_rmse_mm"] = {f: _rms(np.concatenate(v)) * MM for f, v in files.items()}

    # how: lag, gain-like, L/R
    lag, beta = {}, {}
    for i, c in enumerate(chans):
        num_l = den_l = num_b = den_b = 0.0
        for p, m, r in zip(data.passages, model_Y, R):
            mi = m[:, i]
            dm = np.gradient(mi, p.t)
            ri = r[:, i]
            ok = np.isfinite(ri)
            num_l += float(ri[ok] @ dm[ok])
            den_l += float(dm[ok] @ dm[ok])
            mc = mi[ok] - mi[ok].mean()
            num_b += float((ri[ok] - ri[ok].mean()) @ mc)
            den_b += float(mc @ mc)
        lag[c.name] = -num_l / den_l * 1e3 if den_l > 0 else float("nan")
        beta[c.name] = num_b / den_b if den_b > 0 else float("nan")
    out["lag_ms"] = lag
    out["gain_like"] = beta
    left = [beta[c.name] for c in chans if c.side == "L"]
    right = [beta[c.name] for c in chans if c.side == "R"]
    out["lr_asymmetry"] = float(np.nanmean(left) - np.nanmean(right)) if left and right else float("nan")

    # when: drift of quiet zero levels, axle-locked residual, loaded vs light, per axle
    drift = {}
    for i, c in enumerate(chans):
        tt, zz = [], []
        for p, r in zip(data.passages, R):
            q = quiet_mask(data, p)
            v = r[q, i]
            if np.isfinite(v).sum() > 3:
                tt.append(np.mean(p.t[q]))
                zz.append(np.nanmean(v))
        drift[c.name] = float(np.polyfit(tt, zz, 1)[0] * MM * 3600) if len(tt) >= 3 else float("nan")
    out["drift_mm_per_h"] = drift
    edges = np.linspace(-3.0, 3.0, 61)
    prof_s = np.zeros(edges.size - 1)
    prof_n = np.zeros(edges.size - 1)
    heavy, light = [], []
    slot = {}
    for p, r in zip(data.passages, R):
        qmax = np.max(p.load_N) if p.load_N.size else 1.0
        for i, c in enumerate(chans):
            j, d = nearest_axle(data, p, c.x_m)
            ri = r[:, i]
            ok = np.isfinite(ri) & (np.abs(d) < 3.0)
            b = np.clip(np.digitize(d[ok], edges) - 1, 0, edges.size - 2)
            np.add.at(prof_s, b, ri[ok])
            np.add.at(prof_n, b, 1)
            near = ok & (np.abs(d) < 0.9)
            load = p.load_N[j[near]]
            heavy.append(ri[near][load >= 0.6 * qmax])
            light.append(ri[near][load < 0.6 * qmax])
            key_v = p.axle_vehicle[j[near]]
            key_a = p.axle_in_vehicle[j[near]]
            for kv, ka, val in zip(key_v, key_a, ri[near]):
                s = slot.setdefault((int(kv), int(ka)), [0.0, 0])
                s[0] += val * val
                s[1] += 1
    with np.errstate(invalid="ignore"):
        out["axle_locked"] = {"distance_m": list(0.5 * (edges[1:] + edges[:-1])),
                              "mean_residual_mm": list(np.where(prof_n > 0, prof_s / np.maximum(prof_n, 1), np.nan) * MM)}
    out["loaded_rmse_mm"] = _rms(np.concatenate(heavy)) * MM if heavy else float("nan")
    out["light_rmse_mm"] = _rms(np.concatenate(light)) * MM if light else float("nan")
    out["per_axle_rmse_mm"] = {f"{kv}:{ka}": float(np.sqrt(s / max(n, 1))) * MM for (kv, ka), (s, n) in sorted(slot.items())}

    # spectra in time and in distance; whiteness
    fs = data.rate_hz
    out["spectral_lines_hz"] = spectral_lines([r[:, i] for r in R for i in range(nc)], fs)
    dist = []
    for p, r in zip(data.passages, R):
        dist += [r[:, i] for i in range(nc)]
    dx = np.median([p.speed_mps for p in data.passages]) / fs if data.passages else 1.0
    out["distance_lines_per_m"] = [(f * 1.0, a) for f, a in spectral_lines(dist, 1.0 / dx)]
    step = max(int(round(tau)), 1)
    qs, ps = [], []
    for r in R:
        for i in range(nc):
            q, pv = ljung_box(r[::step, i])
            if np.isfinite(pv):
                qs.append(q)
                ps.append(pv)
    out["ljung_box_median_p"] = float(np.median(ps)) if ps else float("nan")
    out["ljung_box_fraction_rejected"] = float(np.mean(np.asarray(ps) < 0.01)) if ps else float("nan")
    out["correlation_length_samples"] = float(tau)
    return out
