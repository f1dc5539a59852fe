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



def signal_band_hz(t, load, quiet_load, *, snr: float = 2.0, cap_hz: float | None = None,
                   lowest_hz: float = 10.0) -> dict:
    """The band in which a measured load history carries force, not noise.

    The DEM is driven by the measured rail-seat load, so above the
    frequency where the load cell's record is its own noise the model is
    shaken by the sensor, and a comparison of accelerations there
    validates nothing.  With ``S(f)`` the power spectral density (Welch)
    of ``load`` (N, on ``t``, s) and ``N(f)`` that of ``quiet_load`` (the
    same channel with no wheel near: its noise), both averaged over
    third-octave bands from ``lowest_hz``, the upper edge is the top of
    the highest band with ``S > snr N``, at most ``cap_hz`` (default 0.8
    of the record's Nyquist frequency).

    Returns ``{"upper_hz", "cap_hz", "bands": [(centre_hz, S/N), ...]}``;
    ``upper_hz`` is None when the quiet record is shorter than 64 samples
    or no band clears ``snr``.
    """
    t = np.asarray(t, float)
    fs = 1.0 / float(np.median(np.diff(t)))
    cap = 0.8 * 0.5 * fs if cap_hz is None else min(float(cap_hz), 0.8 * 0.5 * fs)
    out = {"upper_hz": None, "cap_hz": float(cap), "bands": []}
    spectra = _load_and_noise_psd(fs, load, quiet_load)
    if spectra is None:
        return out
    f, s_load, s_noise = spectra
    centre = lowest_hz
    while centre * 2 ** (1 / 6) <= cap:
        lo, hi = centre * 2 ** (-1 / 6), centre * 2 ** (1 / 6)
        m = (f >= lo) & (f < hi)
        if np.any(m) and np.mean(s_noise[m]) > 0:
            ratio = float(np.mean(s_load[m]) / np.mean(s_noise[m]))
            out["bands"].append((float(centre), ratio))
            if ratio > snr:
                out["upper_hz"] = float(min(hi, cap))
        centre *= 2 ** (1 / 3)
    return out


def _load_and_noise_psd(fs, load, quiet_load):
    """Welch PSDs (N^2/Hz) of a load record and of its quiet (noise) record
    on one frequency grid, or None when either is under 64 samples."""
    from scipy.signal import welch

    quiet = np.asarray(quiet_load, float)
    quiet = quiet[np.isfinite(quiet)]
    load = np.asarray(load, float)
    load = load[np.isfinite(load)]
    if quiet.size < 64 or load.size < 64:
        return None
    n = int(min(256, quiet.size // 2, load.size // 2))
    f, s_load = welch(load - load.mean(), fs, nperseg=n)
    _, s_noise = welch(quiet - quiet.mean(), fs, nperseg=n)
    return f, s_load, s_noise


def without_noise(t, load, quiet_load, *, keep_below_hz: float = 20.0):
    """A measured load history (N, on equally spaced ``t``, s) with its
    sensor noise taken out, for driving a model with it.

    A load cell's noise is no force on the sleeper, yet fed to the DEM it
    shakes the bed as a force would (white noise of a few hundred newtons
    excites the stones' contact modes at 100-300 Hz).  Power spectral
    subtraction: with ``S(f)`` the PSD of the record and ``N(f)`` that of
    ``quiet_load`` (the channel with no wheel near), each Fourier
    component above ``keep_below_hz`` is scaled by

        g(f) = sqrt(max(0, 1 - N(f) / S(f)))

    so that the expected power left at ``f`` is the signal's, ``S - N``
    (unbiased in power, where a Wiener filter would shrink the signal by
    ``1 - N/S``).  The part below ``keep_below_hz`` (the quasi-static
    wheel load, signal-to-noise in the thousands) passes untouched; the
    gain acts on the rest, so the large slow load leaks nothing through
    the window's edges.  Returns the record unchanged when the quiet
    record is under 64 samples."""
    from loadshare.dem.validation import lowpass

    t = np.asarray(t, float)
    load = np.asarray(load, float)
    fs = 1.0 / float(np.median(np.diff(t)))
    spectra = _load_and_noise_psd(fs, load, quiet_load)
    if spectra is None or load.size < 16:
        return load.copy()
    f, s_load, s_noise = spectra
    # a five-bin running mean steadies the ratio where N is close to S
    box = np.ones(5) / 5.0
    s_load, s_noise = (np.convolve(v, box, mode="same") for v in (s_load, s_noise))
    slow = lowpass(t, load, keep_below_hz)
    fast = load - slow
    freq = np.fft.rfftfreq(load.size, 1.0 / fs)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.interp(freq, f, s_noise) / np.interp(freq, f, s_load)
    gain = np.sqrt(np.clip(1.0 - np.nan_to_num(ratio, nan=1.0), 0.0, 1.0))
    return slow + np.fft.irfft(np.fft.rfft(fast) * gain, n=load.size)


def quiet_load(t, load, wheel_times, *, before_s: float = 0.25):
    """The rail-seat load record with no wheel near: the samples more than
    ``before_s`` before the first wheel (a wheel loads a sleeper from about
    1.5 m away, 0.12 s at 45 km/h).  Its spread is the load cell's noise."""
    wt = np.asarray(wheel_times, float)
    first = float(wt[0]) if wt.size else float(t[0])
    return np.asarray(load, float)[np.asarray(t, float) < first - before_s]


def acceleration_band(text, t, load, window, quiet, *, sample_rate_hz: float, fallback_hz: float = 200.0,
                      key: str = "band") -> dict:
    """The upper frequency (Hz) of the acceleration comparison for one passage:
    ``text`` a number, or "auto" for :func:`signal_band_hz` of the load in
    ``window`` against its ``quiet`` record (:func:`quiet_load`), at most
    0.8 of the Nyquist frequency of the DEM's histories, sampled at
    ``sample_rate_hz``.  With no quiet record, or no band above the noise,
    ``fallback_hz``.  Returns ``{"upper_hz", "why", ...}``; a bad ``text``
    is an InputError on ``key``."""
    if str(text).strip().lower() != "auto":
        try:
            hz = float(text)
        except ValueError:
            raise InputError(f"must be a frequency in Hz or 'auto', got {text!r}", key=key) from None
        if not hz > 0:
            raise InputError(f"must be positive, got {text!r}", key=key)
        return {"upper_hz": hz, "why": "given"}
    b = signal_band_hz(t[window], load[window], quiet, cap_hz=0.4 * sample_rate_hz)
    if b["upper_hz"] is None:
        return dict(b, upper_hz=fallback_hz,
                    why=f"the load's noise could not be measured ({quiet.size} quiet samples); default")
    return dict(b, why=f"the load's signal is above twice its noise up to there; "
                       f"{quiet.size} quiet samples before the first wheel")


def prepared_load(histories: dict, window, *, band="auto", keep_noise: bool = False,
                  sample_rate_hz: float, key: str = "band"):
    """The force history that drives the DEM, and the band of the comparison.

    ``histories`` from :func:`passage_histories`, ``window`` a mask of its
    load samples.  Returns ``(load_N, band)``: the load in the window with
    its noise power taken out (:func:`without_noise` against
    :func:`quiet_load`; as logged with ``keep_noise``), and
    :func:`acceleration_band` of ``band``."""
    t, p = histories["load_time_s"], histories["load_N"]
    quiet = quiet_load(t, p, histories["wheel_times_s"])
    b = acceleration_band(band, t, p, window, quiet, sample_rate_hz=sample_rate_hz, key=key)
    drive = np.asarray(p[window], float) if keep_noise else without_noise(t[window], p[window], quiet)
    return drive, b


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
