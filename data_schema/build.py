"""Builders of the small groups of a campaign as :class:`xarray.Dataset`.

Each builder takes plain Python/NumPy values in SI units and returns the
group exactly as the layout wants it, so that every writer (the ingest,
passage detection, tests) produces the same names, dtypes and attributes.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .layout import (
    CHANNEL_COORD_ATTRS, CHANNEL_COORDS, DIRECTION_FLAG_MEANINGS, DIRECTION_FLAG_VALUES, PASSAGE_SOURCES, PASSAGES,
    PROVENANCE, QUALITY, QUANTITY_UNITS, SENSORS, TABLE_LONG_NAMES, VEHICLES, channel_coord_name,
)


def _text(values):
    out = [str(v) for v in values]
    # an empty object array would be written as float; give it a text dtype
    return np.asarray(out, dtype=object) if out else np.asarray([], dtype="<U1")


def _floats(values, n):
    if values is None:
        return np.full(n, np.nan)
    return np.asarray([np.nan if v is None else float(v) for v in values], dtype=float)


def describe(ds: xr.Dataset, group: str) -> xr.Dataset:
    """``ds`` with the layout's ``long_name`` on every variable of ``group`` that
    lacks one, and CF flags on ``/passages/direction`` (so a dataset built
    elsewhere, e.g. by passage detection, reads as the layout says)."""
    words = TABLE_LONG_NAMES.get(group, {})
    for name in ds.variables:
        if name in words and "long_name" not in ds[name].attrs:
            ds[name].attrs["long_name"] = words[name]
    if group == PASSAGES and "direction" in ds.variables:
        d = ds["direction"]
        d.attrs["flag_values"] = np.asarray(DIRECTION_FLAG_VALUES, dtype=d.dtype)
        d.attrs["flag_meanings"] = DIRECTION_FLAG_MEANINGS
    return ds


def channel_coordinates(channel, quantity, sleeper, side, x_m, y_m, depth_m=None) -> dict:
    """``{variable name: (value, attrs)}``: the CF scalar coordinates saying
    where ``channel`` sits (positions in m, ``depth_m`` below the sleeper
    bottom, left out where NaN or None: the sensor is on the sleeper)."""
    values = {"x_m": float(x_m), "y_m": float(y_m), "depth_m": None if depth_m is None else float(depth_m),
              "sleeper": str(sleeper), "side": str(side), "quantity": str(quantity)}
    return {channel_coord_name(channel, k): (values[k], dict(CHANNEL_COORD_ATTRS[k])) for k in CHANNEL_COORDS
            if not (k == "depth_m" and (values[k] is None or values[k] != values[k]))}


def sensors_dataset(channel, quantity, raw_unit, sleeper, x_m, y_m, side, depth_m=None,
                    gain=None, offset=None, stream=None, status=None, missing_fraction=None):
    """The ``/sensors`` group: one row per channel.

    Parameters are sequences of equal length.  ``units`` is derived from
    ``quantity`` (``m``, ``m s-2``, ``N``); positions in m; ``depth_m`` NaN
    where none; ``gain``/``offset`` as calibrated (physical = gain*raw+offset
    in ``raw_unit``); ``missing_fraction`` in [0, 1].
    """
    n = len(channel)
    ds = xr.Dataset(coords={"channel": ("channel", _text(channel))})
    ds["quantity"] = ("channel", _text(quantity))
    ds["units"] = ("channel", _text(QUANTITY_UNITS.get(q, "") for q in quantity))
    ds["raw_unit"] = ("channel", _text(raw_unit))
    ds["sleeper"] = ("channel", _text(sleeper))
    ds["x_m"] = ("channel", _floats(x_m, n), {"units": "m", "long_name": "position along the track"})
    ds["y_m"] = ("channel", _floats(y_m, n), {"units": "m", "long_name": "lateral position from the track centre line"})
    ds["side"] = ("channel", _text(side))
    ds["depth_m"] = ("channel", _floats(depth_m, n), {"units": "m", "long_name": "depth below sleeper bottom"})
    ds["gain"] = ("channel", _floats(gain if gain is not None else [1.0] * n, n), {"units": "1"})
    ds["offset"] = ("channel", _floats(offset if offset is not None else [0.0] * n, n),
                    {"long_name": "calibration offset in raw_unit"})
    ds["stream"] = ("channel", _text(stream if stream is not None else [""] * n))
    ds["status"] = ("channel", _text(status if status is not None else ["ok"] * n))
    ds["missing_fraction"] = ("channel", _floats(missing_fraction if missing_fraction is not None else [0.0] * n, n),
                              {"units": "1"})
    return describe(ds, SENSORS)


def vehicles_dataset(vehicles):
    """The ``/vehicles`` group from ``{name: mapping}``.

    Each mapping holds ``axle_positions_m`` (from the first axle, m),
    ``axle_load_N`` (N), ``front_overhang_m`` and ``length_m`` (m).
    Positions are NaN padded to the longest vehicle along ``axle_slot``.
    """
    names = list(vehicles)
    n_slot = max([len(vehicles[k]["axle_positions_m"]) for k in names] or [0])
    pos = np.full((len(names), n_slot), np.nan)
    for i, k in enumerate(names):
        p = vehicles[k]["axle_positions_m"]
        pos[i, : len(p)] = p
    ds = xr.Dataset(coords={"vehicle": ("vehicle", _text(names))})
    ds["axle_positions_m"] = (("vehicle", "axle_slot"), pos,
                              {"units": "m", "long_name": "axle position behind the vehicle's first axle"})
    ds["n_axles"] = ("vehicle", np.asarray([len(vehicles[k]["axle_positions_m"]) for k in names], dtype=np.int32))
    ds["axle_load"] = ("vehicle", np.asarray([float(vehicles[k]["axle_load_N"]) for k in names], dtype=float),
                       {"units": "N", "long_name": "nominal static axle load"})
    ds["front_overhang_m"] = ("vehicle", np.asarray([float(vehicles[k]["front_overhang_m"]) for k in names], dtype=float),
                              {"units": "m", "long_name": "front coupler face to first axle"})
    ds["length_m"] = ("vehicle", np.asarray([float(vehicles[k]["length_m"]) for k in names], dtype=float),
                      {"units": "m", "long_name": "length over couplers"})
    return describe(ds, VEHICLES)


def passages_dataset(passage, t_start_s, t_end_s, consist, direction, *, source, speed_kmh_crew=None,
                     speed_mps=None, axle_time_s=None, axle_vehicle=None, axle_offset_m=None,
                     sleeper_label=None):
    """The ``/passages`` group.

    Per passage: window ``t_start_s`` < ``t_end_s`` [s since start], ``consist``
    text, ``direction`` +1/-1, ``speed_kmh_crew`` (crew's reading, NaN when
    none), ``speed_mps`` (from the data, NaN when not known), ``source``
    (``crew`` or ``data``; one value or one per passage).

    Per axle, optional, shapes (passage, axle[, sleeper_label]), NaN/"" padded:
    ``axle_time_s`` time the axle is above each instrumented sleeper [s],
    ``axle_vehicle`` vehicle type name, ``axle_offset_m`` distance behind the
    train's first axle [m].  ``sleeper_label`` names the last dimension of
    ``axle_time_s``.
    """
    n = len(passage)
    if isinstance(source, str):
        source = [source] * n
    for s in source:
        if s not in PASSAGE_SOURCES:
            raise ValueError(f"passage source {s!r} is not one of {', '.join(PASSAGE_SOURCES)}")
    ds = xr.Dataset(coords={"passage": ("passage", _text(passage))})
    ds["t_start_s"] = ("passage", _floats(t_start_s, n), {"units": "s", "long_name": "start of the window holding the train"})
    ds["t_end_s"] = ("passage", _floats(t_end_s, n), {"units": "s", "long_name": "end of the window holding the train"})
    ds["consist"] = ("passage", _text(consist))
    ds["direction"] = ("passage", np.asarray(direction, dtype=np.int8).reshape(n),
                       {"long_name": "+1 toward increasing x_m, -1 the other way"})
    ds["speed_kmh_crew"] = ("passage", _floats(speed_kmh_crew, n), {"units": "km h-1", "long_name": "crew's nominal speed"})
    ds["speed_mps"] = ("passage", _floats(speed_mps, n), {"units": "m s-1", "long_name": "speed found from the data"})
    ds["source"] = ("passage", _text(source))
    if axle_offset_m is not None:
        off = np.asarray(axle_offset_m, dtype=float)
        ds["axle_offset_m"] = (("passage", "axle"), off.reshape(n, -1),
                               {"units": "m", "long_name": "distance of the axle behind the train's first axle"})
    if axle_vehicle is not None:
        veh = np.asarray(axle_vehicle, dtype=object)
        ds["axle_vehicle"] = (("passage", "axle"), veh.reshape(n, -1))
    if axle_time_s is not None:
        at = np.asarray(axle_time_s, dtype=float)
        labels = _text(sleeper_label if sleeper_label is not None else range(at.shape[-1]))
        ds = ds.assign_coords(sleeper_label=("sleeper_label", labels))
        ds["axle_time_s"] = (("passage", "axle", "sleeper_label"), at.reshape(n, -1, labels.size),
                             {"units": "s", "long_name": "time the axle is above the sleeper"})
    return describe(ds, PASSAGES)


def provenance_dataset(path, sha256, size_bytes, fmt):
    """The ``/provenance`` group: one row per source file (path relative to the campaign folder)."""
    ds = xr.Dataset(coords={"source_file": ("source_file", np.arange(len(path), dtype=np.int32))})
    ds["path"] = ("source_file", _text(path))
    ds["sha256"] = ("source_file", _text(sha256))
    ds["size_bytes"] = ("source_file", np.asarray(size_bytes, dtype=np.int64), {"units": "byte"})
    ds["format"] = ("source_file", _text(fmt))
    return describe(ds, PROVENANCE)


def quality_dataset(findings):
    """The ``/quality`` group from a list of mappings with keys
    ``channel``, ``stream``, ``kind``, ``t_start_s``, ``t_end_s``, ``detail``
    and ``file`` (the log file, relative to the campaign folder, "" where the
    finding is of no one file; times in s since start; NaN where the finding
    has no time span)."""
    n = len(findings)
    ds = xr.Dataset(coords={"finding": ("finding", np.arange(n, dtype=np.int32))})
    for key in ("channel", "stream", "kind", "detail", "file"):
        ds[key] = ("finding", _text(f.get(key, "") for f in findings))
    for key in ("t_start_s", "t_end_s"):
        ds[key] = ("finding", _floats([f.get(key) for f in findings], n), {"units": "s"})
    return describe(ds, QUALITY)
