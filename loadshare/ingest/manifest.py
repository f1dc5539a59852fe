"""The campaign folder's declarations: ``campaign.toml``, ``sensors.csv``,
``passages.csv`` (field format, version 1).

Field units are converted here, at the boundary: axle loads kN -> N, sensor
units -> SI factors (mm, um, m -> m; g, m/s2 -> m s-2 with standard gravity
g = 9.80665 m s-2; kN, N -> N).  Every fault is an :class:`InputError`
naming the file, the line (for CSV) or the key (for TOML).
"""
from __future__ import annotations

import csv
import math
import re
import tomllib
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from loadshare.ingest.consist import Vehicle, parse_consist
from loadshare.errors import InputError

#: standard gravity [m s-2] (CGPM 1901)
G0 = 9.80665

#: raw unit (as written in sensors.csv) -> (quantity, factor to SI)
UNITS = {
    "m": ("displacement", 1.0),
    "mm": ("displacement", 1e-3),
    "um": ("displacement", 1e-6),
    "µm": ("displacement", 1e-6),
    "g": ("acceleration", G0),
    "m/s2": ("acceleration", 1.0),
    "m/s^2": ("acceleration", 1.0),
    "m s-2": ("acceleration", 1.0),
    "N": ("rail_seat_load", 1.0),
    "kN": ("rail_seat_load", 1e3),
}
QUANTITIES = ("displacement", "acceleration", "rail_seat_load")
REQUIRED_KEYS = ("campaign.id", "campaign.start_time", "track.sleeper_spacing_m")
SENSOR_COLUMNS = ("channel", "quantity", "unit", "sleeper", "x_m", "y_m", "side")
PASSAGE_COLUMNS = ("passage", "t_start_s", "t_end_s", "consist", "direction")


@dataclass(frozen=True)
class Sensor:
    """One row of sensors.csv; SI value = ``si_factor * (gain * raw + offset)``."""

    channel: str
    quantity: str
    unit: str
    sleeper: str
    x_m: float
    y_m: float
    side: str
    depth_m: float
    gain: float
    offset: float
    si_factor: float
    line: int


@dataclass(frozen=True)
class CrewPassage:
    """One row of passages.csv (times in s since start, speed in km/h or NaN)."""

    passage: str
    t_start_s: float
    t_end_s: float
    consist: str
    vehicles: tuple
    direction: int
    speed_kmh: float
    line: int


@dataclass
class Manifest:
    """Everything a campaign folder declares."""

    folder: Path
    campaign: dict
    track: dict
    vehicles: dict
    files: list
    sensors: list
    passages: list
    raw: dict = field(default_factory=dict)

    @property
    def start_time(self) -> str:
        return self.campaign["start_time"]

    def sensor(self, channel):
        return next((s for s in self.sensors if s.channel == channel), None)


def _toml_line(exc):
    m = re.search(r"line (\d+)", str(exc))
    return int(m.group(1)) if m else None


def _lookup(doc, dotted):
    node = doc
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _number(value, *, file, key, positive=False, default=None):
    if value is None:
        if default is not None:
            return default
        raise InputError("required key is missing", file=file, key=key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{value!r} is not a number", file=file, key=key)
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        raise InputError(f"{value!r} must be a positive finite number", file=file, key=key)
    return v


def _iso_time(value, file):
    if isinstance(value, datetime):
        dt = value
    elif isinstance(value, str):
        try:
            dt = datetime.fromisoformat(value.strip())
        except ValueError:
            raise InputError(f"{value!r} is not an ISO 8601 date and time", file=file, key="campaign.start_time") from None
    else:
        raise InputError(f"{value!r} is not an ISO 8601 date and time", file=file, key="campaign.start_time")
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=timezone.utc)  # field loggers run on UTC unless told
    return dt.isoformat().replace("+00:00", "Z")


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "isoformat"):
        return obj.isoformat()
    return obj


def read_campaign_toml(path):
    """Parse campaign.toml; returns ``(doc, campaign, track, vehicles, files)``."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except FileNotFoundError:
        raise InputError("manifest campaign.toml is missing", file=path) from None
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc).split(" (at ")[0]
        raise InputError(f"malformed TOML: {msg}", file=path, line=_toml_line(exc)) from None
    except UnicodeDecodeError:
        raise InputError("is not UTF-8 text", file=path) from None
    for key in REQUIRED_KEYS:
        if _lookup(doc, key) is None:
            raise InputError("required key is missing", file=path, key=key)
    for table in ("campaign", "track"):
        if not isinstance(doc[table], dict):
            raise InputError("must be a table", file=path, key=table)
    campaign = dict(doc["campaign"])
    cid = campaign["id"]
    if not isinstance(cid, str) or not cid.strip():
        raise InputError(f"{cid!r} is not a non-empty text", file=path, key="campaign.id")
    campaign["start_time"] = _iso_time(campaign["start_time"], path)
    campaign.setdefault("section", "")
    campaign.setdefault("notes", "")
    track = dict(doc["track"])
    track["sleeper_spacing_m"] = _number(track["sleeper_spacing_m"], file=path, key="track.sleeper_spacing_m", positive=True)
    for key, default in (("sleeper_length_m", float("nan")), ("rail_mass_kg_m", float("nan")),
                         ("ballast_depth_m", float("nan")), ("gauge_m", 1.435)):
        track[key] = _number(track.get(key), file=path, key=f"track.{key}", positive=True, default=default) \
            if track.get(key) is not None else default
    track.setdefault("rail", "")
    vehicles = {}
    vt = doc.get("vehicles", {})
    if not isinstance(vt, dict):
        raise InputError("must be a table of vehicle tables", file=path, key="vehicles")
    for name, table in vt.items():
        key = f"vehicles.{name}"
        if not isinstance(table, dict):
            raise InputError("must be a table", file=path, key=key)
        pos = table.get("axle_positions_m")
        if not isinstance(pos, list) or not all(isinstance(p, (int, float)) and not isinstance(p, bool) for p in pos):
            raise InputError("axle_positions_m must be a list of numbers", file=path, key=f"{key}.axle_positions_m")
        for k in ("axle_load_kN", "front_overhang_m", "length_m"):
            if k in table:
                _number(table[k], file=path, key=f"{key}.{k}", positive=(k != "front_overhang_m"))
        try:
            vehicles[name] = Vehicle.from_table(name, table)
        except ValueError as exc:
            raise InputError(str(exc), file=path, key=key) from None
    daq = doc.get("daq", {})
    files = None
    if isinstance(daq, dict) and "files" in daq:
        files = daq["files"]
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            raise InputError("must be a list of file names", file=path, key="daq.files")
    return doc, campaign, track, vehicles, files


def _csv_rows(path, what):
    """Rows of a small CSV file as (line number, dict); header checked by the caller."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise InputError(f"{what} is missing", file=path) from None
    except UnicodeDecodeError:
        raise InputError(f"{what} is not UTF-8 text", file=path) from None
    if "\x00" in text:
        raise InputError(f"{what} is binary, not CSV text", file=path)
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{what} is empty", file=path)
    reader = csv.reader([ln for _, ln in lines])
    rows = list(reader)
    header = [h.strip() for h in rows[0]]
    out = []
    for (lineno, _), row in zip(lines[1:], rows[1:]):
        if len(row) != len(header):
            raise InputError(f"has {len(row)} fields, the header has {len(header)}", file=path, line=lineno)
        out.append((lineno, {h: c.strip() for h, c in zip(header, row)}))
    return header, out


def _cell_float(row, col, *, file, line, default=None, channel=None):
    text = row.get(col, "")
    if text == "" and default is not None:
        return default
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"column {col}: {text!r} is not a number", file=file, line=line, channel=channel) from None
    if not math.isfinite(v) and default is None:
        raise InputError(f"column {col}: {text!r} is not a finite number", file=file, line=line, channel=channel)
    return v


def read_sensors(path):
    """Parse sensors.csv into a list of :class:`Sensor` (channel map)."""
    path = Path(path)
    header, rows = _csv_rows(path, "channel map sensors.csv")
    missing = [c for c in SENSOR_COLUMNS if c not in header]
    if missing:
        raise InputError(f"channel map lacks column(s) {', '.join(missing)}", file=path, line=1)
    if len(set(header)) != len(header):
        raise InputError("header names a column twice", file=path, line=1)
    if not rows:
        raise InputError("channel map lists no channel", file=path)
    sensors, seen = [], {}
    for line, row in rows:
        ch = row["channel"]
        if not ch:
            raise InputError("empty channel name", file=path, line=line)
        if ch in seen:
            raise InputError(f"duplicate channel (first on line {seen[ch]})", file=path, line=line, channel=ch)
        seen[ch] = line
        q = row["quantity"]
        if q not in QUANTITIES:
            raise InputError(f"unknown quantity {q!r} (known: {', '.join(QUANTITIES)})", file=path, line=line, channel=ch)
        unit = row["unit"]
        if unit not in UNITS:
            raise InputError(f"unknown unit {unit!r} (known: mm, um, m, g, m/s2, kN, N)", file=path, line=line, channel=ch)
        uq, factor = UNITS[unit]
        if uq != q:
            raise InputError(f"unit {unit!r} is not a unit of {q}", file=path, line=line, channel=ch)
        side = row["side"]
        if side not in ("L", "C", "R"):
            raise InputError(f"side {side!r} is not L, C or R", file=path, line=line, channel=ch)
        sleeper = row["sleeper"]
        if not sleeper:
            raise InputError("empty sleeper label", file=path, line=line, channel=ch)
        kw = dict(file=path, line=line, channel=ch)
        gain = _cell_float(row, "gain", default=1.0, **kw)
        if gain == 0 or not math.isfinite(gain):
            raise InputError(f"gain {gain} cannot calibrate a signal", **kw)
        sensors.append(Sensor(
            channel=ch, quantity=q, unit=unit, sleeper=sleeper,
            x_m=_cell_float(row, "x_m", **kw), y_m=_cell_float(row, "y_m", **kw), side=side,
            depth_m=_cell_float(row, "depth_m", default=float("nan"), **kw) if row.get("depth_m", "") else float("nan"),
            gain=gain, offset=_cell_float(row, "offset", default=0.0, **kw), si_factor=factor, line=line,
        ))
    return sensors


def read_passages(path, vehicles):
    """Parse passages.csv (crew passages); consists must name known vehicle types."""
    path = Path(path)
    header, rows = _csv_rows(path, "passages.csv")
    missing = [c for c in PASSAGE_COLUMNS if c not in header]
    if missing:
        raise InputError(f"lacks column(s) {', '.join(missing)}", file=path, line=1)
    out, seen = [], set()
    for line, row in rows:
        pid = row["passage"]
        if not pid:
            raise InputError("empty passage identifier", file=path, line=line)
        if pid in seen:
            raise InputError(f"duplicate passage {pid!r}", file=path, line=line)
        seen.add(pid)
        t0 = _cell_float(row, "t_start_s", file=path, line=line)
        t1 = _cell_float(row, "t_end_s", file=path, line=line)
        if t1 <= t0:
            raise InputError(f"passage {pid}: t_end_s {t1} is not after t_start_s {t0}", file=path, line=line)
        try:
            names = parse_consist(row["consist"], vehicles)
        except ValueError as exc:
            raise InputError(f"passage {pid}: {exc}", file=path, line=line) from None
        d = row["direction"].replace(" ", "")
        if d not in ("+1", "1", "-1"):
            raise InputError(f"passage {pid}: direction {row['direction']!r} is not +1 or -1", file=path, line=line)
        speed = _cell_float(row, "speed_kmh", file=path, line=line, default=float("nan")) \
            if row.get("speed_kmh", "") else float("nan")
        out.append(CrewPassage(pid, t0, t1, row["consist"].replace(" ", ""), tuple(names), -1 if d == "-1" else 1, speed, line))
    return out


def list_log_files(folder: Path, files, toml_path):
    """The log files to ingest: ``daq.files`` or every file of ``data/`` with a
    suffix a registered reader picks up (``*.csv``, ``*.tdms``, ...)."""
    from loadshare.ingest.readers import data_suffixes

    if files is not None:
        out = []
        for f in files:
            p = folder / f
            if not p.is_file():
                raise InputError(f"log file {f!r} does not exist", file=toml_path, key="daq.files")
            out.append(p)
    else:
        data = folder / "data"
        suffixes = data_suffixes()
        out = sorted(p for p in data.glob("*") if p.is_file() and p.suffix.lower() in suffixes) \
            if data.is_dir() else []
    if not out:
        raise InputError(f"no log files: data/ holds no {' or '.join('*' + s for s in data_suffixes())} "
                         "and daq.files is not set", file=toml_path)
    if len(set(p.resolve() for p in out)) != len(out):
        raise InputError("lists a log file twice", file=toml_path, key="daq.files")
    return out


def read_manifest(folder) -> Manifest:
    """Read a campaign folder's manifest, channel map and crew passages."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("campaign folder does not exist", file=folder)
    toml_path = folder / "campaign.toml"
    doc, campaign, track, vehicles, files = read_campaign_toml(toml_path)
    sensors = read_sensors(folder / "sensors.csv")
    ppath = folder / "passages.csv"
    passages = read_passages(ppath, vehicles) if ppath.exists() else []
    return Manifest(folder, campaign, track, vehicles, list_log_files(folder, files, toml_path), sensors, passages,
                    _jsonable(doc))
