"""A self-contained HTML report of a campaign (figures embedded as PNG).

Sections: campaign and track, passages with speeds, sleeper displacement
histories (paper Figs. 7 and 9), sharing ratios with 95 % intervals and
fitted curves (Figs. 8 and 10), the ratio tables (Tables 1 and 2 style),
track models, rail-seat cross-check, ballast acceleration and rail-seat load
per wheel (Figs. 15 and 16b), data-quality findings and provenance.
Optional extra sections (the residual loop) are appended as given.
"""
from __future__ import annotations

import datetime as _dt
import html

import numpy as np

import data_schema

from loadshare import __version__
from loadshare.sharing import acceleration as acc
from loadshare.report import figures as F

CSS = """
body{font-family:system-ui,Segoe UI,Helvetica,Arial,sans-serif;max-width:1000px;margin:2em auto;color:#222}
h1{font-size:1.6em} h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em} td,th{border:1px solid #bbb;padding:.25em .55em;text-align:right}
th{background:#f0f0f0} td.l,th.l{text-align:left} img{max-width:100%} .muted{color:#666;font-size:.85em}
.warn{color:#8a4b00}
"""


def esc(x) -> str:
    return html.escape(str(x))


def table(header, rows, left_cols=(0,)) -> str:
    h = "".join(f"<th class='{'l' if i in left_cols else ''}'>{esc(c)}</th>" for i, c in enumerate(header))
    body = "".join("<tr>" + "".join(f"<td class='{'l' if i in left_cols else ''}'>{esc(c)}</td>"
                                    for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def img(fig, alt="") -> str:
    return f"<img alt='{esc(alt)}' src='data:image/png;base64,{F.to_png_base64(fig)}'/>"


def _fmt(v, nd=2):
    try:
        return f"{float(v):.{nd}f}"
    except (TypeError, ValueError):
        return str(v)


def _ratio_table(blocks, caption):
    """Tables 1/2 style: one row per method, one column per sleeper, ratio [low, high]."""
    first = next(iter(blocks.values()))
    header = ["estimate"] + [f"Sleeper {s}" for s in first["sleepers"]] + ["reduced"]
    rows = []
    for name, b in blocks.items():
        cells = [f"{r:.2f} % [{c[0]:.1f}, {c[1]:.1f}]" for r, c in zip(b["ratio_pct"], b["ci95_pct"])]
        rows.append([name] + cells + [b.get("reduced", "")])
    return f"<p><b>{esc(caption)}</b></p>" + table(header, rows, left_cols=(0,))


def _quality_rows(tree, res):
    rows = []
    try:
        q = tree["quality"].to_dataset()
        files = q["file"].values if "file" in q.variables else None
        for i in range(q.sizes.get("finding", 0)):
            where = str(q["channel"].values[i])
            if files is not None and str(files[i]) and q["kind"].values[i] != "file_gap":
                where += f" in {files[i]}"  # a file gap's detail names its files already
            rows.append([str(q["kind"].values[i]), where,
                         _fmt(q["t_start_s"].values[i], 1), _fmt(q["t_end_s"].values[i], 1),
                         str(q["detail"].values[i])])
    except KeyError:
        pass
    for p in res.passages:
        for n in p.notes:
            rows.append(["passage", p.passage, _fmt(p.t_start_s, 1), _fmt(p.t_end_s, 1), n])
    return rows


def _provenance_rows(tree):
    try:
        pv = tree["provenance"].to_dataset()
    except KeyError:
        return []
    return [[str(pv["path"].values[i]), str(pv["sha256"].values[i])[:16] + "...",
             int(pv["size_bytes"].values[i]), str(pv["format"].values[i])]
            for i in range(pv.sizes.get("source_file", 0))]


def build_report(tree, res, extra_sections=()) -> str:
    """The report as one HTML string."""
    a = tree.attrs
    js = res.to_json()
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>loadshare report "
             f"{esc(a.get('campaign_id', ''))}</title><style>{CSS}</style></head><body>"]
    parts.append(f"<h1>Sleeper load sharing: {esc(a.get('campaign_id', ''))}</h1>")
    parts.append(f"<p class='muted'>section {esc(a.get('section', ''))}; start {esc(a.get('start_time', ''))}; "
                 f"loadshare {esc(__version__)}; report made {_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC</p>")
    parts.append("<h2>Track</h2>" + table(["item", "value"], [
        ["rail", a.get("track_rail", "")], ["sleeper spacing [m]", a.get("track_sleeper_spacing_m", "")],
        ["sleeper length [m]", a.get("track_sleeper_length_m", "")],
        ["ballast depth [m]", a.get("track_ballast_depth_m", "")], ["gauge [m]", a.get("track_gauge_m", "")]]))

    parts.append("<h2>Passages</h2>")
    parts.append(table(["passage", "direction", "speed [km/h]", "crew speed [km/h]", "consist", "axles", "source"],
                       [[p.passage, f"{p.direction:+d}", f"{p.speed_kmh:.1f}",
                         "" if not np.isfinite(p.speed_kmh_crew) else f"{p.speed_kmh_crew:.0f}",
                         p.consist, p.layout.n_axles, p.source] for p in res.passages]))
    parts.append("<p class='muted'>Processing: " + "; ".join(esc(x) for x in res.applied) + ".</p>")

    parts.append("<h2>Sleeper displacement</h2>")
    parts.append(img(F.displacement_histories(res), "sleeper displacement histories"))
    parts.append(img(F.influence_line(res), "influence line"))

    parts.append("<h2>Load sharing ratios</h2>")
    parts.append(img(F.single_ratios(res), "single-axle ratios"))
    blocks = {"every axle (influence line)": js["single"]}
    if "paper" in js["single"]:
        blocks["paper's procedure"] = js["single"]["paper"]
    parts.append(_ratio_table(blocks, "Single axle (Table 1 style), ratio with 95 % interval over passages"))
    if "ratio_pct" in js["dual"]:
        parts.append(img(F.dual_ratios(res), "dual-axle ratios"))
        blocks = {"bogie superposed (influence line)": js["dual"]}
        for key in ("paper", "direct"):
            if key in js["dual"]:
                blocks[js["dual"][key]["method"]] = js["dual"][key]
        parts.append(_ratio_table(blocks, "Dual axle (Table 2 style), 200 % total, 95 % interval over passages"))

    parts.append("<h2>Track models</h2>")
    rows = []
    for name, m in js["models"].items():
        for k, v in m.items():
            if isinstance(v, (list, tuple)):
                v = ", ".join(_fmt(x, 4 if abs(float(x)) < 10 else 0) if isinstance(x, (int, float)) else str(x) for x in v)
            elif isinstance(v, float):
                v = f"{v:.4g}"
            rows.append([name, k, v])
    parts.append(table(["model", "parameter", "value"], rows, left_cols=(0, 1, 2)))

    if js["rail_seat_check"]:
        parts.append("<h2>Rail-seat load: direct vs from displacement</h2>")
        parts.append("<p class='muted'>Direct: twice the rail-seat load influence line at the sleeper (a rail seat "
                     "carries one wheel), as a share of the wheel load. From displacement: the Eq. 2 ratio of the "
                     "loaded sleeper, which normalises over the five sleepers of the influence range; where the "
                     "sleepers beyond them lift slightly, the direct share is the larger.</p>")
        parts.append(table(["channel", "sleeper", "side", "direct share [%]", "from displacement [%]", "difference [pp]"],
                           [[r["channel"], r["sleeper"], r["side"], _fmt(r["share_direct_pct"]),
                             _fmt(r["share_from_displacement_pct"]), _fmt(r["difference_pct"])]
                            for r in js["rail_seat_check"]]))

    dfa = acc.per_wheel(tree, res.passages, "acceleration")
    if not dfa.empty:
        parts.append("<h2>Ballast acceleration per wheel</h2>")
        parts.append(img(F.per_wheel_peaks(dfa, "ballast acceleration, peak per wheel"), "acceleration per wheel"))
        s = acc.summary(dfa)
        parts.append(table(["channel", "peak min [g]", "peak max [g]", "peak mean [g]", "RMS mean [g]", "wheels"],
                           [[ch, _fmt(v["peak_min"], 3), _fmt(v["peak_max"], 3), _fmt(v["peak_mean"], 3),
                             _fmt(v["rms_mean"], 3), v["n_wheels"]] for ch, v in s.items()]))
        spec = acc.spectra(tree, res.passages)
        if spec:
            parts.append(img(F.spectrum(spec), "acceleration spectra"))
    dfl = acc.per_wheel(tree, res.passages, "rail_seat_load")
    if not dfl.empty:
        parts.append("<h2>Rail-seat load per wheel</h2>")
        ch = dfl["channel"].iloc[0]
        parts.append(img(F.signal_history(tree, ch, res.passages[-1], 1e-3, "kN"), "rail-seat load"))
        parts.append(img(F.per_wheel_peaks(dfl, "rail-seat load, peak per wheel"), "load per wheel"))

    parts.append("<h2>Data quality</h2>")
    q = _quality_rows(tree, res)
    parts.append(table(["kind", "where", "from [s]", "to [s]", "detail"], q, left_cols=(0, 1, 4))
                 if q else "<p>No findings.</p>")
    for sec in extra_sections:
        parts.append(sec)
    parts.append("<h2>Provenance</h2>")
    pr = _provenance_rows(tree)
    parts.append(table(["file", "sha256", "bytes", "format"], pr, left_cols=(0, 1, 3)) if pr else "<p>none recorded</p>")
    parts.append(f"<p class='muted'>ingested {esc(a.get('ingest_time', ''))} by loadshare "
                 f"{esc(a.get('loadshare_version', ''))}</p>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(path, tree, res, extra_sections=()):
    from loadshare.atomic import write_text

    return write_text(path, build_report(tree, res, extra_sections))
