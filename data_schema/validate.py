"""Checks that a campaign follows the layout; every problem at once.

Each :class:`Problem` names the variable (``/sensors/quantity[SDL1]``) and
what is wrong with it, so a user or a test sees everything in one pass.
Large signal arrays are checked slice by slice so that validation of a
campaign larger than memory stays within memory.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from datetime import datetime

import numpy as np
import xarray as xr

from .layout import (
    CHANNEL_COORDS, PASSAGE_AXLE_VARS, PASSAGE_SOURCES, PASSAGE_VARS, PASSAGES, PROVENANCE, PROVENANCE_VARS,
    QUALITY, QUALITY_KINDS, QUALITY_VARS, QUANTITY_UNITS, REQUIRED_ROOT_ATTRS, SENSOR_VARS, SENSORS, SIDES,
    SIGNALS, STATUSES, VEHICLE_VARS, VEHICLES, channel_coord_name,
)

_SLICE = 1 << 20
_TERM = re.compile(r"^\s*([A-Za-z0-9_.\-]+)\s*(?:\*\s*(\d+))?\s*$")
_HEX64 = re.compile(r"^[0-9a-f]{64}$")


@dataclass(frozen=True)
class Problem:
    """One thing wrong: ``where`` is a variable or attribute path, ``what`` the fault."""

    where: str
    what: str

    def __str__(self):
        return f"{self.where}: {self.what}"


def _values(da):
    return np.asarray(da.values)


def _consist_names(text):
    names = []
    for term in str(text).split("+"):
        m = _TERM.match(term)
        if not m:
            return None
        names.append(m.group(1))
    return names


def _check_vars(ds, group, names, out):
    ok = True
    for v in names:
        if v not in ds.variables:
            out.append(Problem(f"/{group}/{v}", "missing"))
            ok = False
    return ok


def _check_root(tree, out):
    attrs = tree.attrs
    for key in REQUIRED_ROOT_ATTRS:
        if key not in attrs:
            out.append(Problem(f"/@{key}", "missing root attribute"))
    if "Conventions" in attrs and not str(attrs["Conventions"]).startswith("CF-"):
        out.append(Problem("/@Conventions", f"{attrs['Conventions']!r} is not a CF convention"))
    if "start_time" in attrs:
        try:
            datetime.fromisoformat(str(attrs["start_time"]))
        except ValueError:
            out.append(Problem("/@start_time", f"{attrs['start_time']!r} is not ISO 8601"))
    if "track_sleeper_spacing_m" in attrs:
        try:
            s = float(attrs["track_sleeper_spacing_m"])
        except (TypeError, ValueError):
            s = float("nan")
        if not (np.isfinite(s) and s > 0):
            out.append(Problem("/@track_sleeper_spacing_m", f"{attrs['track_sleeper_spacing_m']!r} is not a positive length"))
    if "manifest_json" in attrs:
        try:
            json.loads(str(attrs["manifest_json"]))
        except ValueError:
            out.append(Problem("/@manifest_json", "is not valid JSON"))


def _check_sensors(tree, out):
    if SENSORS not in tree.children:
        out.append(Problem(f"/{SENSORS}", "group missing"))
        return None
    ds = tree[SENSORS].ds
    if "channel" not in ds.dims:
        out.append(Problem(f"/{SENSORS}", "has no dimension 'channel'"))
        return None
    if not _check_vars(ds, SENSORS, SENSOR_VARS, out):
        return None
    ch = [str(c) for c in _values(ds["channel"])]
    seen = set()
    for c in ch:
        if c in seen:
            out.append(Problem(f"/{SENSORS}/channel[{c}]", "duplicate channel name"))
        seen.add(c)
    q = _values(ds["quantity"])
    u = _values(ds["units"])
    side = _values(ds["side"])
    status = _values(ds["status"])
    x = _values(ds["x_m"]).astype(float)
    y = _values(ds["y_m"]).astype(float)
    mf = _values(ds["missing_fraction"]).astype(float)
    gain = _values(ds["gain"]).astype(float)
    for i, c in enumerate(ch):
        if q[i] not in QUANTITY_UNITS:
            out.append(Problem(f"/{SENSORS}/quantity[{c}]", f"{q[i]!r} is not one of {', '.join(QUANTITY_UNITS)}"))
        elif u[i] != QUANTITY_UNITS[q[i]]:
            out.append(Problem(f"/{SENSORS}/units[{c}]", f"{u[i]!r} is not the SI unit {QUANTITY_UNITS[q[i]]!r} of {q[i]}"))
        if side[i] not in SIDES:
            out.append(Problem(f"/{SENSORS}/side[{c}]", f"{side[i]!r} is not one of L, C, R"))
        if status[i] not in STATUSES:
            out.append(Problem(f"/{SENSORS}/status[{c}]", f"{status[i]!r} is not one of ok, dead"))
        if not np.isfinite(x[i]):
            out.append(Problem(f"/{SENSORS}/x_m[{c}]", "not a finite position"))
        if not np.isfinite(y[i]):
            out.append(Problem(f"/{SENSORS}/y_m[{c}]", "not a finite position"))
        if not (0.0 <= mf[i] <= 1.0):
            out.append(Problem(f"/{SENSORS}/missing_fraction[{c}]", f"{mf[i]} is outside [0, 1]"))
        if not (np.isfinite(gain[i]) and gain[i] != 0):
            out.append(Problem(f"/{SENSORS}/gain[{c}]", f"{gain[i]} is not a usable gain"))
    return ds


def _check_time(name, t, out):
    """Strictly increasing, finite, float seconds; read slice by slice."""
    n = t.shape[0]
    prev = None
    for a in range(0, n, _SLICE):
        v = np.asarray(t[a: a + _SLICE].values, dtype=float)
        if not np.all(np.isfinite(v)):
            out.append(Problem(f"{name}/time", "holds non-finite times"))
            return
        if prev is not None:
            v = np.concatenate([[prev], v])
        if v.size > 1 and np.any(np.diff(v) <= 0):
            k = int(np.argmax(np.diff(v) <= 0))
            out.append(Problem(f"{name}/time", f"not strictly increasing near t = {v[k]:.6g} s"))
            return
        prev = v[-1]


def _check_signals(tree, sensors, out, deep=True):
    if SIGNALS not in tree.children:
        out.append(Problem(f"/{SIGNALS}", "group missing"))
        return
    sig = tree[SIGNALS]
    if not sig.children:
        out.append(Problem(f"/{SIGNALS}", "holds no stream"))
    placed = {}
    for name, node in sig.children.items():
        where = f"/{SIGNALS}/{name}"
        ds = node.ds
        if "time" not in ds.variables or ds["time"].dims != ("time",):
            out.append(Problem(f"{where}/time", "missing or not along dimension 'time'"))
            continue
        t = ds["time"]
        if not np.issubdtype(t.dtype, np.floating):
            out.append(Problem(f"{where}/time", f"dtype {t.dtype} is not float seconds"))
        if not str(t.attrs.get("units", "")).startswith("seconds since"):
            out.append(Problem(f"{where}/time", "units must be 'seconds since <start_time>'"))
        if t.attrs.get("standard_name") != "time":
            out.append(Problem(f"{where}/time", "standard_name must be 'time'"))
        if deep:
            _check_time(where, t, out)
        rate = node.attrs.get("sample_rate_hz")
        try:
            rate_ok = float(rate) > 0
        except (TypeError, ValueError):
            rate_ok = False
        if not rate_ok:
            out.append(Problem(f"{where}/@sample_rate_hz", f"{rate!r} is not a positive rate"))
        if "files" not in node.attrs:
            out.append(Problem(f"{where}/@files", "missing"))
        for v in ds.data_vars:
            da = ds[v]
            if da.dims != ("time",):
                out.append(Problem(f"{where}/{v}", f"dimensions {da.dims} are not ('time',)"))
                continue
            if not np.issubdtype(da.dtype, np.floating):
                out.append(Problem(f"{where}/{v}", f"dtype {da.dtype} is not floating point"))
            for a in ("units", "long_name", "quantity", "sleeper"):
                if a not in da.attrs:
                    out.append(Problem(f"{where}/{v}", f"attribute {a!r} missing"))
            place = {}
            for key in CHANNEL_COORDS:
                cname = channel_coord_name(str(v), key)
                if cname in ds.variables:
                    if ds[cname].ndim:
                        out.append(Problem(f"{where}/{cname}", "a channel's place must be a scalar"))
                    else:
                        place[key] = ds[cname].values.item()
            placed[str(v)] = (name, da.attrs.get("units"), place)
    if sensors is None:
        return
    ch = [str(c) for c in _values(sensors["channel"])]
    streams = _values(sensors["stream"])
    units = _values(sensors["units"])
    for i, c in enumerate(ch):
        if c not in placed:
            out.append(Problem(f"/{SENSORS}/stream[{c}]", f"no signal variable {c!r} in /{SIGNALS}"))
            continue
        s, u, place = placed[c]
        if streams[i] != s:
            out.append(Problem(f"/{SENSORS}/stream[{c}]", f"says {streams[i]!r} but the signal is in {s!r}"))
        if u != units[i]:
            out.append(Problem(f"/{SIGNALS}/{s}/{c}", f"units {u!r} differ from /{SENSORS}/units {units[i]!r}"))
        for key, value in place.items():
            want = _values(sensors[key])[i]
            same = str(value) == str(want) if isinstance(value, str) else np.isclose(float(value), float(want))
            if not same:
                out.append(Problem(f"/{SIGNALS}/{s}/{channel_coord_name(c, key)}",
                                   f"{value!r} differs from /{SENSORS}/{key} {want!r}"))
    for c, (s, _, _) in placed.items():
        if c not in ch:
            out.append(Problem(f"/{SIGNALS}/{s}/{c}", "signal has no row in /sensors"))


def _check_vehicles(tree, out):
    if VEHICLES not in tree.children:
        out.append(Problem(f"/{VEHICLES}", "group missing"))
        return None
    ds = tree[VEHICLES].ds
    if not _check_vars(ds, VEHICLES, VEHICLE_VARS, out):
        return None
    names = [str(v) for v in _values(ds["vehicle"])]
    pos = _values(ds["axle_positions_m"]).astype(float).reshape(len(names), -1)
    n_ax = _values(ds["n_axles"])
    load = _values(ds["axle_load"]).astype(float)
    for i, name in enumerate(names):
        p = pos[i][np.isfinite(pos[i])]
        if p.size != int(n_ax[i]) or p.size == 0:
            out.append(Problem(f"/{VEHICLES}/n_axles[{name}]", f"{n_ax[i]} does not match {p.size} axle positions"))
        if np.any(np.diff(p) < 0):
            out.append(Problem(f"/{VEHICLES}/axle_positions_m[{name}]", "not increasing"))
        if not (load[i] > 0) and not np.isnan(load[i]):
            out.append(Problem(f"/{VEHICLES}/axle_load[{name}]", f"{load[i]} N is not a positive load"))
    return set(names)


def validate_passages(ds: xr.Dataset, vehicles=None, where=f"/{PASSAGES}"):
    """Problems of a ``/passages`` dataset alone (``vehicles``: known type names or None)."""
    out = []
    if "passage" not in ds.dims:
        return [Problem(where, "has no dimension 'passage'")]
    for v in PASSAGE_VARS:
        if v not in ds.variables:
            out.append(Problem(f"{where}/{v}", "missing"))
    if out:
        return out
    ids = [str(p) for p in _values(ds["passage"])]
    if len(set(ids)) != len(ids):
        out.append(Problem(f"{where}/passage", "duplicate passage identifiers"))
    t0 = _values(ds["t_start_s"]).astype(float)
    t1 = _values(ds["t_end_s"]).astype(float)
    d = _values(ds["direction"])
    src = _values(ds["source"])
    cons = _values(ds["consist"])
    for i, p in enumerate(ids):
        if not (np.isfinite(t0[i]) and np.isfinite(t1[i]) and t1[i] > t0[i]):
            out.append(Problem(f"{where}/t_end_s[{p}]", f"window {t0[i]}..{t1[i]} s is not increasing"))
        if d[i] not in (1, -1):
            out.append(Problem(f"{where}/direction[{p}]", f"{d[i]} is not +1 or -1"))
        if src[i] not in PASSAGE_SOURCES:
            out.append(Problem(f"{where}/source[{p}]", f"{src[i]!r} is not one of crew, data"))
        names = _consist_names(cons[i])
        if names is None:
            out.append(Problem(f"{where}/consist[{p}]", f"{cons[i]!r} is not a consist (NAME*N+...)"))
        elif vehicles is not None:
            unknown = [n for n in names if n not in vehicles]
            if unknown:
                out.append(Problem(f"{where}/consist[{p}]", f"names unknown vehicle {unknown[0]!r}"))
    if "axle" in ds.dims:
        for v, dims in (("axle_offset_m", ("passage", "axle")), ("axle_vehicle", ("passage", "axle")),
                        ("axle_time_s", ("passage", "axle", "sleeper_label"))):
            if v in ds.variables and ds[v].dims != dims:
                out.append(Problem(f"{where}/{v}", f"dimensions {ds[v].dims} are not {dims}"))
    for v in PASSAGE_AXLE_VARS:
        if v in ds.variables and "axle" not in ds[v].dims:
            out.append(Problem(f"{where}/{v}", "has no dimension 'axle'"))
    return out


def _check_table(tree, group, names, out):
    if group not in tree.children:
        out.append(Problem(f"/{group}", "group missing"))
        return None
    ds = tree[group].ds
    return ds if _check_vars(ds, group, names, out) else None


def validate(tree: xr.DataTree, deep: bool = True) -> list[Problem]:
    """Every way in which ``tree`` departs from the campaign layout.

    An empty list means the campaign is valid.  Checked: root attributes,
    ``/sensors`` vocabularies and SI units, every sensor has its signal (and
    every signal its sensor, with the same units), strictly increasing float
    time per stream, vehicle tables, passages (window, direction, consist
    naming known vehicles), provenance hashes and quality findings.
    ``deep=False`` skips the one check that reads whole arrays (time strictly
    increasing), for a quick look at a large campaign.
    """
    out: list[Problem] = []
    _check_root(tree, out)
    sensors = _check_sensors(tree, out)
    _check_signals(tree, sensors, out, deep)
    vehicles = _check_vehicles(tree, out)
    if PASSAGES in tree.children:
        out.extend(validate_passages(tree[PASSAGES].ds, vehicles))
    prov = _check_table(tree, PROVENANCE, PROVENANCE_VARS, out)
    if prov is not None:
        for i, h in enumerate(_values(prov["sha256"])):
            if not _HEX64.match(str(h)):
                out.append(Problem(f"/{PROVENANCE}/sha256[{i}]", f"{h!r} is not a sha256 hex digest"))
    qual = _check_table(tree, QUALITY, QUALITY_VARS, out)
    if qual is not None:
        kinds = [str(k) for k in _values(qual["kind"])]
        for i, k in enumerate(kinds):
            if k not in QUALITY_KINDS:
                out.append(Problem(f"/{QUALITY}/kind[{i}]", f"{k!r} is not one of {', '.join(QUALITY_KINDS)}"))
        if sensors is not None:
            known = set(str(c) for c in _values(sensors["channel"])) | {""}
            for i, c in enumerate(_values(qual["channel"])):
                if kinds[i] != "ignored_channel" and str(c) not in known:
                    out.append(Problem(f"/{QUALITY}/channel[{i}]", f"{c!r} is not a channel of /sensors"))
        if "file" in qual.variables and prov is not None:
            paths = set(str(p) for p in _values(prov["path"])) | {""}
            for i, f in enumerate(_values(qual["file"])):
                if str(f) not in paths:
                    out.append(Problem(f"/{QUALITY}/file[{i}]", f"{f!r} is not a file of /{PROVENANCE}"))
    return out
