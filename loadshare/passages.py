"""Train passages, direction, speed and axle times, found from the logs.

Method
------
1. **Activity.**  Every sleeper displacement signal (rail-seat mean, see
   :mod:`loadshare.sleepers`) is averaged over blocks of ``block_s``; a
   block is active when its departure from a running median (the quiet
   baseline) stands ``k_noise`` robust standard deviations above the
   block-to-block noise (:func:`find_active_windows`).  Active runs closer
   than ``min_gap_s`` are one passage.  With a crew ``passages.csv`` its windows
   are used, and the data are checked against them.
2. **Direction.**  The lag ``tau_k`` of each sleeper's signal behind a
   reference sleeper (cross-correlation, parabolic sub-sample refinement)
   is regressed on the sensor position: ``tau_k = d (x_k - x_ref) / v``.
   The sign of the slope is the direction ``d``; ``1/|slope|`` is a first
   speed estimate.
3. **Axles.**  The signals, shifted by their lags, are stacked into one
   train signature ``f(t)``.  Its peaks give the axle sequence; the
   consist (the crew's, or the candidate built from the manifest's vehicle
   types whose axle layout matches the peaks best) gives the axle offsets
   ``s_j`` behind the first axle.  A template

       f(t) = sum_j A_j exp(-(t - t0 - s_j / v)^2 / (2 sigma_t^2))

   is then fitted (variable projection: ``A_j`` linear, ``t0, v, sigma_t``
   non-linear).  The speed comes from the known axle geometry over the
   whole train (tens of metres), not from the 3.6 m instrumented base.
4. **Axle times.**  Axle ``j`` is above sleeper ``k`` at
   ``t_jk = t0 + (d (x_k - x_ref) + s_j) / v``            [s].
5. **Axle loads.**  ``A_j`` is proportional to the axle load; it is scaled
   so that the first vehicle's axles carry their nominal load from
   campaign.toml (locomotives run loaded), which separates loaded from
   empty wagons.

Units: seconds, metres, m/s, newtons.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import optimize, signal

import data_schema

from .consist import AxleLayout, Vehicle, axle_layout, parse_consist
from .errors import DataQualityWarning, InputError
from .sleepers import SleeperChannels, sleeper_channels, sleeper_displacement, window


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
    da = data_schema.signal(tree, channel)
    t = da["time"].values
    return float(t[0]), float(t[-1])


def find_active_windows(tree, sleepers, *, block_s=0.1, k_noise=12.0, rel_threshold=0.01,
                        baseline_s=60.0, min_gap_s=3.0, min_len_s=0.3, pad_s=1.0, chunk_s=600.0):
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
        d = np.diff(m[good])
        noise.append(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2.0))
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


def _xcorr_lag(a, b, dt, max_lag_s):
    """Lag (s) of ``b`` behind ``a`` by FFT cross-correlation with parabolic refinement."""
    a = np.nan_to_num(a - np.nanmean(a))
    b = np.nan_to_num(b - np.nanmean(b))
    n = a.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    c = np.fft.irfft(np.fft.rfft(b, nfft) * np.conj(np.fft.rfft(a, nfft)), nfft)
    m = int(max_lag_s / dt)
    c = np.concatenate([c[-m:], c[: m + 1]])
    lags = np.arange(-m, m + 1)
    i = int(np.argmax(c))
    frac = 0.0
    if 0 < i < c.size - 1:
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        if den != 0:
            frac = 0.5 * (c[i - 1] - c[i + 1]) / den
    return (lags[i] + frac) * dt


# --------------------------------------------------------------------------- consist


def candidate_consists(vehicles: dict, n_axles_seen: int):
    """Consists that the manifest's vehicle types can form with about ``n_axles_seen`` axles.

    Field trains are a head vehicle followed by N of one wagon type; all
    head/wagon pairs and single-type trains are tried.
    """
    names = list(vehicles)
    out = []
    for head in names:
        for wagon in names:
            na_h = len(vehicles[head].axle_positions_m)
            na_w = len(vehicles[wagon].axle_positions_m)
            for n in range(0, 200):
                tot = na_h + n * na_w
                if tot > n_axles_seen + 2 * na_w:
                    break
                if abs(tot - n_axles_seen) <= max(2, na_w):
                    out.append(head if n == 0 else f"{head}+{wagon}*{n}")
    return sorted(set(out))


def _match_consist(peak_offsets_m, candidates, vehicles):
    """Best consist for peak offsets (m behind the first peak); returns (consist, layout, cost)."""
    best = None
    for text in candidates:
        lay = axle_layout(parse_consist(text, vehicles), vehicles)
        s = lay.relative_to_first_axle()
        # cost: each peak to its nearest axle and each axle to its nearest peak
        d1 = np.abs(peak_offsets_m[:, None] - s[None, :]).min(axis=1)
        d2 = np.abs(s[:, None] - peak_offsets_m[None, :]).min(axis=1)
        cost = np.mean(np.minimum(d1, 1.0)) + np.mean(np.minimum(d2, 1.0))
        if best is None or cost < best[2]:
            best = (text, lay, cost)
    return best


def _template_fit(t, f, s, t0, v, sigma_t):
    """Fit t0, v, sigma_t of the Gaussian axle template; returns (t0, v, sigma_t, A)."""
    ok = np.isfinite(f)
    t, f = t[ok], f[ok]
    # the template is smooth on the scale sigma_t: a few samples per sigma_t suffice
    step = max(1, int(sigma_t / 8.0 / max(np.median(np.diff(t)), 1e-9)))
    t, f = t[::step], f[::step]
    scale = np.max(np.abs(f)) or 1.0
    f = f / scale

    def design(p):
        tt0, vv, ss = p
        c = tt0 + s / vv
        return np.exp(-0.5 * ((t[:, None] - c[None, :]) / ss) ** 2)

    def resid(p):
        G = design(p)
        A, *_ = np.linalg.lstsq(G, f, rcond=None)
        return G @ A - f

    p0 = np.array([t0, v, sigma_t])
    lo = [t0 - 0.5 * sigma_t * 4, 0.5 * v, 0.2 * sigma_t]
    hi = [t0 + 0.5 * sigma_t * 4, 1.5 * v, 5 * sigma_t]
    res = optimize.least_squares(resid, p0, bounds=(lo, hi), x_scale=[sigma_t, 0.05 * v, sigma_t])
    G = design(res.x)
    A, *_ = np.linalg.lstsq(G, f, rcond=None)
    return res.x[0], res.x[1], res.x[2], A * scale


# --------------------------------------------------------------------------- main


def _vehicles(tree) -> dict:
    return {name: Vehicle.from_table(name, tab) for name, tab in data_schema.vehicles(tree).items()}


def analyse_window(tree, sleepers: list[SleeperChannels], t0: float, t1: float, vehicles: dict,
                   *, consist: str | None = None, passage_id: str = "", lead_s: float = 0.5):
    """Direction, speed, consist and axle times of the train inside ``[t0, t1]``."""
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

    # stack the shifted signals into one signature at the reference sleeper
    stack = np.zeros(t.size)
    cnt = np.zeros(t.size)
    for k in usable:
        shifted = np.interp(t, t - lags[k], W[:, k], left=np.nan, right=np.nan)
        m = np.isfinite(shifted)
        stack[m] += shifted[m]
        cnt[m] += 1
    f = np.where(cnt > 0, stack / np.maximum(cnt, 1), np.nan)

    min_spacing = min((np.min(np.diff(v.axle_positions_m)) for v in vehicles.values()
                       if len(v.axle_positions_m) > 1), default=1.5)
    v_guess = v_lag if np.isfinite(v_lag) and 2.0 < v_lag < 100.0 else 12.5
    fz = np.nan_to_num(f)
    # empty wagons load the track about a quarter as much as a locomotive
    peaks, _ = signal.find_peaks(fz, height=0.08 * np.max(fz), prominence=0.04 * np.max(fz),
                                 distance=max(1, int(0.6 * min_spacing / v_guess / dt)))
    if peaks.size == 0:
        raise InputError(f"passage {passage_id}: no axle peaks found in {t0:.1f}-{t1:.1f} s")
    tp = t[peaks]

    # speed from peaks: refine by matching candidate consists over a few speeds
    if consist is None:
        cands = candidate_consists(vehicles, peaks.size)
    else:
        cands = [consist]
    best = None
    for v_try in v_guess * np.linspace(0.85, 1.15, 31):
        off = (tp - tp[0]) * v_try
        m = _match_consist(off, cands, vehicles)
        if m and (best is None or m[2] < best[2]):
            best = (*m, v_try)
    text, lay, cost, v_est = best
    s = lay.relative_to_first_axle()
    # initial t0 from least squares of matched peaks
    near = np.abs((tp - tp[0])[:, None] * v_est - s[None, :]).argmin(axis=1)
    A_ = np.column_stack([np.ones(tp.size), s[near]])
    coef, *_ = np.linalg.lstsq(A_, tp, rcond=None)
    t_first, inv_v = coef
    v_est = 1.0 / inv_v if inv_v > 0 else v_est
    sigma_t = 0.5 / v_est
    t_first, v_est, sigma_t, amp = _template_fit(t, f, s, t_first, v_est, sigma_t)

    # reference time is at sleeper k_ref; axle times at every sleeper
    ts = t_first + (direction * (x[None, :] - x[k_ref]) + s[:, None]) / v_est
    nominal = lay.load_N
    first = lay.vehicle_index == 0
    ratio = nominal[first] / np.where(np.abs(amp[first]) > 0, amp[first], np.nan)
    scale = np.nanmedian(ratio) if np.isfinite(ratio).any() else np.nan
    loads = amp * scale
    p = Passage(passage=passage_id, t_start_s=float(t0), t_end_s=float(t1), direction=direction,
                speed_mps=float(v_est), consist=text, layout=lay,
                sleepers=[sl.label for sl in sleepers], sleeper_x_m=x, axle_time_s=ts,
                axle_load_N=loads, lag_speed_mps=float(v_lag))
    if np.isfinite(v_lag) and abs(v_lag - v_est) > 0.15 * v_est:
        p.notes.append(f"speed from inter-sleeper lags {v_lag * 3.6:.1f} km/h differs from "
                       f"axle-geometry speed {v_est * 3.6:.1f} km/h")
    return p


def find_passages(tree, *, speed_tolerance_kmh=3.0, speed_tolerance_rel=0.07, **activity):
    """All passages of a campaign, from the crew's list where there is one, else from the data.

    Warns (:class:`~loadshare.errors.DataQualityWarning`) where the crew's speed
    disagrees with the data or where the data show a train the crew did not list.
    """
    sleepers = sleeper_channels(tree)
    if len(sleepers) < 2:
        raise InputError("campaign has fewer than two sleepers with displacement transducers")
    vehicles = _vehicles(tree)
    if not vehicles:
        raise InputError("campaign.toml defines no vehicles; axle layouts are needed to find axles")
    crew = data_schema.passages_frame(tree)
    windows = find_active_windows(tree, sleepers, **activity)
    out = []
    if crew is not None and len(crew):
        for pid, row in crew.iterrows():
            a, b = float(row["t_start_s"]), float(row["t_end_s"])
            p = analyse_window(tree, sleepers, a, b, vehicles, consist=str(row["consist"]),
                               passage_id=str(pid))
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
            out.append(analyse_window(tree, sleepers, a, b, vehicles, passage_id=f"P{i:02d}"))
    if not out:
        raise InputError("no train passage found in the displacement signals")
    return out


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
    for i, p in enumerate(passages):
        n = p.layout.n_axles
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
        },
        coords={"passage": np.array([p.passage for p in passages], dtype=object),
                "sleeper_label": np.array(labels, dtype=object)},
        attrs={"method": "activity blocks, inter-sleeper lags, consist matching, Gaussian axle template"},
    )
    return ds


def annotate(path) -> list[Passage]:
    """Find the passages of the campaign file at ``path`` and store them in it."""
    tree = data_schema.open_campaign(path)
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
            speed_kmh_crew=float(ds["speed_kmh_crew"].values[i]), source=str(ds["source"].values[i])))
    return out


def get_passages(tree) -> list[Passage]:
    """Stored passages when the campaign has them, else found now."""
    ps = passages_from_tree(tree)
    return ps if ps is not None else find_passages(tree)
