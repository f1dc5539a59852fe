"""``loadshare.dem.validate``: one sleeper and passage of a campaign through a DEM ballast bed.

A thin layer over :mod:`loadshare.dem.sphere_slice`: the measured rail-seat load
of the sleeper during the passage drives
:func:`~loadshare.dem.sphere_slice.simulate_ballast_bed`, and
:func:`~loadshare.dem.validation.compare` sets the simulated sleeper
displacement and ballast acceleration against the measured ones.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from loadshare.errors import InputError
from loadshare.results import ResultMixin, plain, tidy_frame, tidy_row


@dataclass(frozen=True)
class DemValidation(ResultMixin):
    """The comparison (mm, g, % as :func:`~loadshare.dem.validation.compare` gives
    it) and the simulated and measured histories on one clock [s]."""

    passage: str
    sleeper: str
    comparison: dict
    simulated: xr.Dataset
    measured: xr.Dataset

    def to_dict(self) -> dict[str, Any]:
        return plain({"passage": self.passage, "sleeper": self.sleeper, **self.comparison})

    def to_dataframe(self) -> pd.DataFrame:
        """Every number of the comparison; per-wheel lists become rows with ``axle`` the wheel."""
        rows = []
        for k, v in self.comparison.items():
            unit = next((u for u in ("mm", "pct", "g", "s") if k.endswith("_" + u)), "")
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                rows.append(tidy_row(k, v, unit, passage=self.passage, sleeper=self.sleeper, estimate="dem"))
            elif isinstance(v, list) and k.endswith(("_g", "_pct")) and "range" not in k:
                rows += [tidy_row(k, x, unit, passage=self.passage, axle=i, sleeper=self.sleeper, estimate="dem")
                         for i, x in enumerate(v)]
        return tidy_frame(rows)

    def to_xarray(self) -> xr.Dataset:
        """The simulated histories (``simulated_*``) beside the measured ones (``measured_*``)."""
        sim = self.simulated.rename({v: f"simulated_{v}" for v in self.simulated.data_vars})
        meas = self.measured.rename({v: f"measured_{v}" for v in self.measured.data_vars})
        return xr.merge([sim, meas.interp(time=sim["time"])], compat="override", combine_attrs="drop")


def validate(campaign, sleeper: str, passage: str, *, side: str | None = None, duration_s: float = 0.3,
             start_s: float | None = None, band="auto", keep_load_noise: bool = False,
             **bed: Any) -> DemValidation:
    """Drive a ballast bed with the measured rail-seat load of ``sleeper`` during ``passage``.

    The simulated window is ``duration_s`` [s] from ``start_s`` (seconds
    into the passage; default 0.1 s before the load first exceeds a tenth
    of its peak).  The load drives the bed with its noise power taken out
    (as logged with ``keep_load_noise``), and the accelerations are
    compared below ``band`` [Hz], by default the band in which the load
    carries force above its noise
    (:func:`~loadshare.dem.load_history.prepared_load`; the comparison's
    ``acceleration_band``).  ``bed``: fields of
    :class:`~loadshare.dem.sphere_slice.BallastBedConfig` (grain size, contact
    stiffness, ...; SI units).
    """
    from loadshare.api import opened
    from loadshare.dem.load_history import passage_histories, prepared_load
    from loadshare.dem.sphere_slice import BallastBedConfig, simulate_ballast_bed
    from loadshare.dem.validation import compare

    known = {f.name for f in dataclasses.fields(BallastBedConfig)}
    bad = sorted(set(bed) - known)
    if bad:
        raise InputError(f"unknown ballast bed setting(s) {', '.join(bad)}", key=bad[0])
    with opened(campaign) as c:
        h = passage_histories(c.tree, sleeper, passage, side=side)
    t, p = h["load_time_s"], h["load_N"]
    if start_s is None:
        up = np.flatnonzero(p > 0.1 * np.nanmax(p))
        start_s = max(float(t[0]), (float(t[up[0]]) if up.size else float(t[0])) - 0.1)
    m = (t >= start_s) & (t <= start_s + duration_s)
    if m.sum() < 2:
        raise InputError(f"no rail-seat load samples in {start_s:.3f}-{start_s + duration_s:.3f} s of the passage",
                         key="start_s")
    if np.isfinite(h["accelerometer_depth_m"]):
        bed.setdefault("accelerometer_depth_m", float(h["accelerometer_depth_m"]))
    bed.setdefault("max_duration_s", duration_s)
    bed.setdefault("progress", False)
    drive, b = prepared_load(h, m, band=band, keep_noise=keep_load_noise,
                             sample_rate_hz=bed.get("sample_rate_hz", BallastBedConfig.sample_rate_hz))
    bed.setdefault("accel_lowpass_hz", b["upper_hz"])
    sim = simulate_ballast_bed(t[m], drive, BallastBedConfig(**bed))
    t0 = float(t[m][0])
    meas = h["measured"].assign_coords(time=h["measured"]["time"].values - t0)
    meas = meas.sel(time=slice(0.0, float(sim["time"].values[-1])))
    comp = compare(meas, sim, wheel_times_s=np.asarray(h["wheel_times_s"], float) - t0)
    comp["channels"] = h["channels"]
    comp["acceleration_band"] = b
    return DemValidation(str(passage), str(sleeper), comp, sim, meas)
