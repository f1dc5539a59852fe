"""Ballast acceleration and rail-seat load per wheel (the paper's Figs. 15, 16b).

For every passage, every accelerometer (``quantity == acceleration``) and
every axle ``j``, the wheel window is the time while the axle is within
``half_window_m`` of the sensor's position ``x``:

    |d v (t - t_j(x))| <= half_window_m,   t_j(x) = t_j0 + d (x - x_0) / v

In it: the peak ``max |a|`` [g], the RMS [g].  Per passage a Welch power
spectral density [(m/s²)²/Hz] over the whole passage window.  For rail-seat
load channels the peak load per wheel [kN].  g = 9.80665 m/s².
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import signal as sps

import data_schema

from loadshare.passages.sleepers import window

G = 9.80665


def _axle_times_at(p, x):
    return p.axle_time_s[:, 0] + p.direction * (x - p.sleeper_x_m[0]) / p.speed_mps


def per_wheel(tree, passages, quantity="acceleration", half_window_m=0.45):
    """One row per (passage, channel, axle): peak and RMS, in g (acceleration) or kN (load)."""
    sens = data_schema.sensors_frame(tree)
    chans = sens[(sens["quantity"] == quantity) & (sens.get("status", "ok") != "dead")]
    rows = []
    scale = 1.0 / G if quantity == "acceleration" else 1e-3
    for ch, srow in chans.iterrows():
        x = float(srow["x_m"])
        for p in passages:
            t, a = window(tree, ch, p.t_start_s, p.t_end_s)
            if t.size < 10:
                continue
            if quantity != "acceleration":
                lead = t < np.nanmin(p.axle_time_s[0]) - 3.0 / p.speed_mps
                if lead.sum() > 5:
                    a = a - np.nanmedian(a[lead])
            tj = _axle_times_at(p, x)
            hw = half_window_m / p.speed_mps
            for j, tc in enumerate(tj):
                m = (t >= tc - hw) & (t <= tc + hw)
                if m.sum() < 3:
                    continue
                seg = a[m]
                rows.append({"passage": p.passage, "channel": str(ch), "sleeper": str(srow["sleeper"]),
                             "axle": j, "vehicle": p.layout.vehicle[p.layout.vehicle_index[j]],
                             "peak": float(np.nanmax(np.abs(seg)) * scale),
                             "rms": float(np.sqrt(np.nanmean(seg ** 2)) * scale),
                             "max": float(np.nanmax(seg) * scale)})
    unit = "g" if quantity == "acceleration" else "kN"
    df = pd.DataFrame(rows)
    df.attrs["unit"] = unit
    return df


def spectra(tree, passages, nperseg=1024):
    """Welch PSD per accelerometer and passage: dict channel -> (f [Hz], mean PSD [(m/s²)²/Hz])."""
    sens = data_schema.sensors_frame(tree)
    chans = sens[sens["quantity"] == "acceleration"]
    out = {}
    for ch in chans.index:
        psds, f = [], None
        for p in passages:
            t, a = window(tree, ch, p.t_start_s, p.t_end_s)
            a = a[np.isfinite(a)]
            if a.size < nperseg:
                continue
            fs = 1.0 / float(np.median(np.diff(t)))
            f, pxx = sps.welch(a, fs=fs, nperseg=nperseg)
            psds.append(pxx)
        if psds:
            out[str(ch)] = (f, np.mean(psds, axis=0))
    return out


def summary(df: pd.DataFrame) -> dict:
    """Per channel: the range and mean of the per-wheel peaks (the paper quotes 0.73-0.79 g)."""
    if df.empty:
        return {}
    out = {}
    for ch, g in df.groupby("channel"):
        out[ch] = {"peak_min": float(g["peak"].min()), "peak_max": float(g["peak"].max()),
                   "peak_mean": float(g["peak"].mean()), "rms_mean": float(g["rms"].mean()),
                   "n_wheels": int(len(g)), "unit": df.attrs.get("unit", "")}
    return out
