"""Simulated against measured: per-wheel peaks, peak errors and RMSE (Section 4.2.2).

The paper compares the ballast acceleration peak under each wheel (test
0.73-0.79 g, simulation 0.69-0.76 g, differences 2.7-8.0 %, mean 4.65 %)
and the sleeper displacement history.  Here, per wheel ``w``::

    d_w = 100 (max|a_sim| - max|a_test|) / max|a_test|   (%, over the wheel's window)
    e_u = 100 (max u_sim - max u_test) / max u_test       (%, sleeper displacement)
    RMSE = sqrt(mean((u_sim - u_test)^2))                 (m, on the measured clock)

A wheel's window runs from midway to the previous wheel to midway to the
next one.
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from loadshare.dem.load_history import wheel_times_from_load
from loadshare.errors import InputError

G0 = 9.80665  # m/s^2, one g (standard gravity) for reporting peaks


def lowpass(t, y, fc):
    if fc is None or len(y) < 16:
        return np.asarray(y, dtype=float)
    from scipy.signal import butter, sosfiltfilt

    dt = float(np.median(np.diff(t)))
    nyq = 0.5 / dt
    if fc >= nyq:
        return np.asarray(y, dtype=float)
    sos = butter(4, fc / nyq, output="sos")
    return sosfiltfilt(sos, np.asarray(y, dtype=float))



def _get(obj, name):
    if isinstance(obj, xr.Dataset):
        return obj[name].values if name in obj else None
    return None if obj.get(name) is None else np.asarray(obj[name], dtype=float)


def _times(obj):
    if isinstance(obj, xr.Dataset):
        return np.asarray(obj["time"].values, dtype=float)
    return np.asarray(obj["time"], dtype=float)


def _per_wheel_peaks(t, a, wheel_times):
    if len(wheel_times) == 0 or len(t) == 0:
        return np.array([])
    wt = np.sort(np.asarray(wheel_times, dtype=float))
    mids = 0.5 * (wt[1:] + wt[:-1])
    spacing = float(np.median(np.diff(wt))) if len(wt) > 1 else (t[-1] - t[0])
    edges = np.concatenate([[wt[0] - 0.5 * spacing], mids, [wt[-1] + 0.5 * spacing]])
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (t >= lo) & (t < hi)
        out.append(float(np.max(np.abs(a[m]))) / G0 if np.any(m) else np.nan)
    return np.array(out)


def compare(measured, simulated, *, wheel_times_s=None, lowpass_hz="auto") -> dict:
    """Errors of a simulated ballast-bed response against a measured one.

    Parameters
    ----------
    measured, simulated : xarray.Dataset or dict
        With ``time`` (s, same origin) and any of ``sleeper_displacement_m``
        (positive downward) and ``ballast_acceleration_m_s2``.  The
        comparison uses the time span common to both; the simulated
        histories are interpolated to the measured times.
    wheel_times_s : array, optional
        Times of the wheels over the sleeper (s); default: the peaks of the
        simulated ``rail_seat_load_N`` (or of the measured one).
    lowpass_hz : float, None or "auto"
        Low-pass applied to the measured acceleration before its peaks are
        taken; "auto" uses the simulated acceleration's ``lowpass_hz``
        attribute so both pass the same band.

    Returns
    -------
    dict (displacements in mm, accelerations in g, differences in %):
    ``peak_displacement_measured_mm``, ``peak_displacement_simulated_mm``,
    ``peak_displacement_error_mm``, ``peak_displacement_error_pct``,
    ``displacement_rmse_mm``, ``acceleration_peaks_measured_g`` and
    ``..._simulated_g`` (one per wheel), ``acceleration_peak_diff_pct``
    (per wheel, (sim - test) / test), its ``_min``, ``_max`` and ``_mean``
    of the absolute values (the paper: 2.7 %, 8.0 %, 4.65 %), the ranges
    ``acceleration_measured_range_g`` / ``acceleration_simulated_range_g``,
    ``n_wheels`` and the compared window ``t_start_s``, ``t_end_s``.
    """
    tm = _times(measured)
    ts = _times(simulated)
    if tm.size < 2 or ts.size < 2:
        raise InputError("need at least two samples in both histories", key="time")
    t0 = max(tm[0], ts[0])
    t1 = min(tm[-1], ts[-1])
    if not t1 > t0:
        raise InputError(f"measured ({tm[0]:.3f}-{tm[-1]:.3f} s) and simulated "
                         f"({ts[0]:.3f}-{ts[-1]:.3f} s) histories do not overlap", key="time")
    win = (tm >= t0) & (tm <= t1)
    out: dict = {"t_start_s": float(t0), "t_end_s": float(t1)}

    dm, dsim = _get(measured, "sleeper_displacement_m"), _get(simulated, "sleeper_displacement_m")
    if dm is not None and dsim is not None:
        dmw = np.asarray(dm, dtype=float)[win]
        dsw = np.interp(tm[win], ts, np.asarray(dsim, dtype=float))
        ok = np.isfinite(dmw)
        if np.any(ok):
            pm, ps = float(np.max(dmw[ok])), float(np.max(dsw[ok]))
            out.update({
                "peak_displacement_measured_mm": 1e3 * pm,
                "peak_displacement_simulated_mm": 1e3 * ps,
                "peak_displacement_error_mm": 1e3 * (ps - pm),
                "peak_displacement_error_pct": 100.0 * (ps - pm) / pm if pm != 0 else math.nan,
                "displacement_rmse_mm": 1e3 * float(np.sqrt(np.mean((dsw[ok] - dmw[ok]) ** 2))),
            })

    am, asim = _get(measured, "ballast_acceleration_m_s2"), _get(simulated, "ballast_acceleration_m_s2")
    if am is not None and asim is not None:
        if lowpass_hz == "auto":
            lowpass_hz = None
            if isinstance(simulated, xr.Dataset):
                lp = simulated["ballast_acceleration_m_s2"].attrs.get("lowpass_hz")
                lowpass_hz = None if lp is None or not np.isfinite(lp) else float(lp)
        amw_full = np.asarray(am, dtype=float)
        finite = np.isfinite(amw_full)
        amw_full = np.where(finite, amw_full, 0.0)
        amw_full = lowpass(tm, amw_full - np.median(amw_full[finite]) if np.any(finite)
                            else amw_full, lowpass_hz)
        wt = wheel_times_s
        if wt is None:
            for src in (simulated, measured):
                load = _get(src, "rail_seat_load_N")
                if load is not None:
                    wt = wheel_times_from_load(_times(src), load)
                    break
        if wt is None:
            raise InputError("no wheel times and no rail_seat_load_N to find them", key="wheel_times_s")
        wt = np.asarray(wt, dtype=float)
        wt = wt[(wt >= t0) & (wt <= t1)]
        sm = (ts >= t0) & (ts <= t1)
        pk_m = _per_wheel_peaks(tm[win], amw_full[win], wt)
        pk_s = _per_wheel_peaks(ts[sm], np.asarray(asim, dtype=float)[sm], wt)
        with np.errstate(divide="ignore", invalid="ignore"):
            diff = 100.0 * (pk_s - pk_m) / pk_m
        good = np.isfinite(diff)
        out.update({
            "n_wheels": int(len(wt)),
            "wheel_times_s": [float(v) for v in wt],
            "acceleration_peaks_measured_g": [float(v) for v in pk_m],
            "acceleration_peaks_simulated_g": [float(v) for v in pk_s],
            "acceleration_peak_diff_pct": [float(v) for v in diff],
        })
        if np.any(good):
            ad = np.abs(diff[good])
            out.update({
                "acceleration_peak_diff_pct_min": float(ad.min()),
                "acceleration_peak_diff_pct_max": float(ad.max()),
                "acceleration_peak_diff_pct_mean": float(ad.mean()),
                "acceleration_measured_range_g": [float(np.nanmin(pk_m)), float(np.nanmax(pk_m))],
                "acceleration_simulated_range_g": [float(np.nanmin(pk_s)), float(np.nanmax(pk_s))],
            })
    return out


def format_comparison(c: dict) -> str:
    """The comparison as the paper words it (a few lines of text)."""
    lines = []
    if "peak_displacement_measured_mm" in c:
        lines.append(f"sleeper displacement: peak test {c['peak_displacement_measured_mm']:.3f} mm, "
                     f"simulation {c['peak_displacement_simulated_mm']:.3f} mm "
                     f"({c['peak_displacement_error_pct']:+.1f} %), RMSE "
                     f"{c['displacement_rmse_mm']:.3f} mm")
    if "acceleration_measured_range_g" in c:
        m, s = c["acceleration_measured_range_g"], c["acceleration_simulated_range_g"]
        lines.append(f"ballast acceleration over {c['n_wheels']} wheels: test {m[0]:.2f}-{m[1]:.2f} g, "
                     f"simulation {s[0]:.2f}-{s[1]:.2f} g; difference "
                     f"{c['acceleration_peak_diff_pct_min']:.1f}-{c['acceleration_peak_diff_pct_max']:.1f} %, "
                     f"mean {c['acceleration_peak_diff_pct_mean']:.2f} %")
    return "\n".join(lines)


def overlay_figure(panels, path) -> None:
    """Fig. 16-like overlay: per panel (title, measured, simulated, wheel
    times), sleeper displacement (mm, downward) and ballast acceleration (g),
    test against simulation; one column per panel (e.g. clean and sandy)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from loadshare.atomic import atomic_path

    fig, ax = plt.subplots(2, len(panels), figsize=(6 * len(panels), 6), squeeze=False, sharex="col")
    for col, (title, meas, sim, wheels) in enumerate(panels):
        a0, a1 = ax[0, col], ax[1, col]
        a0.plot(meas["time"], 1e3 * meas["sleeper_displacement_m"], color="k", label="test")
        a0.plot(sim["time"], 1e3 * sim["sleeper_displacement_m"], color="C3", label="simulation")
        a0.invert_yaxis()
        a0.set_ylabel("sleeper displacement (mm)")
        a0.set_title(title)
        a0.legend()
        am = meas["ballast_acceleration_m_s2"].values
        lp = sim["ballast_acceleration_m_s2"].attrs.get("lowpass_hz", np.nan)
        am = lowpass(meas["time"].values, np.nan_to_num(am - np.nanmedian(am)),
                     None if not np.isfinite(lp) else float(lp))
        a1.plot(meas["time"], am / G0, color="k", lw=0.7, label="test")
        a1.plot(sim["time"], sim["ballast_acceleration_m_s2"] / G0, color="C3", lw=0.8,
                label="simulation")
        for w in wheels:
            a1.axvline(w, color="0.8", lw=0.5)
        a1.set_ylabel("ballast acceleration (g)")
        a1.set_xlabel("time (s)")
        a1.legend()
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
