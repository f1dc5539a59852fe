"""Load histories: a campaign's measured rail-seat load -> the force on a DEM sleeper.

One sleeper's rail-seat load ``P(t)`` (N, compressive positive) during one
passage, with the measured responses of the same sleeper (displacement,
positive downward, m; ballast acceleration, m/s^2) on one time base, and
the times of the wheels over it.  The DEM sleeper carries
``F(t) = -fraction * max(P(t), 0)`` (N, downward), the share of the rail
seat that falls on the modelled part of the bed.
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from loadshare.errors import InputError


def check_history(t, f):
    t = np.asarray(t, dtype=float).reshape(-1)
    f = np.asarray(f, dtype=float).reshape(-1)
    if t.size != f.size:
        raise InputError(f"load history has {t.size} times but {f.size} loads", key="load_N")
    if t.size < 2:
        raise InputError("load history needs at least two samples", key="load_time_s")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
        raise InputError("load history has NaN or infinite values", key="load_N")
    if np.any(np.diff(t) <= 0):
        raise InputError("load history times must increase strictly", key="load_time_s")
    return t, f



def wheel_times_from_load(t, load, min_separation_s=0.02, rel_height=0.3):
    """Times (s) of the peaks of a rail-seat load history, one per wheel:
    local maxima above ``rel_height`` of the largest, at least
    ``min_separation_s`` apart."""
    from scipy.signal import find_peaks

    t = np.asarray(t, dtype=float)
    load = np.asarray(load, dtype=float)
    if len(t) < 3 or not np.any(load > 0):
        return np.array([])
    dt = float(np.median(np.diff(t)))
    pk, _ = find_peaks(load, height=rel_height * load.max(),
                       distance=max(1, int(min_separation_s / dt)),
                       prominence=0.2 * load.max())
    return t[pk]



# ------------------------------------------------------------ campaign side

def _pick_channel(sensors, quantity, sleeper, side=None, want_depth=False):
    sel = sensors[(sensors["quantity"].astype(str) == quantity)
                  & (sensors["sleeper"].astype(str) == str(sleeper))]
    if "status" in sel:
        ok = sel[sel["status"].astype(str) == "ok"]
        if len(ok):
            sel = ok
    if side is not None and "side" in sel:
        s2 = sel[sel["side"].astype(str) == side]
        if len(s2):
            sel = s2
    if want_depth and "depth_m" in sel:
        d2 = sel[np.isfinite(sel["depth_m"].astype(float))]
        if len(d2):
            sel = d2
    return None if len(sel) == 0 else str(sel.index[0])


def passage_histories(tree, sleeper, passage, *, side=None) -> dict:
    """The rail-seat load and the measured responses of one sleeper during
    one passage, from a canonical campaign (``data_schema`` tree).

    Returns ``{"load_time_s", "load_N", "measured" (xarray.Dataset with
    time, sleeper_displacement_m, ballast_acceleration_m_s2,
    rail_seat_load_N where present), "wheel_times_s", "accelerometer_depth_m"
    (NaN if unknown), "channels"}``; all times are seconds since the passage
    window's start ``t_start_s``.
    """
    import data_schema

    sensors = data_schema.sensors_frame(tree)
    passages = data_schema.passages_frame(tree)
    passage = str(passage)
    if passage not in passages.index:
        known = ", ".join(map(str, passages.index[:10])) or "none"
        raise InputError(f"no passage {passage!r} in the campaign (known: {known})", key="passage")
    t_start = float(passages.loc[passage, "t_start_s"])
    t_end = float(passages.loc[passage, "t_end_s"])
    ch_load = _pick_channel(sensors, "rail_seat_load", sleeper, side)
    if ch_load is None:
        raise InputError(f"no rail_seat_load channel on sleeper {sleeper!r}", key="sleeper")
    if side is None and "side" in sensors:
        side = str(sensors.loc[ch_load, "side"])     # the responses on the loaded rail seat
    ch_disp = _pick_channel(sensors, "displacement", sleeper, side)
    ch_acc = _pick_channel(sensors, "acceleration", sleeper, side, want_depth=True)

    def window(ch):
        da = data_schema.signal(tree, ch)
        t = np.asarray(da["time"].values, dtype=float)
        m = (t >= t_start) & (t <= t_end)
        if not np.any(m):
            raise InputError(f"no samples in passage {passage} ({t_start:.2f}-{t_end:.2f} s)",
                             channel=ch)
        return t[m] - t_start, np.asarray(da.values[m], dtype=float)

    tl, pl = window(ch_load)
    good = np.isfinite(pl)
    if good.sum() < 2:
        raise InputError("rail-seat load is missing during the passage", channel=ch_load)
    tl, pl = tl[good], pl[good]
    series = {"rail_seat_load_N": (tl, pl)}
    if ch_disp is not None:
        td, vd = window(ch_disp)
        # baseline: the displacement before the first wheel arrives
        ok = np.isfinite(vd)
        base = np.nanmedian(vd[ok][: max(1, ok.sum() // 20)]) if ok.any() else 0.0
        series["sleeper_displacement_m"] = (td, vd - base)
    depth = math.nan
    if ch_acc is not None:
        series["ballast_acceleration_m_s2"] = window(ch_acc)
        if "depth_m" in sensors:
            depth = float(sensors.loc[ch_acc, "depth_m"])
    # one time base: the finest of the channels (acceleration is usually
    # logged fastest); the others are interpolated onto it
    base_t = min((v[0] for v in series.values()), key=lambda a: float(np.median(np.diff(a)))
                 if len(a) > 1 else np.inf)
    meas = xr.Dataset(coords={"time": ("time", base_t, {"units": "s"})})
    units = {"rail_seat_load_N": "N", "sleeper_displacement_m": "m",
             "ballast_acceleration_m_s2": "m s-2"}
    for name, (tt, vv) in series.items():
        ok = np.isfinite(vv)
        vals = np.interp(base_t, tt[ok], vv[ok], left=np.nan, right=np.nan) if ok.sum() > 1 \
            else np.full(base_t.shape, np.nan)
        meas[name] = ("time", vals, {"units": units[name]})
    wheel_times = None
    if "passages" in getattr(tree, "children", {}):
        ds = tree["passages"].ds
        if "axle_time_s" in ds:
            da = ds["axle_time_s"].sel(passage=passage)
            lab_dim = [d for d in da.dims if d != "axle"]
            if lab_dim:
                labels = [str(v) for v in da[lab_dim[0]].values]
                if str(sleeper) in labels:
                    wt = np.asarray(da.isel({lab_dim[0]: labels.index(str(sleeper))}).values, float)
                    wheel_times = np.sort(wt[np.isfinite(wt)]) - t_start
    if wheel_times is None or len(wheel_times) == 0:
        wheel_times = wheel_times_from_load(tl, pl)
    return {"load_time_s": tl, "load_N": pl, "measured": meas, "wheel_times_s": wheel_times,
            "accelerometer_depth_m": depth,
            "channels": {"rail_seat_load": ch_load, "displacement": ch_disp, "acceleration": ch_acc}}
