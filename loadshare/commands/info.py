"""``loadshare info FILE.nc``: a readable summary of a campaign file."""
from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

import data_schema
from data_schema import layout

from loadshare.ingest import findings
from loadshare.errors import InputError


def add_arguments(parser):
    parser.add_argument("file", type=Path, help="campaign netCDF file (from loadshare ingest)")
    parser.add_argument("--max-gaps", type=int, default=20,
                        help="list at most this many long gaps in the text summary (default 20)")
    parser.add_argument("--json", nargs="?", const="-", default=None, metavar="OUT.json",
                        help="write the summary as JSON instead of text: to standard output when given "
                             "alone or as '-', else to this file")


def _f(x, fmt=".3f"):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "-" if math.isnan(x) else format(x, fmt)


def summary(tree, max_gaps=20) -> str:
    """The text printed by ``loadshare info``."""
    a = tree.attrs
    lines = [f"campaign   {a.get('campaign_id', '?')}  section {a.get('section', '') or '-'}",
             f"start      {a.get('start_time', '?')}",
             f"track      sleeper spacing {_f(a.get('track_sleeper_spacing_m'))} m, sleeper length "
             f"{_f(a.get('track_sleeper_length_m'))} m, rail {a.get('track_rail', '') or '-'} "
             f"({_f(a.get('track_rail_mass_kg_m'), '.2f')} kg/m), ballast depth {_f(a.get('track_ballast_depth_m'))} m, "
             f"gauge {_f(a.get('track_gauge_m'))} m"]
    if a.get("notes"):
        lines.append(f"notes      {a['notes']}")
    lines.append("")
    lines.append("streams")
    for name, node in tree[layout.SIGNALS].children.items():
        t = node.ds["time"]
        n = t.shape[0]
        t0, t1 = float(t[0]), float(t[-1])
        nch = len(node.ds.data_vars)
        lines.append(f"  {name:<18} {float(node.attrs['sample_rate_hz']):>9.6g} Hz  {n:>10d} samples  "
                     f"{t0:.3f} .. {t1:.3f} s ({t1 - t0:.1f} s)  {nch} channels")
        lines.append(f"  {'':<18} files: {node.attrs.get('files', '')}")
    lines.append("")
    sf = data_schema.sensors_frame(tree)
    lines.append("channels")
    lines.append(f"  {'channel':<10} {'quantity':<15} {'unit':<6} {'raw':<5} {'sleeper':<7} {'side':<4} "
                 f"{'x_m':>8} {'y_m':>7} {'depth_m':>7}  {'stream':<16} {'status':<6} {'missing':>8}")
    for ch, r in sf.iterrows():
        lines.append(f"  {ch:<10} {r['quantity']:<15} {r['units']:<6} {r['raw_unit']:<5} {r['sleeper']:<7} "
                     f"{r['side']:<4} {_f(r['x_m']):>8} {_f(r['y_m']):>7} {_f(r['depth_m']):>7}  {r['stream']:<16} "
                     f"{r['status']:<6} {100 * float(r['missing_fraction']):>7.2f}%")
    if layout.QUALITY in tree.children:
        q = tree[layout.QUALITY].ds
        kinds = np.asarray(q["kind"].values).astype(str)
        lines.append("")
        gaps = np.flatnonzero(np.isin(kinds, ["gap", "file_gap"]))
        lines.append(f"long gaps ({gaps.size})")
        for i in gaps[:max_gaps]:
            who = str(q["channel"].values[i]) or f"stream {q['stream'].values[i]}"
            t0, t1 = float(q["t_start_s"].values[i]), float(q["t_end_s"].values[i])
            lines.append(f"  {who:<18} {t0:.3f} .. {t1:.3f} s ({t1 - t0:.3f} s)  {q['detail'].values[i]}")
        if gaps.size > max_gaps:
            lines.append(f"  ... and {gaps.size - max_gaps} more")
        other = np.flatnonzero(~np.isin(kinds, ["gap", "file_gap"]))
        if other.size:
            # one line per channel and kind: a channel missing from sensors.csv
            # in 200 files is one line naming how many and the first few
            cols = [c for c in ("channel", "stream", "kind", "detail", "file") if c in q.variables]
            rows = [{c: str(q[c].values[i]) for c in cols} for i in other]
            lines.append("other findings")
            for g in findings.group(rows):
                lines.append(f"  {g.kind:<16} {g.channel or g.stream:<10} {g.line()}")
    lines.append("")
    pf = data_schema.passages_frame(tree)
    lines.append(f"passages ({len(pf)})")
    for pid, r in pf.iterrows():
        d = "+1" if int(r["direction"]) > 0 else "-1"
        lines.append(f"  {pid:<10} {float(r['t_start_s']):9.3f} .. {float(r['t_end_s']):9.3f} s  dir {d}  "
                     f"crew {_f(r['speed_kmh_crew'], '.1f')} km/h  data {_f(float(r['speed_mps']) * 3.6, '.1f')} km/h  "
                     f"{r['source']:<5} {r['consist']}")
    veh = data_schema.vehicles(tree)
    lines.append("")
    lines.append(f"vehicles ({len(veh)})")
    for name, v in veh.items():
        lines.append(f"  {name:<10} {len(v['axle_positions_m'])} axles, {v['axle_load_N'] / 1e3:.1f} kN/axle, "
                     f"length {v['length_m']:.3f} m")
    lines.append("")
    lines.append(f"provenance  loadshare {a.get('loadshare_version', '?')}, ingested {a.get('ingest_time', '?')}")
    if layout.PROVENANCE in tree.children:
        p = tree[layout.PROVENANCE].ds
        for i in range(p.sizes["source_file"]):
            lines.append(f"  {str(p['path'].values[i]):<32} {str(p['format'].values[i]):<5} "
                         f"{int(p['size_bytes'].values[i]):>14,d} B  sha256 {str(p['sha256'].values[i])[:16]}…")
    return "\n".join(lines)


def _num(x):
    """A JSON number (NaN -> None) or the text as it is."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return None if math.isnan(v) else v


def as_json(tree) -> dict:
    """What ``loadshare info`` prints, as a JSON-ready mapping (SI units, as in the file).

    Keys: ``campaign`` (the root attributes), ``streams``, ``channels``,
    ``findings`` (grouped per channel and kind; ``gaps`` lists every long
    gap), ``passages``, ``vehicles``, ``provenance``.
    """
    a = tree.attrs
    out = {"campaign": {k: (v.item() if hasattr(v, "item") else v) for k, v in a.items()}, "streams": {}}
    for name, node in tree[layout.SIGNALS].children.items():
        t = node.ds["time"]
        out["streams"][name] = {"sample_rate_hz": float(node.attrs["sample_rate_hz"]), "n_samples": int(t.shape[0]),
                                "t_start_s": float(t[0]), "t_end_s": float(t[-1]),
                                "channels": sorted(str(v) for v in node.ds.data_vars),
                                "files": str(node.attrs.get("files", ""))}
    sf = data_schema.sensors_frame(tree)
    out["channels"] = {ch: {k: _num(v) if k in ("x_m", "y_m", "depth_m", "missing_fraction") else str(v)
                            for k, v in r.items()} for ch, r in sf.iterrows()}
    gaps, grouped = [], []
    if layout.QUALITY in tree.children:
        q = tree[layout.QUALITY].ds
        cols = [c for c in ("channel", "stream", "kind", "detail", "file") if c in q.variables]
        rows = [{c: str(q[c].values[i]) for c in cols} | {"t_start_s": _num(q["t_start_s"].values[i]),
                                                         "t_end_s": _num(q["t_end_s"].values[i])}
                for i in range(q.sizes.get("finding", 0))]
        gaps = [r for r in rows if r["kind"] in ("gap", "file_gap")]
        grouped = [{"kind": g.kind, "channel": g.channel, "stream": g.stream, "count": g.count,
                    "details": g.details, "files": g.files, "line": g.line()}
                   for g in findings.group([r for r in rows if r["kind"] not in ("gap", "file_gap")])]
    out["findings"] = {"gaps": gaps, "other": grouped}
    pf = data_schema.passages_frame(tree)
    out["passages"] = [{"passage": str(pid), "t_start_s": _num(r["t_start_s"]), "t_end_s": _num(r["t_end_s"]),
                        "direction": int(r["direction"]), "speed_kmh_crew": _num(r["speed_kmh_crew"]),
                        "speed_kmh": _num(float(r["speed_mps"]) * 3.6), "source": str(r["source"]),
                        "consist": str(r["consist"])} for pid, r in pf.iterrows()]
    out["vehicles"] = {name: {"n_axles": len(v["axle_positions_m"]), "axle_load_N": float(v["axle_load_N"]),
                              "length_m": float(v["length_m"])} for name, v in data_schema.vehicles(tree).items()}
    out["provenance"] = []
    if layout.PROVENANCE in tree.children:
        p = tree[layout.PROVENANCE].ds
        out["provenance"] = [{"path": str(p["path"].values[i]), "format": str(p["format"].values[i]),
                              "size_bytes": int(p["size_bytes"].values[i]), "sha256": str(p["sha256"].values[i])}
                             for i in range(p.sizes["source_file"])]
    return out


def run(args):
    try:
        tree = data_schema.open_campaign(args.file)
    except data_schema.CampaignFileError as exc:
        raise InputError(str(exc).split(": ", 1)[-1], file=args.file) from None
    try:
        problems = data_schema.validate(tree, deep=False)  # the layout, without reading every sample
        if problems:
            raise InputError(f"is not a valid campaign: {problems[0]}"
                             + (f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""),
                             file=args.file)
        try:
            if args.json is not None:
                from loadshare.commands._output import Outputs

                with Outputs(json=args.json) as out:
                    out.json(args.json, as_json(tree))
            else:
                print(summary(tree, args.max_gaps))
            sys.stdout.flush()
        except BrokenPipeError:  # `loadshare info f.nc | head` closed the pipe: not an error
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    finally:
        tree.close()
    return 0
