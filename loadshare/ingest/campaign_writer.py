"""Raw field logs -> one canonical campaign netCDF file, streamed.

Memory is bounded by the block size, not by the campaign: CSV is read in
byte blocks (16 MiB by default) and TDMS in slices of 2**18 samples; each
block is calibrated, converted to SI and written at once into pre-sized
``time`` dimensions with netCDF4-python.  The sample count of every file is
known before its data are read (CSV: from the first and last rows and the
uniform step; TDMS: from the metadata), so the file layout is fixed first.

Calibration (sensors.csv): ``value_SI = f_unit * (gain * raw + offset)``,
``f_unit`` = 1e-3 (mm), 1e-6 (um), 9.80665 (g), 1e3 (kN), 1 otherwise.

Streams: the log parts that share one channel set.  Parts of a stream are
put in time order; where a part overlaps the samples already written its
overlapping samples must fall on the same time grid and agree (a missing
sample is filled from the other file), otherwise the ingest fails.  Gaps
between files are kept as a jump of ``time`` (no samples are invented) and
reported in ``/quality`` as ``file_gap``.

Storage choice: signals are float32 (7 significant digits: 1 nm on a 10 mm
displacement, 0.02 N on 200 kN), chunked along time in 2**18 samples
(1 MiB) per channel, uncompressed by default: zlib costs more time than
parsing the CSV, and measurement noise makes float data compress poorly
(``compress=1..9`` switches on zlib with byte shuffle for archives).

Findings (``/quality``) are kept one per file and channel; warnings are
told once per channel and kind (:mod:`.findings`), naming how many files
and the first few.  A log's own unit for a channel (TDMS ``unit_string``) is
checked against sensors.csv (:mod:`.log_units`): a unit that converts is
noted (``unit_note``), a contradiction warned (``unit_mismatch``), or with
``strict`` refused.

Everything goes to a temporary file beside the output, which is renamed
only once the file validates; on any error it is deleted.
"""
from __future__ import annotations

import contextlib
import math
import os
import sys
import time as _time
import warnings
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import json
import numpy as np
import netCDF4

import data_schema
from data_schema import layout

from loadshare import __version__
from loadshare.atomic import atomic_path
from loadshare.ingest import findings as findings_mod, log_units, missing_runs
from loadshare.ingest.consist import axle_layout
from loadshare.errors import DataQualityWarning, InputError
from loadshare.ingest.manifest import Manifest, read_manifest
from loadshare.ingest.readers import read_log

CHUNK_SAMPLES = 1 << 18
GAP_S = 0.1
_STATS_SLICE = 1 << 20


@dataclass
class Segment:
    """Samples ``start .. start + count`` of a stream, on the grid ``t0 + k * dt``."""

    t0: float
    dt: float
    start: int
    count: int
    path: Path


@dataclass
class PlannedPart:
    part: object
    n_overlap: int
    start: int  # stream index of the part's first new sample


@dataclass
class Stream:
    name: str
    channels: list
    dt: float
    parts: list = field(default_factory=list)
    planned: list = field(default_factory=list)
    segments: list = field(default_factory=list)
    n: int = 0

    @property
    def files(self):
        out = []
        for p in self.parts:
            if p.path not in out:
                out.append(p.path)
        return out


class Progress:
    """Bytes done / total on stderr, at most once a second (only for long ingests)."""

    def __init__(self, total, enabled=None, out=None, min_bytes=256 << 20):
        self.total = max(1, int(total))
        self.done = 0
        self.out = out or sys.stderr
        self.enabled = (total >= min_bytes) if enabled is None else bool(enabled)
        self.tty = hasattr(self.out, "isatty") and self.out.isatty()
        self.t_start = self.t_last = _time.monotonic()

    def __call__(self, nbytes):
        self.done += nbytes
        now = _time.monotonic()
        if self.enabled and now - self.t_last >= (1.0 if self.tty else 5.0):
            self.t_last = now
            self._show()

    def _show(self, end=""):
        mb = 1 << 20
        rate = self.done / mb / max(1e-9, _time.monotonic() - self.t_start)
        text = (f"loadshare: ingest {self.done / mb:.1f} / {self.total / mb:.1f} MB "
                f"({100 * min(self.done, self.total) / self.total:.0f} %, {rate:.0f} MB/s)")
        if self.tty:
            print("\r" + text, end=end, file=self.out, flush=True)
        else:
            print(text, file=self.out, flush=True)

    def finish(self):
        if self.enabled:
            self._show(end="\n")


def _rel(path: Path, folder: Path) -> str:
    try:
        return path.resolve().relative_to(folder.resolve()).as_posix()
    except ValueError:
        return Path(os.path.relpath(path.resolve(), folder.resolve())).as_posix()


def plan_streams(manifest: Manifest, logs) -> tuple[list, list]:
    """Group log parts into streams and lay out their samples.

    Returns ``(streams, findings)``; ``findings`` are the quality rows known
    before reading (ignored channels, one per file, and gaps between files).
    Nothing is warned here: :func:`warn_findings` tells them grouped.
    """
    folder = manifest.folder
    known = {s.channel for s in manifest.sensors}
    order = {s.channel: i for i, s in enumerate(manifest.sensors)}
    findings = []
    groups = {}
    owner = {}
    for log in logs:
        for part in log.parts:
            ignored = [c for c in part.channels if c not in known]
            for c in ignored:
                findings.append(dict(channel=c, stream="", kind="ignored_channel", file=_rel(log.path, folder),
                                     detail="not in sensors.csv; ignored"))
            chans = tuple(sorted((c for c in part.channels if c in known), key=order.get))
            if not chans:
                continue
            for c in chans:
                if c in owner and owner[c][0] != chans:
                    raise InputError(f"is in {_rel(owner[c][1], folder)} and in this file with a different set of "
                                     "channels; a channel must belong to one stream (files sharing one channel set)",
                                     file=log.path, channel=c)
                owner.setdefault(c, (chans, log.path))
            groups.setdefault(chans, []).append(part)
    missing = [s for s in manifest.sensors if s.channel not in owner]
    if missing:
        s = missing[0]
        raise InputError("is in the channel map but in no log file", file=folder / "sensors.csv", line=s.line,
                         channel=s.channel)
    streams = []
    taken = set()
    for chans, parts in sorted(groups.items(), key=lambda kv: order[kv[0][0]]):
        parts = sorted(parts, key=lambda p: (p.t0, str(p.path)))
        dt = parts[0].dt
        for p in parts[1:]:
            if abs(p.dt - dt) > 0.01 * dt:
                raise InputError(f"sample step {p.dt:.6g} s differs from {dt:.6g} s of "
                                 f"{_rel(parts[0].path, folder)}, which logs the same channels", file=p.path)
        name = layout.stream_name(1.0 / dt, taken)
        taken.add(name)
        st = Stream(name=name, channels=list(chans), dt=dt, parts=parts)
        prev_end, prev_path = -math.inf, None
        for p in parts:
            if p.t0 > prev_end + 0.5 * p.dt:
                n_ov = 0
                if prev_path is not None and p.t0 - prev_end > 1.5 * p.dt:
                    findings.append(dict(channel="", stream=name, kind="file_gap", t_start_s=prev_end,
                                         t_end_s=p.t0, file=_rel(p.path, folder),
                                         detail=f"no samples between {_rel(prev_path, folder)} "
                                         f"and {_rel(p.path, folder)}"))
            else:
                n_ov = min(p.n, int(math.floor((prev_end - p.t0) / p.dt + 0.5)) + 1)
            new = p.n - n_ov
            st.planned.append(PlannedPart(p, n_ov, st.n))
            if new > 0:
                st.segments.append(Segment(p.t0 + n_ov * p.dt, p.dt, st.n, new, p.path))
            st.n += new
            if p.t_end > prev_end:
                prev_end, prev_path = p.t_end, p.path
        streams.append(st)
    return streams, findings


def unit_findings(manifest: Manifest, logs, streams, strict=False) -> list:
    """Findings of the units the logs give their channels (TDMS
    ``unit_string``) against sensors.csv, one per file and channel
    (:func:`loadshare.ingest.log_units.compare`).  With ``strict`` the first
    contradiction is an :class:`InputError` naming the file, the channel and
    both units."""
    folder = manifest.folder
    stream_of = {c: st.name for st in streams for c in st.channels}
    out = []
    for log in logs:
        for part in log.parts:
            for c, unit in part.units.items():
                sensor = manifest.sensor(c)
                if sensor is None:
                    continue  # an ignored channel: reported as such
                found = log_units.compare(unit, sensor)
                if found is None:
                    continue
                kind, detail = found
                if strict and kind == "unit_mismatch":
                    raise InputError(f"{detail} (refused under --strict)", file=log.path, channel=c)
                out.append(dict(channel=c, stream=stream_of.get(c, ""), kind=kind, file=_rel(log.path, folder),
                                detail=detail))
    return out


#: kinds of finding known before reading that are warned (the others are only recorded)
WARNED_KINDS = ("ignored_channel", "unit_mismatch")


def warn_findings(findings, kinds=WARNED_KINDS):
    """One :class:`DataQualityWarning` per channel and kind among ``kinds``,
    naming how many files it affects and the first few."""
    for g in findings_mod.group(f for f in findings if f.get("kind") in kinds):
        text = f"channel {g.channel}: {g.line()}" if g.channel else f"stream {g.stream}: {g.line()}"
        if g.kind == "unit_mismatch":
            text += "; the values follow sensors.csv (--strict refuses them)"
        warnings.warn(text, DataQualityWarning, stacklevel=3)


def _calibration(sensor):
    """``(a, b)`` of SI value = a * raw + b = f_unit * (gain * raw + offset)."""
    return sensor.si_factor * sensor.gain, sensor.si_factor * sensor.offset


def _merge_overlap(st: Stream, pp: PlannedPart, block, rows, values, group, folder):
    """Compare overlapping samples with those already written; fill their gaps."""
    t = block.time[rows]
    covered = np.zeros(t.size, dtype=bool)
    filled = False
    for seg in st.segments:
        if seg.start >= pp.start:
            continue  # this part's own new samples, or later files' not written yet
        k = np.rint((t - seg.t0) / seg.dt).astype(np.int64)
        inside = (k >= 0) & (k < seg.count) & ~covered
        if not inside.any():
            continue
        on_grid = np.abs(t - (seg.t0 + k * seg.dt)) <= 0.25 * seg.dt
        off = np.flatnonzero(inside & ~on_grid)
        if off.size:
            r = rows[off[0]]
            raise InputError(f"overlaps {_rel(seg.path, folder)} in time but its samples fall between that file's "
                             f"samples (t = {block.time[r]:.9g} s)", file=pp.part.path,
                             line=block.line_of(r))
        sel = np.flatnonzero(inside)
        a = seg.start + int(k[sel[0]])
        b = seg.start + int(k[sel[-1]]) + 1
        if b - a != sel.size:
            raise InputError(f"overlaps {_rel(seg.path, folder)} but not sample for sample", file=pp.part.path)
        for c, new in values.items():
            var = group.variables[c]
            old = np.asarray(var[a:b], dtype=np.float32)
            nv = new[sel]
            both = np.isfinite(old) & np.isfinite(nv)
            scale = float(np.max(np.abs(old[both]))) if both.any() else 0.0
            differ = both & (np.abs(old - nv) > 1e-5 * np.maximum(np.abs(old), np.abs(nv)) + 1e-6 * scale)
            if differ.any():
                j = int(np.flatnonzero(differ)[0])
                r = rows[sel[j]]
                raise InputError(f"overlaps {_rel(seg.path, folder)} at t = {block.time[r]:.9g} s and disagrees: "
                                 f"{nv[j]:.7g} here, {old[j]:.7g} there ({block.where(r)})",
                                 file=pp.part.path, channel=c)
            fill = np.isnan(old) & np.isfinite(nv)
            if fill.any():
                old[fill] = nv[fill]
                var[a:b] = old
                filled = True
        covered[sel] = True
    if not covered.all():
        r = rows[int(np.flatnonzero(~covered)[0])]
        raise InputError(f"overlaps earlier files but t = {block.time[r]:.9g} s is not on their time grid",
                         file=pp.part.path, line=block.line_of(r))
    return filled


def _small_cache(var, chunk_bytes):
    """Samples are written in time order, so a variable needs room for the
    chunk being filled and the next one; the library default (tens of MB per
    variable) would make memory grow with the number of channels."""
    var.set_var_chunk_cache(size=2 * chunk_bytes + (1 << 16), nelems=37, preemption=1.0)


def _create_stream(root, st: Stream, manifest: Manifest, chunk, compress):
    g = root.createGroup(layout.SIGNALS).createGroup(st.name) if layout.SIGNALS not in root.groups \
        else root.groups[layout.SIGNALS].createGroup(st.name)
    g.createDimension("time", st.n)
    chunks = (max(1, min(chunk, st.n)),)
    comp = dict(zlib=True, complevel=int(compress), shuffle=True) if compress else {}
    tv = g.createVariable("time", "f8", ("time",), chunksizes=chunks, **comp)
    _small_cache(tv, chunks[0] * 8)
    tv.units = layout.time_units(manifest.start_time)
    tv.standard_name = layout.TIME_STANDARD_NAME
    tv.long_name = "time since campaign start"
    tv.calendar = "standard"
    tv.axis = "T"
    files = ",".join(_rel(p, manifest.folder) for p in st.files)
    g.sample_rate_hz = float(f"{1.0 / st.dt:.10g}")
    g.files = files
    # each file's time span, so that a problem can be traced to one log file (a DAQ clock, say)
    spans = {}
    for seg in st.segments:
        a, b = seg.t0, seg.t0 + (seg.count - 1) * seg.dt
        lo, hi = spans.get(seg.path, (a, b))
        spans[seg.path] = (min(lo, a), max(hi, b))
    if all(p in spans for p in st.files):
        g.file_t_start_s = ",".join(f"{spans[p][0]:.9g}" for p in st.files)
        g.file_t_end_s = ",".join(f"{spans[p][1]:.9g}" for p in st.files)
    for c in st.channels:
        s = manifest.sensor(c)
        v = g.createVariable(c, "f4", ("time",), chunksizes=chunks, fill_value=np.float32(np.nan), **comp)
        _small_cache(v, chunks[0] * 4)
        v.units = layout.QUANTITY_UNITS[s.quantity]
        v.long_name = layout.long_name(c, s.quantity, s.sleeper, s.side, s.depth_m)
        coords = data_schema.channel_coordinates(c, s.quantity, s.sleeper, s.side, s.x_m, s.y_m, s.depth_m)
        for name, (value, attrs) in coords.items():
            cv = g.createVariable(name, str if isinstance(value, str) else "f8", ())
            cv.setncatts(attrs)
            if isinstance(value, str):
                data_schema.store.assign_scalar_text(cv, value)
            else:
                cv.assignValue(value)
        v.coordinates = " ".join(coords)
        v.quantity = s.quantity
        v.sleeper = s.sleeper
        v.x_m = s.x_m
        v.y_m = s.y_m
        v.side = s.side
        v.depth_m = s.depth_m
        v.raw_unit = s.unit
        v.gain = s.gain
        v.offset = s.offset
        v.source_files = files
    return g


class _Stats:
    """Missing count, range and runs of missing samples of one channel,
    accumulated block by block in stream order."""

    def __init__(self, gap_samples):
        self.gap_samples = gap_samples
        self.n_nan = 0
        self.lo, self.hi = math.inf, -math.inf
        self.runs = []  # only runs of at least gap_samples: memory stays bounded
        self.open = None  # start index of a run reaching the end of the last block
        self._runs = np.empty((missing_runs.MAX_RUNS, 2), dtype=np.int64)

    def _close(self, s, e):
        if e - s >= self.gap_samples:
            self.runs.append((s, e))

    def add(self, x, a):
        if x.size == 0:
            return
        x = np.ascontiguousarray(x, dtype=np.float32)
        k, lo, hi, nr = missing_runs.block_summary(x, self.gap_samples, self._runs)
        if k < x.size:
            self.lo, self.hi = min(self.lo, float(lo)), max(self.hi, float(hi))
        if k == 0:  # the common case: nothing missing
            if self.open is not None:
                self._close(self.open, a)
                self.open = None
            return
        self.n_nan += k
        if nr >= 0:
            starts = self._runs[:nr, 0] + a
            ends = self._runs[:nr, 1] + a
        else:  # many long runs in one block: from the indices of every missing sample
            idx = np.flatnonzero(np.isnan(x))
            breaks = np.flatnonzero(np.diff(idx) != 1)
            starts = idx[np.concatenate([[0], breaks + 1])] + a
            ends = idx[np.concatenate([breaks, [k - 1]])] + 1 + a
        if self.open is not None and (starts.size == 0 or starts[0] != a):
            self._close(self.open, a)
            self.open = None
        end = a + x.size
        keep = (ends - starts >= self.gap_samples) | (starts == a) | (ends == end)  # short runs need no Python
        for s, e in zip(starts[keep].tolist(), ends[keep].tolist()):
            if s == a and self.open is not None:
                s, self.open = self.open, None
            if e == end:
                self.open = s
            else:
                self._close(s, e)

    def result(self, n, tvar):
        if self.open is not None:
            self._close(self.open, n)
            self.open = None
        spans = [(float(tvar[s]), float(tvar[e - 1]), e - s) for s, e in self.runs]
        constant = self.hi - self.lo <= 0
        return dict(missing=self.n_nan / max(1, n), dead=(self.n_nan == n) or constant, all_nan=(self.n_nan == n),
                    constant=self.lo if constant and self.n_nan < n else None, gaps=spans)


def _write_stream(g, st: Stream, manifest: Manifest, progress, gap_samples):
    """Write every part of a stream; returns the per-channel statistics."""
    scale = {c: _calibration(manifest.sensor(c)) for c in st.channels}
    tvar = g.variables["time"]
    variables = {c: g.variables[c] for c in st.channels}
    for v in [tvar, *variables.values()]:
        v.set_auto_maskandscale(False)  # values are final: no masking work on the way out
    stats = {c: _Stats(gap_samples) for c in st.channels}
    filled = False
    for pp in st.planned:
        part = pp.part
        for block in part.blocks(st.channels, on_bytes=progress, scale=scale):
            values = block.values
            m = block.time.size
            lo = min(max(0, pp.n_overlap - block.start), m)  # rows before `lo` overlap earlier files
            if lo > 0:
                filled |= _merge_overlap(st, pp, block, np.arange(lo), values, g, manifest.folder)
            if lo < m:
                a = pp.start + block.start + lo - pp.n_overlap
                b = a + (m - lo)
                tvar[a:b] = block.time[lo:] if lo else block.time
                for c in st.channels:
                    x = values[c][lo:] if lo else values[c]
                    variables[c][a:b] = x
                    stats[c].add(x, a)
    if filled:  # samples written earlier were completed from an overlapping file: count again
        return _channel_stats(g, st, gap_samples)
    return {c: stats[c].result(st.n, tvar) for c in st.channels}


def _channel_stats(g, st: Stream, gap_samples):
    """The statistics of :class:`_Stats`, read back from the file slice by slice."""
    out = {}
    for c in st.channels:
        var = g.variables[c]
        acc = _Stats(gap_samples)
        for a in range(0, st.n, _STATS_SLICE):
            acc.add(np.asarray(var[a: a + _STATS_SLICE], dtype=np.float32), a)
        out[c] = acc.result(st.n, g.variables["time"])
    return out


def _passages(manifest: Manifest):
    ps = manifest.passages
    if not ps:
        return None
    layouts = [axle_layout(p.vehicles, manifest.vehicles) for p in ps]
    n_ax = max(lay.n_axles for lay in layouts)
    labels = []
    for s in manifest.sensors:
        if s.sleeper not in labels:
            labels.append(s.sleeper)
    off = np.full((len(ps), n_ax), np.nan)
    veh = np.full((len(ps), n_ax), "", dtype=object)
    for i, lay in enumerate(layouts):
        off[i, : lay.n_axles] = lay.relative_to_first_axle()
        veh[i, : lay.n_axles] = [lay.vehicle[j] for j in lay.vehicle_index]
    return data_schema.passages_dataset(
        [p.passage for p in ps], [p.t_start_s for p in ps], [p.t_end_s for p in ps], [p.consist for p in ps],
        [p.direction for p in ps], source="crew", speed_kmh_crew=[p.speed_kmh for p in ps],
        axle_offset_m=off, axle_vehicle=veh, axle_time_s=np.full((len(ps), n_ax, len(labels)), np.nan),
        sleeper_label=labels)


def _root_attrs(manifest: Manifest, now: str):
    c, t = manifest.campaign, manifest.track
    return {
        "Conventions": layout.CONVENTIONS,
        "title": f"Track field campaign {c['id']}" + (f" ({c['section']})" if c.get("section") else ""),
        "campaign_id": str(c["id"]),
        "section": str(c.get("section", "")),
        "start_time": c["start_time"],
        "notes": str(c.get("notes", "")),
        "track_sleeper_spacing_m": float(t["sleeper_spacing_m"]),
        "track_sleeper_length_m": float(t["sleeper_length_m"]),
        "track_rail": str(t.get("rail", "")),
        "track_rail_mass_kg_m": float(t["rail_mass_kg_m"]),
        "track_ballast_depth_m": float(t["ballast_depth_m"]),
        "track_gauge_m": float(t["gauge_m"]),
        "manifest_json": json.dumps(manifest.raw, sort_keys=True),
        "loadshare_version": __version__,
        "ingest_time": now,
        "history": f"{now} loadshare {__version__} ingest {manifest.folder.name}",
        # CF 2.6.2: who measured, how, and where the layout is written down (the manifest may say)
        "institution": str(c.get("institution", "not given in campaign.toml")),
        "source": f"track field measurement: {', '.join(sorted({p.suffix.lstrip('.').lower() for p in manifest.files}))} "
                  f"logs of displacement, acceleration and rail-seat load transducers",
        "references": str(c.get("references", layout.REFERENCES)),
    }


def ingest_campaign(folder, output, *, chunk_samples=CHUNK_SAMPLES, compress=0, gap_s=GAP_S,
                    block_bytes=None, progress=None, strict=False, format: str | None = None,
                    reader_options: dict | None = None) -> Path:
    """Read the campaign folder ``folder`` into the campaign file ``output``.

    Parameters
    ----------
    chunk_samples : netCDF chunk length along time [samples]
    compress : zlib level 0 (none, default) .. 9
    gap_s : a run of missing samples at least this long [s] is a reported gap
    block_bytes : CSV read block [bytes] (bounds the memory; default 16 MiB)
    progress : True/False to force the progress display on stderr, None: only
        for inputs of 256 MB or more
    strict : refuse a log whose unit for a channel (TDMS ``unit_string``)
        contradicts sensors.csv, instead of warning

    Returns the output path.  Raises :class:`InputError` on bad input, in
    which case no output (and no temporary file) is left.
    """
    folder = Path(folder)
    output = Path(output)
    if not gap_s > 0:
        raise InputError(f"gap length {gap_s} s must be positive", key="--gap-s")
    if int(chunk_samples) < 1:
        raise InputError(f"chunk length {chunk_samples} must be at least one sample", key="--chunk-samples")
    manifest = read_manifest(folder)
    if not output.parent.is_dir():
        raise InputError("output folder does not exist", file=output.parent)
    inputs = {p.resolve() for p in manifest.files}
    if output.resolve() in inputs or output.resolve() in {(folder / n).resolve() for n in
                                                          ("campaign.toml", "sensors.csv", "passages.csv")}:
        raise InputError("output would overwrite an input file", file=output)
    opts = {} if block_bytes is None else {"block_bytes": int(block_bytes)}
    opts.update(reader_options or {})
    logs = [read_log(p, format, **opts) for p in manifest.files]
    streams, findings = plan_streams(manifest, logs)
    findings += unit_findings(manifest, logs, streams, strict=strict)
    warn_findings(findings)
    prog = Progress(sum(log.size_bytes for log in logs), enabled=progress)
    now = datetime.now(timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")

    root = None
    try:
        with atomic_path(output) as tmp:
            try:
                root = netCDF4.Dataset(tmp, "w", format="NETCDF4")
                root.set_fill_off()  # every sample is written: no pre-fill of the chunks
                root.setncatts(_root_attrs(manifest, now))
                stats = {}
                for st in streams:
                    g = _create_stream(root, st, manifest, chunk_samples, compress)
                    stats.update(_write_stream(g, st, manifest, prog, max(2, int(math.ceil(gap_s / st.dt)))))
                root.close()
                root = None
            finally:
                if root is not None:
                    with contextlib.suppress(Exception):  # the error that got us here is the one to report
                        root.close()
            prog.finish()
            _append_tables(tmp, manifest, logs, streams, stats, findings)
            tree = data_schema.open_campaign(tmp, indexes=False)  # reading the time indexes would cost a pass
            try:
                problems = data_schema.validate(tree)
            finally:
                tree.close()
            if problems:
                raise RuntimeError("ingest wrote an invalid campaign: " + "; ".join(map(str, problems[:5])))
    except OSError as exc:
        if isinstance(exc, FileNotFoundError) and exc.filename and Path(exc.filename).resolve() in inputs:
            raise InputError("log file disappeared during the ingest", file=exc.filename) from None
        raise InputError(f"cannot write the campaign file ({exc.strerror or exc})", file=output) from None
    return output


def _append_tables(tmp, manifest: Manifest, logs, streams, stats, findings):
    folder = manifest.folder
    stream_of = {c: st.name for st in streams for c in st.channels}
    status = []
    for s in manifest.sensors:
        info = stats[s.channel]
        if info["dead"]:
            why = "every sample is missing" if info["all_nan"] else f"constant at {info['constant']:.6g} {layout.QUANTITY_UNITS[s.quantity]}"
            warnings.warn(f"channel {s.channel}: dead transducer ({why}); kept with status = dead",
                          DataQualityWarning, stacklevel=3)
            findings.append(dict(channel=s.channel, stream=stream_of[s.channel], kind="dead", detail=why))
        if info["gaps"] and not info["all_nan"]:  # an all-missing channel is reported as dead
            longest = max(g[1] - g[0] for g in info["gaps"])
            warnings.warn(f"channel {s.channel}: {len(info['gaps'])} gap(s) of missing samples, the longest "
                          f"{longest:.3g} s; kept as missing", DataQualityWarning, stacklevel=3)
            for t0, t1, n in info["gaps"]:
                findings.append(dict(channel=s.channel, stream=stream_of[s.channel], kind="gap", t_start_s=t0,
                                     t_end_s=t1, detail=f"{n} missing samples"))
        status.append("dead" if info["dead"] else "ok")
    ss = manifest.sensors
    sensors = data_schema.sensors_dataset(
        [s.channel for s in ss], [s.quantity for s in ss], [s.unit for s in ss], [s.sleeper for s in ss],
        [s.x_m for s in ss], [s.y_m for s in ss], [s.side for s in ss], [s.depth_m for s in ss],
        [s.gain for s in ss], [s.offset for s in ss], [stream_of[s.channel] for s in ss], status,
        [stats[s.channel]["missing"] for s in ss])
    vehicles = data_schema.vehicles_dataset({
        k: dict(axle_positions_m=v.axle_positions_m, axle_load_N=v.axle_load_N,
                front_overhang_m=v.front_overhang_m, length_m=v.length_m) for k, v in manifest.vehicles.items()})
    prov_files = [(folder / "campaign.toml", "toml"), (folder / "sensors.csv", "csv")]
    if (folder / "passages.csv").exists():
        prov_files.append((folder / "passages.csv", "csv"))
    paths, shas, sizes, fmts = [], [], [], []
    from loadshare.ingest.readers.base import LogFile
    for p, fmt in prov_files:
        lf = LogFile(path=p, format=fmt, plugin=None, size_bytes=p.stat().st_size)
        paths.append(_rel(p, folder)); shas.append(lf.digest()); sizes.append(lf.size_bytes); fmts.append(fmt)
    for log in logs:
        paths.append(_rel(log.path, folder)); shas.append(log.digest()); sizes.append(log.size_bytes)
        fmts.append(log.format)
    groups = {layout.SENSORS: sensors, layout.VEHICLES: vehicles,
              layout.PROVENANCE: data_schema.provenance_dataset(paths, shas, sizes, fmts),
              layout.QUALITY: data_schema.quality_dataset(findings)}
    passages = _passages(manifest)
    if passages is not None:
        groups[layout.PASSAGES] = passages
    for name, ds in groups.items():
        ds.to_netcdf(tmp, mode="a", group=name, engine="netcdf4")
