"""Train passages, direction, speed profile, consist and axle times, found from the logs.

Method
------
1. **Activity.**  Every sleeper displacement signal (rail-seat mean, see
   :mod:`loadshare.passages.sleepers`) is averaged over blocks of ``block_s``; a
   block is active when its departure from a running median (the quiet
   baseline) stands ``k_noise`` standard deviations of the block-to-block
   noise above it, the noise measured on the quietest blocks (a train may
   fill most of a triggered log) (:func:`find_active_windows`).  Active
   runs closer than ``min_gap_s`` are one passage.  With a crew
   ``passages.csv`` its windows and consists are used and checked.
2. **Direction** from the sign of the inter-sleeper lags, ``tau_k = d (x_k
   - x_ref) / v``.
3. **Axles first** (:mod:`loadshare.passages.axles`): a speed profile from windowed
   lags, the train's signature along the track from every sensor, and a
   sparse non-negative deconvolution of it by the Winkler influence line:
   one impulse per axle, empty-wagon axles included, with no consist in
   mind.
4. **Vehicles** (:mod:`loadshare.passages.consist_alignment`): a Viterbi alignment
   of the axle spacings to any sequence of the manifest's vehicle types.
   A passage the vehicles cannot explain (an axle missed or left over, an
   axle far from where the vehicles put it) is ``status = "unexplained"``,
   warned about and left out of the ratios.
5. **Kinematics.**  ``X(t)``, the distance of the first axle past the
   reference sleeper, is a polynomial in time (degree by F-test: constant
   speed, constant or changing acceleration) fitted through the axles'
   passing times, then refined together with the axle amplitudes on every
   sensor by the template ``w_k(t) = b_k sum_j A_j g(X(t) - s_j - d (x_k -
   x_ref))`` (variable projection).  Zero levels come from samples with no
   axle within ``quiet_margin_m`` of any instrumented sleeper.
6. **Axle times and loads.**  Axle ``j`` is above sleeper ``k`` when
   ``X(t_jk) = s_j + d (x_k - x_ref)``; its speed is ``X'(t)`` there.
   ``A_j`` is proportional to the axle load, scaled so that the first
   vehicle's axles carry their nominal load (locomotives run loaded), which
   tells empty wagons from loaded ones.

Units: seconds, metres, m/s, m/s^2, newtons.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import optimize

import data_schema

from loadshare.passages.axles import (Kinematics, _xcorr_lag, detect_axles, fit_kinematics_to_axles, fit_speed_profile,
                    signature, windowed_lags)
from loadshare.ingest.consist import AxleLayout, Vehicle, axle_layout, parse_consist
from loadshare.passages.consist_alignment import align, consist_text
from loadshare.errors import DataQualityWarning, InputError
from loadshare.passages.sleepers import SleeperChannels, sleeper_channels, sleeper_displacement, window


@dataclass
class Passage:
    """One train passage as found in the data (SI units)."""

    passage: str
    t_start_s: float
    t_end_s: float
    direction: int
    speed_mps: float
    consist: str
    layout: AxleLayout
    sleepers: list  # labels, in the order of axle_time_s columns
    sleeper_x_m: np.ndarray
    axle_time_s: np.ndarray  # (n_axles, n_sleepers)
    axle_load_N: np.ndarray  # estimated from amplitudes
    speed_kmh_crew: float = float("nan")
    source: str = "data"
    lag_speed_mps: float = float("nan")
    notes: list = field(default_factory=list)
    axle_speed_mps: np.ndarray | None = None  # each axle's speed as it passes the instrumented zone
    accel_mps2: float = 0.0
    status: str = "ok"  # "unexplained": the manifest's vehicles do not explain the axles seen
    match_quality: float = float("nan")
    match: dict = field(default_factory=dict)
    beta_per_m: float = float("nan")  # Winkler influence line fitted to the passage

    def axle_times_at(self, x_m: float) -> np.ndarray:
        """Time each axle is above the point ``x_m`` [s]: interpolated between the instrumented
        sleepers' axle times, extrapolated at each axle's own speed beyond them."""
        x = np.asarray(self.sleeper_x_m, float)
        order = np.argsort(x)
        xs, T = x[order], np.asarray(self.axle_time_s, float)[:, order]
        v = self.axle_speeds()
        out = np.empty(T.shape[0])
        for j in range(T.shape[0]):
            if x_m < xs[0]:
                out[j] = T[j, 0] + self.direction * (x_m - xs[0]) / v[j]
            elif x_m > xs[-1]:
                out[j] = T[j, -1] + self.direction * (x_m - xs[-1]) / v[j]
            else:
                out[j] = np.interp(x_m, xs, T[j])
        return out

    def axle_xi(self, t, times_at_point) -> np.ndarray:
        """Axle positions relative to a point along ``x`` [m], (n_t, n_axles):
        ``d v_j (t - t_j)`` with ``t_j`` the time axle ``j`` is above the point (``axle_time_s[:, k]``
        or :meth:`axle_times_at`) and ``v_j`` its own speed there (trains accelerate and brake)."""
        v = self.axle_speeds()
        return self.direction * v[None, :] * (np.asarray(t, float)[:, None]
                                              - np.asarray(times_at_point, float)[None, :])

    def axle_speeds(self) -> np.ndarray:
        """Speed of each axle over the instrumented sleepers [m/s] (the passage speed when unknown)."""
        if self.axle_speed_mps is not None and np.size(self.axle_speed_mps) == self.layout.n_axles:
            return np.asarray(self.axle_speed_mps, float)
        return np.full(self.layout.n_axles, float(self.speed_mps))

    @property
    def speed_kmh(self) -> float:
        return self.speed_mps * 3.6


# --------------------------------------------------------------------------- activity


def _block_mean(t, w, block_s, t_lo):
    """Mean of ``w`` per block of ``block_s`` seconds on the grid starting at ``t_lo``; NaN-aware."""
    idx = np.floor((t - t_lo) / block_s).astype(np.int64)
    good = np.isfinite(w)
    n = int(idx.max()) + 1 if idx.size else 0
    s = np.bincount(idx[good], weights=w[good], minlength=n)
    c = np.bincount(idx[good], minlength=n)
    with np.errstate(invalid="ignore"):
        return idx, np.where(c > 0, s / np.maximum(c, 1), np.nan)


def _stream_span(tree, channel):
    t = data_schema.signal(tree, channel)["time"]
    return float(t[0]), float(t[-1])  # the ends only: the coordinate may be on disk


def find_active_windows(tree, sleepers, *, block_s=0.1, k_noise=12.0, rel_threshold=0.01,
                        baseline_s=60.0, min_gap_s=3.0, min_len_s=0.3, pad_s=1.0, chunk_s=60.0):
    """Time windows [t0, t1] (s) that hold train activity, from the data alone.

    Activity of a block is the largest departure, over sleepers, of the
    block mean from a running median of block means over ``baseline_s``
    (so slow drift is not a train).  Averaging over a block makes even an
    empty wagon on stiff sandy track stand far above the transducer noise.
    The threshold is ``k_noise`` robust standard deviations of the
    block-to-block change, and at least ``rel_threshold`` of the record's
    largest departure.
    """
    from scipy.ndimage import median_filter

    t_lo, t_hi = np.inf, -np.inf
    for s in sleepers:
        for ch in s.used:
            a, b = _stream_span(tree, ch)
            t_lo, t_hi = min(t_lo, a), max(t_hi, b)
    if not np.isfinite(t_lo):
        return []
    n_blocks = int(np.floor((t_hi - t_lo) / block_s)) + 1
    grid = t_lo + (np.arange(n_blocks) + 0.5) * block_s
    means = np.full((len(sleepers), n_blocks), np.nan)
    # walk the record in chunks so that memory stays bounded on long campaigns
    for c0 in np.arange(t_lo, t_hi + 1e-9, chunk_s):
        c1 = min(c0 + chunk_s, t_hi)
        for k, s in enumerate(sleepers):
            t, w = sleeper_displacement(tree, s, c0, c1)
            if t.size < 2:
                continue
            idx, m = _block_mean(t, w, block_s, t_lo)
            ii = np.arange(m.size)
            ok = np.isfinite(m) & (ii < n_blocks)
            means[k, ii[ok]] = m[ok]
    act = np.full(n_blocks, np.nan)
    noise = []
    for k in range(len(sleepers)):
        m = means[k]
        good = np.isfinite(m)
        if good.sum() < 10:
            continue
        filled = np.interp(np.arange(n_blocks), np.flatnonzero(good), m[good])
        base = median_filter(filled, size=max(3, int(baseline_s / block_s) | 1), mode="nearest")
        dev = np.where(good, np.abs(m - base), np.nan)
        act = np.fmax(act, dev)
        d = np.abs(np.diff(m[good]))
        # the block-to-block noise from the quietest blocks: trains may fill most of a
        # triggered log, so a median over all blocks would measure the train.  The 5th
        # percentile of |N(0, s)| is 0.0627 s.
        noise.append(np.percentile(d, 5.0) / 0.0627 / np.sqrt(2.0))
    finite = act[np.isfinite(act)]
    if finite.size == 0:
        return []
    thr = max(k_noise * (np.median(noise) if noise else 0.0), rel_threshold * np.max(finite))
    on = np.nan_to_num(act, nan=0.0) > thr
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
    runs = [[grid[a] - block_s / 2, grid[b - 1] + block_s / 2] for a, b in zip(edges[::2], edges[1::2])]
    merged = []
    for r in runs:
        if merged and r[0] - merged[-1][1] < min_gap_s:
            merged[-1][1] = r[1]
        else:
            merged.append(list(r))
    merged = [r for r in merged if r[1] - r[0] >= min_len_s]
    out = []
    for k, (a, b) in enumerate(merged):
        lo = a - pad_s
        hi = b + pad_s
        if k > 0:
            lo = max(lo, 0.5 * (merged[k - 1][1] + a))
        if k + 1 < len(merged):
            hi = min(hi, 0.5 * (b + merged[k + 1][0]))
        out.append((max(lo, t_lo), min(hi, t_hi)))
    return out


# --------------------------------------------------------------------------- lags


def _common_grid(tree, sleepers, t0, t1):
    """All sleeper signals on the time base of the first one, zeroed on the lead-in."""
    base_t = None
    cols = []
    for s in sleepers:
        t, w = sleeper_displacement(tree, s, t0, t1)
        if base_t is None:
            base_t = t
        elif t.shape != base_t.shape or not np.array_equal(t, base_t):
            w = np.interp(base_t, t, w, left=np.nan, right=np.nan)
        cols.append(w)
    W = np.column_stack(cols) if cols else np.empty((0, 0))
    return base_t, W


def _zero_lead_in(t, W, lead_s):
    """Subtract each column's median over the first ``lead_s`` seconds."""
    m = t < t[0] + lead_s
    if m.sum() < 5:
        m = slice(0, max(5, t.size // 20))
    base = np.nanmedian(W[m], axis=0)
    return W - np.where(np.isfinite(base), base, 0.0)


# --------------------------------------------------------------------------- template


def _template_design(t, dx, kin, s, beta, ok=None, derivatives=False):
    """Design of eq. (2) of :mod:`loadshare.passages.axles` with the Winkler line: (n_t * n_k, n_axles),
    rows ``ok`` only; with ``derivatives`` also ``dG/dxi`` and ``dG/dbeta`` (same shape)."""
    X = kin.x(t)
    xi = (X[:, None] - dx[None, :]).reshape(-1)
    if ok is not None:
        xi = xi[ok]
    u = xi[:, None] - s[None, :]
    z = beta * np.abs(u)
    near = z < 12.0  # exp(-12) = 6e-6 of the peak: the rest of the train is no part of this sample
    zn = z[near]
    e = np.exp(-zn)
    sn = np.sin(zn)
    G = np.zeros(u.shape)
    G[near] = e * (np.cos(zn) + sn)
    if not derivatives:
        return G
    sz = e * sn
    dG = np.zeros(u.shape)
    dB = np.zeros(u.shape)
    dG[near] = -2.0 * beta * sz * np.sign(u[near])
    dB[near] = -2.0 * np.abs(u[near]) * sz
    return G, dG, dB


def _template_fit(t, W, dx, s, kin: Kinematics, beta, sensor_scale):
    """Refine the kinematics coefficients and ``beta`` on every sensor at once.

    Model: ``w_k(t) = b_k sum_j A_j g_beta(X(t) - s_j - dx_k)`` with
    ``b_k = sensor_scale[k]`` (each sleeper's own stiffness) and ``A_j``
    linear (variable projection; the Jacobian of the nonlinear part is
    analytic, ``d/dc_i = sum_j A_j g'(xi - s_j) (t - t_mid)^i``).  Returns
    ``(Kinematics, beta, A, r2)``.
    """
    Wn = W / sensor_scale[None, :]
    y = Wn.reshape(-1)
    ok = np.isfinite(y)
    y = y[ok]
    tau = np.repeat(np.asarray(t, float) - kin.t_mid, W.shape[1])[ok]
    c0 = np.asarray(kin.c, float)
    n_c = c0.size
    cache = {}

    def solve(p):
        key = p.tobytes()
        if key not in cache:
            k = Kinematics(tuple(p[:n_c]), kin.t_mid)
            G, dG, dB = _template_design(t, dx, k, s, p[n_c], ok, derivatives=True)
            # normal equations: the axles are few, the samples many
            N = G.T @ G
            A = np.linalg.solve(N + 1e-12 * np.trace(N) / N.shape[0] * np.eye(N.shape[0]), G.T @ y)
            cache.clear()
            cache[key] = (G, dG, dB, A)
        return cache[key]

    def resid(p):
        G, _, _, A = solve(p)
        return G @ A - y

    def jac(p):
        _, dG, dB, A = solve(p)
        dxi = dG @ A
        cols = [dxi * tau ** i for i in range(n_c)] + [dB @ A]
        return np.column_stack(cols)

    p0 = np.concatenate([c0, [beta]])
    scale = np.concatenate([[0.05], [0.05 * abs(c0[1])], [0.05] * (n_c - 2), [0.05 * beta]])
    res = optimize.least_squares(resid, p0, jac=jac, x_scale=scale, method="lm", max_nfev=60,
                                 ftol=1e-7, xtol=1e-7)
    G, _, _, A = solve(res.x)
    r = G @ A - y
    r2 = 1.0 - float(np.sum(r ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-30))
    return Kinematics(tuple(res.x[:n_c]), kin.t_mid), float(res.x[n_c]), A, r2


# --------------------------------------------------------------------------- main


def _vehicles(tree) -> dict:
    return {name: Vehicle.from_table(name, tab) for name, tab in data_schema.vehicles(tree).items()}


def _quiet_mask(t, times_at_ref, kin_v, dx, margin_m):
    """Samples with no axle within ``margin_m`` [m] of any instrumented sleeper."""
    lo = np.min(times_at_ref) - (np.max(np.abs(dx)) + margin_m) / kin_v[0]
    hi = np.max(times_at_ref) + (np.max(np.abs(dx)) + margin_m) / kin_v[1]
    return (t < lo) | (t > hi)


def _rail_seat_views(tree, t, Wu, scale, sleepers, direction, x_ref, lead_s, max_offset_s=0.05):
    """Rail-seat load channels as extra views of the train's signature.

    The pad force at a rail seat is proportional to the rail-seat deflection,
    so a load channel has the influence line of its sleeper's displacement.
    Each is put on the displacement time base, shifted by its lag behind its
    own sleeper's displacement (module clocks may differ by a few ms; only
    the detection uses the shift, the stored axle times stay on the
    displacement clock), scaled to it by least squares and divided by that
    sleeper's signature ``scale`` as the displacement is.  Returns the
    columns and their along-travel offsets ``d (x - x_ref)`` [m].
    """
    sensors = data_schema.sensors_frame(tree)
    rows = sensors[(sensors["quantity"] == "rail_seat_load")
                   & (sensors["status"] != "dead" if "status" in sensors else True)]
    by_label = {s.label: k for k, s in enumerate(sleepers)}
    dt = float(np.median(np.diff(t)))
    cols, dxs = [], []
    for ch, row in rows.iterrows():
        k = by_label.get(str(row["sleeper"]))
        if k is None:
            continue
        tl, q = window(tree, str(ch), t[0], t[-1])
        if tl.size < 20 or not np.isfinite(q).any():
            continue
        qi = np.interp(t, tl, q, left=np.nan, right=np.nan)
        m = t < t[0] + lead_s
        qi = qi - (np.nanmedian(qi[m]) if np.isfinite(qi[m]).any() else 0.0)
        w = Wu[:, k]
        if not (np.isfinite(qi).mean() > 0.5 and np.isfinite(w).mean() > 0.5):
            continue
        lag = _xcorr_lag(w, qi, dt, max_offset_s)
        qs = np.interp(t, t - lag, qi, left=np.nan, right=np.nan)
        ok = np.isfinite(qs) & np.isfinite(w)
        den = float(np.sum(qs[ok] ** 2))
        if den <= 0:
            continue
        b = float(np.sum(qs[ok] * w[ok]) / den)
        if b <= 0:
            continue  # a load channel that does not rise with the displacement is no view of it
        cols.append(qs * b / scale[k])
        dxs.append(direction * (float(row["x_m"]) - x_ref))
    return cols, np.asarray(dxs, float)


def analyse_window(tree, sleepers: list[SleeperChannels], t0: float, t1: float, vehicles: dict,
                   *, consist: str | None = None, passage_id: str = "", lead_s: float = 0.5,
                   quiet_margin_m: float = 8.0, h_m: float = 0.1, fit_rate_hz: float = 100.0,
                   beta_hint: float | None = None):
    """Direction, speed profile, consist and axle times of the train inside ``[t0, t1]``.

    Axles first (:mod:`loadshare.passages.axles`), then vehicles
    (:mod:`loadshare.passages.consist_alignment`, or the crew's ``consist``), then
    one fit of the kinematics to every sensor.  Zero levels come from the
    samples with no axle within ``quiet_margin_m`` of the instrumented
    sleepers.  ``beta_hint`` [1/m]: the track's influence line from an
    earlier passage (the search for it is skipped; a passage the vehicles
    do not explain with it is analysed again with the search).
    """
    t, W = _common_grid(tree, sleepers, t0, t1)
    if t is None or t.size < 20:
        raise InputError(f"passage {passage_id}: no displacement samples in {t0:.1f}-{t1:.1f} s")
    W = _zero_lead_in(t, W, lead_s)
    dt = float(np.median(np.diff(t)))
    x = np.array([s.x_m for s in sleepers])
    k_ref = int(np.argmin(np.abs(x - np.median(x))))
    usable = [k for k in range(len(sleepers)) if np.isfinite(W[:, k]).mean() > 0.5]
    span = np.ptp(x[usable]) if usable else 0.0
    lags = np.array([_xcorr_lag(W[:, k_ref], W[:, k], dt, max_lag_s=max(1.0, span / 2.0))
                     if k in usable else np.nan for k in range(len(sleepers))])
    good = np.isfinite(lags)
    if good.sum() < 2 or np.ptp(x[good]) == 0:
        raise InputError(f"passage {passage_id}: fewer than two sleepers with data; cannot find direction")
    slope = np.polyfit(x[good] - x[k_ref], lags[good], 1)[0]
    direction = 1 if slope > 0 else -1
    v_lag = 1.0 / abs(slope) if slope != 0 else np.nan
    v_guess = v_lag if np.isfinite(v_lag) and 1.0 < v_lag < 100.0 else 12.5
    dx = direction * (x - x[k_ref])
    Wu = W[:, usable]
    dxu = dx[usable]

    # 1. kinematics from windowed lags
    tc, vc, wc = windowed_lags(t, Wu, x[usable], usable.index(k_ref) if k_ref in usable else 0,
                               direction, v_guess)
    if tc.size >= 3:
        kin0 = fit_speed_profile(tc, vc, wc, t[0], degree=1)
    else:
        kin0 = Kinematics.constant(v_guess, t[0])
    try:
        kin0.t_of([0.0], t[0], t[-1])
    except ValueError:
        kin0 = Kinematics.constant(v_guess, t[0])

    # 2. signature and its noise (where the train is not)
    scale = np.array([np.nanpercentile(np.abs(Wu[:, k]), 99.5) for k in range(Wu.shape[1])])
    scale = np.where(scale > 0, scale / np.median(scale), 1.0)
    Ls, dxl = _rail_seat_views(tree, t, Wu, scale, [sleepers[k] for k in usable], direction, x[k_ref], lead_s)
    grid, f, _ = signature(t, np.column_stack([Wu / scale[None, :], *Ls]) if Ls else Wu / scale[None, :],
                           np.concatenate([dxu, dxl]), kin0, h_m=h_m)
    lead = t < t[0] + lead_s
    n_per_cell = max(1.0, h_m / max(kin0.v(t[0]), 1.0) / dt) * len(usable)
    noise = float(np.nanmedian(np.nanstd(Wu[lead], axis=0))) / np.sqrt(n_per_cell) if lead.sum() > 5 else 0.0

    # 3. axles
    min_spacing = min((np.min(np.diff(v.axle_positions_m)) for v in vehicles.values()
                       if len(v.axle_positions_m) > 1), default=1.5)
    cand = detect_axles(grid, f, noise, h_m=h_m, min_spacing_m=min_spacing, beta=beta_hint)
    if cand.xi_m.size == 0:
        raise InputError(f"passage {passage_id}: no axles found in {t0:.1f}-{t1:.1f} s")

    # 4. vehicles
    if consist is None:
        al = align(cand.xi_m, cand.amp, vehicles)
        names = al.vehicles
        text = consist_text(names) if names else ""
    else:
        names = parse_consist(consist, vehicles)
        al = align_to(cand.xi_m, cand.amp, names, vehicles)
        text = consist
    if not names:
        raise InputError(f"passage {passage_id}: the manifest's vehicles explain none of the "
                         f"{cand.xi_m.size} axles found")
    lay = axle_layout(names, vehicles)
    s = lay.relative_to_first_axle()
    det = al.detection
    hit = det >= 0
    t_det = kin0.t_of(cand.xi_m[det[hit]], t[0], t[-1])
    kin1 = fit_kinematics_to_axles(t_det, s[hit], max_degree=3)
    # where each detection sits in the vehicles' frame: how well the consist explains the axles
    pos_resid = kin1.x(t_det) - kin1.x(t_det[0]) - (s[hit] - s[hit][0]) if t_det.size else np.empty(0)
    pos_resid = pos_resid - np.median(pos_resid) if pos_resid.size else pos_resid

    # 5. zero levels from quiet data (no axle within the margin), then one fit of the
    #    kinematics and amplitudes to every sensor (downsampled)
    t_ref = kin1.t_of(s, t[0], t[-1])
    v_ends = (float(kin1.v(t_ref[0])), float(kin1.v(t_ref[-1])))
    quiet = _quiet_mask(t, t_ref, v_ends, dx, quiet_margin_m)
    if quiet.sum() > 20:
        base = np.nanmedian(W[quiet], axis=0)
        W = W - np.where(np.isfinite(base), base, 0.0)
        Wu = W[:, usable]
    step = max(1, int(round(1.0 / (fit_rate_hz * dt))))
    kin, beta, amp, r2 = _template_fit(t[::step], Wu[::step], dxu, s, kin1, cand.beta, scale)
    t_ref = kin.t_of(s, t[0], t[-1])

    ts = np.column_stack([kin.t_of(s + dx[k], t[0] - 5.0, t[-1] + 5.0) for k in range(len(sleepers))])
    v_axle = np.asarray(kin.v(t_ref), float)
    nominal = lay.load_N
    first = lay.vehicle_index == 0
    ratio = nominal[first] / np.where(np.abs(amp[first]) > 0, amp[first], np.nan)
    load_scale = np.nanmedian(ratio) if np.isfinite(ratio).any() else np.nan
    loads = amp * load_scale
    span_t = t_ref[-1] - t_ref[0]
    v_mean = float((s[-1] - s[0]) / span_t) if span_t > 0 else float(kin.v(t_ref[0]))
    p = Passage(passage=passage_id, t_start_s=float(t0), t_end_s=float(t1), direction=direction,
                speed_mps=v_mean, consist=text, layout=lay,
                sleepers=[sl.label for sl in sleepers], sleeper_x_m=x, axle_time_s=ts,
                axle_load_N=loads, lag_speed_mps=float(v_lag), axle_speed_mps=v_axle,
                accel_mps2=float(np.polyfit(t_ref, v_axle, 1)[0]) if t_ref.size > 2 else 0.0)
    quality = match_quality(al, cand, r2, pos_resid)
    if quality["unexplained"] and beta_hint is not None:
        return analyse_window(tree, sleepers, t0, t1, vehicles, consist=consist, passage_id=passage_id,
                              lead_s=lead_s, quiet_margin_m=quiet_margin_m, h_m=h_m, fit_rate_hz=fit_rate_hz)
    p.match_quality = quality["score"]
    p.match = quality
    p.beta_per_m = float(beta)
    if quality["unexplained"]:
        p.status = "unexplained"
        msg = (f"passage {passage_id} ({t0:.1f}-{t1:.1f} s): the manifest's vehicles do not explain the axles found "
               f"({quality['why']}); left out of the ratios")
        warnings.warn(msg, DataQualityWarning)
        p.notes.append(msg)
    if np.isfinite(v_lag) and abs(v_lag - v_mean) > 0.15 * v_mean:
        p.notes.append(f"speed from inter-sleeper lags {v_lag * 3.6:.1f} km/h differs from "
                       f"axle-geometry speed {v_mean * 3.6:.1f} km/h")
    return p


def align_to(xi_m, amp, names, vehicles):
    """Alignment of the detections to a given sequence of vehicles (the crew's consist)."""
    sub = {n: vehicles[n] for n in set(names)}
    best = align(xi_m, amp, sub)
    if best.vehicles == list(names):
        return best
    # the crew's consist is authoritative for the vehicles; match its axles to the nearest detections
    from loadshare.passages.consist_alignment import Alignment

    s = axle_layout(names, vehicles).relative_to_first_axle()
    xi = np.asarray(xi_m, float)
    # shift that lines the consist up with the detections best
    shifts = xi[:, None] - s[None, :1]
    costs = [np.sum(np.min(np.abs(xi[:, None] - (s[None, :] + sh)), axis=0) ** 2) for sh in shifts[:, 0]]
    sh = shifts[int(np.argmin(costs)), 0]
    d = np.abs(xi[:, None] - (s[None, :] + sh))
    det = np.where(d.min(axis=0) < 0.5, d.argmin(axis=0), -1)
    used = set(int(v) for v in det if v >= 0)
    ok = np.flatnonzero(det >= 0)
    gr = (xi[det[ok[1:]]] - xi[det[ok[:-1]]]) - (s[ok[1:]] - s[ok[:-1]])
    return Alignment(list(names), det, [m for m in range(xi.size) if m not in used], np.nan, gr)


def match_quality(al, cand, r2, pos_resid, *, max_resid_m=0.3, rel_unexplained=0.15):
    """How well the vehicles explain the axles found: a dict with ``score`` (0..1), the counts and ``why``.

    A passage is *unexplained* when an axle of its consist has no
    detection, when a detection of at least ``rel_unexplained`` of the
    largest axle's size is left out, or when a spacing departs from the
    vehicles' by more than ``max_gap_residual_m``.
    """
    amp = cand.amp
    big = [m for m in al.unexplained if amp[m] >= rel_unexplained * np.max(amp)]
    gmax = float(np.max(np.abs(pos_resid))) if np.size(pos_resid) else 0.0
    grms = float(np.sqrt(np.mean(np.square(pos_resid)))) if np.size(pos_resid) else 0.0
    why = []
    if al.n_missed:
        why.append(f"{al.n_missed} axle(s) of the consist not seen")
    if big:
        why.append(f"{len(big)} axle(s) seen that no vehicle explains")
    if gmax > max_resid_m:
        why.append(f"an axle {gmax:.2f} m from where the vehicles put it")
    n = max(1, al.detection.size)
    score = float(np.clip(r2, 0, 1) * np.exp(-grms / 0.1) * (1 - (al.n_missed + len(big)) / n))
    return {"score": score, "r2": float(r2), "axle_position_rms_m": grms, "axle_position_max_m": gmax,
            "n_axles": int(al.detection.size), "n_detected": int(amp.size), "n_missed": al.n_missed,
            "n_unexplained_detections": len(big), "beta_per_m": float(cand.beta),
            "unexplained": bool(why), "why": "; ".join(why)}


def _hint(done):
    """The track's influence line from the passages analysed so far (median ``beta``), or None."""
    b = [p.beta_per_m for p in done if p.status == "ok" and np.isfinite(getattr(p, "beta_per_m", np.nan))]
    return float(np.median(b)) if b else None


def find_passages(tree, *, speed_tolerance_kmh=3.0, speed_tolerance_rel=0.07, **activity):
    """All passages of a campaign, from the crew's list where there is one, else from the data.

    Warns (:class:`~loadshare.errors.DataQualityWarning`) where the crew's speed
    disagrees with the data or where the data show a train the crew did not list.
    """
    from threadpoolctl import threadpool_limits

    # the fits are many small products of tall, thin arrays: a threaded BLAS spends more
    # time waking its threads than computing, and on a busy machine far more
    with threadpool_limits(limits=1, user_api="blas"):
        return _find_passages(tree, speed_tolerance_kmh=speed_tolerance_kmh,
                              speed_tolerance_rel=speed_tolerance_rel, **activity)


def _find_passages(tree, **kw):
    # the first pass's warnings wait for the second (_with_hint_of_all): a
    # passage it explains is not reported as left out of the ratios
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out, fixed = _first_and_second_pass(tree, **kw)
    for w in caught:
        text = str(w.message)
        if any(text.startswith(f"passage {pid} (") and "do not explain the axles" in text for pid in fixed):
            continue
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return out


def _first_and_second_pass(tree, *, speed_tolerance_kmh, speed_tolerance_rel, **activity):
    sleepers = sleeper_channels(tree)
    if len(sleepers) < 2:
        raise InputError("campaign has fewer than two sleepers with displacement transducers")
    vehicles = _vehicles(tree)
    if not vehicles:
        raise InputError("campaign.toml defines no vehicles; axle layouts are needed to find axles")
    crew = data_schema.passages_frame(tree)
    if crew is not None and "source" in crew:
        crew = crew[crew["source"].astype(str) == "crew"]  # passages found earlier are found again
    windows = find_active_windows(tree, sleepers, **activity)
    out = []
    if crew is not None and len(crew):
        for pid, row in crew.iterrows():
            a, b = float(row["t_start_s"]), float(row["t_end_s"])
            p = analyse_window(tree, sleepers, a, b, vehicles, consist=str(row["consist"]),
                               passage_id=str(pid), beta_hint=_hint(out))
            p.source = "crew"
            p.speed_kmh_crew = float(row.get("speed_kmh_crew", np.nan))
            crew_dir = row.get("direction", np.nan)
            if np.isfinite(crew_dir) and int(crew_dir) != p.direction:
                msg = f"passage {pid}: crew direction {int(crew_dir):+d} but the data show {p.direction:+d}"
                warnings.warn(msg, DataQualityWarning)
                p.notes.append(msg)
            vc = p.speed_kmh_crew
            if np.isfinite(vc) and abs(vc - p.speed_kmh) > max(speed_tolerance_kmh, speed_tolerance_rel * vc):
                msg = (f"passage {pid}: crew speed {vc:.1f} km/h but the data give {p.speed_kmh:.1f} km/h")
                warnings.warn(msg, DataQualityWarning)
                p.notes.append(msg)
            out.append(p)
        for a, b in windows:
            if not any(a < p.t_end_s and b > p.t_start_s for p in out):
                warnings.warn(f"train activity at {a:.1f}-{b:.1f} s is in no passage of passages.csv",
                              DataQualityWarning)
    else:
        for i, (a, b) in enumerate(windows, start=1):
            out.append(analyse_window(tree, sleepers, a, b, vehicles, passage_id=f"P{i:02d}",
                                      beta_hint=_hint(out)))
    if not out:
        raise InputError("no train passage found in the displacement signals")
    return _with_hint_of_all(tree, sleepers, vehicles, out)


def _with_hint_of_all(tree, sleepers, vehicles, out):
    """Analyse again, with the influence line of every passage that the
    vehicles explain, the passages they did not explain.  The first
    passages of a campaign are analysed before any hint exists: where they
    come first and their deconvolution rings (a secondary peak of 15 % of an
    axle midway between two, from an influence line a little off), they
    would stay unexplained although a later passage shows the track's line."""
    hint = _hint(out)
    fixed = []
    if hint is None:
        return out, fixed
    for i, p in enumerate(out):
        if p.status != "unexplained":
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            q = analyse_window(tree, sleepers, p.t_start_s, p.t_end_s, vehicles,
                               consist=p.consist if p.source == "crew" else None,
                               passage_id=p.passage, beta_hint=hint)
        if q.status == "unexplained":
            continue
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        fixed.append(p.passage)
        q.source = p.source
        q.speed_kmh_crew = p.speed_kmh_crew
        q.notes = [n for n in p.notes if "do not explain the axles" not in n] + [
            n for n in q.notes if n not in p.notes]
        out[i] = q
    return out, fixed


def passages_dataset(passages: list[Passage]):
    """The ``/passages`` group of the canonical campaign (see docs/architecture.md)."""
    import xarray as xr

    n_ax = max((p.layout.n_axles for p in passages), default=0)
    labels = passages[0].sleepers if passages else []
    P = len(passages)
    at = np.full((P, n_ax, len(labels)), np.nan)
    off = np.full((P, n_ax), np.nan)
    load = np.full((P, n_ax), np.nan)
    veh = np.full((P, n_ax), "", dtype=object)
    spd = np.full((P, n_ax), np.nan)
    for i, p in enumerate(passages):
        n = p.layout.n_axles
        spd[i, :n] = p.axle_speeds()
        at[i, :n] = p.axle_time_s
        off[i, :n] = p.layout.relative_to_first_axle()
        load[i, :n] = p.axle_load_N
        veh[i, :n] = [p.layout.vehicle[j] for j in p.layout.vehicle_index]
    ds = xr.Dataset(
        {
            "t_start_s": ("passage", [p.t_start_s for p in passages], {"units": "s"}),
            "t_end_s": ("passage", [p.t_end_s for p in passages], {"units": "s"}),
            "consist": ("passage", np.array([p.consist for p in passages], dtype=object)),
            "direction": ("passage", np.array([p.direction for p in passages], dtype=np.int8)),
            "speed_kmh_crew": ("passage", [p.speed_kmh_crew for p in passages], {"units": "km h-1"}),
            "speed_mps": ("passage", [p.speed_mps for p in passages],
                          {"units": "m s-1", "long_name": "train speed from axle geometry"}),
            "source": ("passage", np.array([p.source for p in passages], dtype=object)),
            "axle_time_s": (("passage", "axle", "sleeper_label"), at,
                            {"units": "s", "long_name": "time the axle is above the sleeper"}),
            "axle_offset_m": (("passage", "axle"), off,
                              {"units": "m", "long_name": "distance of the axle behind the first axle"}),
            "axle_load_N": (("passage", "axle"), load,
                            {"units": "N", "long_name": "axle load estimated from displacement amplitude"}),
            "axle_vehicle": (("passage", "axle"), veh),
            "axle_speed_mps": (("passage", "axle"), spd,
                               {"units": "m s-1", "long_name": "speed of the axle over the instrumented sleepers"}),
            "accel_mps2": ("passage", [p.accel_mps2 for p in passages],
                           {"units": "m s-2", "long_name": "train acceleration (negative: braking)"}),
            "status": ("passage", np.array([p.status for p in passages], dtype=object),
                       {"long_name": "ok, or unexplained: the manifest's vehicles do not explain the axles found"}),
            "match_quality": ("passage", [p.match_quality for p in passages],
                              {"units": "1", "long_name": "how well the consist explains the axles (0..1)"}),
            "match_note": ("passage", np.array([p.match.get("why", "") for p in passages], dtype=object)),
        },
        coords={"passage": np.array([p.passage for p in passages], dtype=object),
                "sleeper_label": np.array(labels, dtype=object)},
        attrs={"method": "activity blocks; windowed inter-sleeper lags (speed profile); sparse deconvolution "
                          "of the train signature (axles); Viterbi alignment over the manifest's vehicles "
                          "(consist); Winkler axle template fitted to every sensor (kinematics, loads)"},
    )
    return ds


def annotate(path) -> list[Passage]:
    """Find the passages of the campaign file at ``path`` and store them in it."""
    tree = data_schema.open_campaign(path, time_index=False)
    try:
        ps = find_passages(tree)
    finally:
        close = getattr(tree, "close", None)
        if close:
            close()
    data_schema.write_passages(path, passages_dataset(ps))
    return ps


def passages_table(passages: list[Passage]) -> pd.DataFrame:
    """One row per passage: what an analyst looks at first."""
    return pd.DataFrame({
        "passage": [p.passage for p in passages],
        "t_start_s": [p.t_start_s for p in passages],
        "t_end_s": [p.t_end_s for p in passages],
        "direction": [p.direction for p in passages],
        "speed_kmh": [p.speed_kmh for p in passages],
        "speed_kmh_crew": [p.speed_kmh_crew for p in passages],
        "consist": [p.consist for p in passages],
        "n_axles": [p.layout.n_axles for p in passages],
        "accel_mps2": [p.accel_mps2 for p in passages],
        "status": [p.status for p in passages],
        "match_quality": [p.match_quality for p in passages],
        "source": [p.source for p in passages],
    }).set_index("passage")


def passages_from_tree(tree) -> list[Passage] | None:
    """Passages stored in a campaign's ``/passages`` group by :func:`annotate`;
    ``None`` when the campaign holds none with axle times."""
    try:
        ds = tree["passages"].to_dataset()
    except KeyError:
        return None
    if "axle_time_s" not in ds or "axle_load_N" not in ds or not np.isfinite(ds["axle_time_s"].values).any():
        return None  # crew passages only: axle times are still to be found
    vehicles = _vehicles(tree)
    labels = [str(v) for v in ds["sleeper_label"].values]
    sl = {s.label: s for s in sleeper_channels(tree)}
    x = np.array([sl[lab].x_m if lab in sl else np.nan for lab in labels])
    out = []
    for i, pid in enumerate(ds["passage"].values):
        text = str(ds["consist"].values[i])
        lay = axle_layout(parse_consist(text, vehicles), vehicles)
        n = lay.n_axles
        out.append(Passage(
            passage=str(pid), t_start_s=float(ds["t_start_s"].values[i]),
            t_end_s=float(ds["t_end_s"].values[i]), direction=int(ds["direction"].values[i]),
            speed_mps=float(ds["speed_mps"].values[i]), consist=text, layout=lay,
            sleepers=labels, sleeper_x_m=x, axle_time_s=np.asarray(ds["axle_time_s"].values[i, :n]),
            axle_load_N=np.asarray(ds["axle_load_N"].values[i, :n]),
            speed_kmh_crew=float(ds["speed_kmh_crew"].values[i]), source=str(ds["source"].values[i]),
            axle_speed_mps=(np.asarray(ds["axle_speed_mps"].values[i, :n], float)
                            if "axle_speed_mps" in ds else None),
            accel_mps2=float(ds["accel_mps2"].values[i]) if "accel_mps2" in ds else 0.0,
            status=str(ds["status"].values[i]) if "status" in ds else "ok",
            match_quality=float(ds["match_quality"].values[i]) if "match_quality" in ds else float("nan"),
            match={"why": str(ds["match_note"].values[i])} if "match_note" in ds else {}))
    return out


def get_passages(tree) -> list[Passage]:
    """Stored passages when the campaign has them, else found now."""
    ps = passages_from_tree(tree)
    return ps if ps is not None else find_passages(tree)
