"""A self-contained HTML report of a campaign (figures embedded as PNG).

Sections: campaign and track, passages with speeds, sleeper displacement
histories (paper Figs. 7 and 9), sharing ratios with 95 % intervals and
fitted curves beside their tables (Figs. 8 and 10, Tables 1 and 2), track
models (kN/mm), rail-seat cross-check, ballast acceleration and rail-seat
load per wheel (Figs. 15 and 16b), extra sections (the residual loop), data
quality grouped by kind and place, provenance; a table of contents first.
The page is ``templates/campaign.html.j2`` inside ``templates/page.html.j2``.
"""
from __future__ import annotations

import datetime as _dt

from loadshare import __version__
from loadshare.report import figures as F
from loadshare.report import tables as T
from loadshare.report.templating import page, render
from loadshare.sharing import acceleration as acc


def ratio_blocks(js: dict):
    """``(single, dual)``: ``{estimate name: block}`` of the single- and dual-axle
    ratios in the share JSON (dual is ``{}`` without a dual-axle analysis)."""
    single = {"influence line": js["single"]}
    if "paper" in js["single"]:
        single["paper's procedure"] = js["single"]["paper"]
    dual = {}
    if "ratio_pct" in js["dual"]:
        dual = {"influence line": js["dual"]}
        for key, name in (("paper", "paper's procedure"), ("direct", "every bogie")):
            if key in js["dual"]:
                dual[name] = js["dual"][key]
    return single, dual


def methods_text(blocks: dict) -> str:
    """What each short estimate name of a ratio table stands for."""
    return "; ".join(f"{name}: {b['method']}" for name, b in blocks.items() if b.get("method"))


def track_rows(attrs) -> list:
    return [["campaign", attrs.get("campaign_id", "")], ["section", attrs.get("section", "") or "–"],
            ["start", attrs.get("start_time", "")], ["rail", attrs.get("track_rail", "")],
            ["sleeper spacing [m]", T.num(attrs.get("track_sleeper_spacing_m"), 3)],
            ["sleeper length [m]", T.num(attrs.get("track_sleeper_length_m"), 3)],
            ["ballast depth [m]", T.num(attrs.get("track_ballast_depth_m"), 3)],
            ["gauge [m]", T.num(attrs.get("track_gauge_m"), 3)]]


def passage_rows(res) -> list:
    return [[p.passage, f"{p.direction:+d}", T.num(p.speed_kmh, 1), T.num(p.speed_kmh_crew, 0),
             p.consist, str(p.layout.n_axles), p.source] for p in res.passages]


def rail_seat_rows(js) -> list:
    return [[r["channel"], r["sleeper"], r["side"], T.num(r["share_direct_pct"]),
             T.num(r["share_from_displacement_pct"]), T.num(r["difference_pct"])]
            for r in js["rail_seat_check"]]


def meta_line(attrs) -> str:
    return (f"section {attrs.get('section', '') or '–'} · start {attrs.get('start_time', '')} · "
            f"loadshare {__version__} · made {_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC")


def build_report(tree, res, extra_sections=()) -> str:
    """The report as one HTML string. ``extra_sections`` are HTML fragments
    (e.g. :func:`loadshare.report.loop_html.html_section`) placed before the
    data quality; their ``<h2 id>`` headings join the table of contents."""
    from markupsafe import Markup

    a = tree.attrs
    js = res.to_json()
    single, dual = ratio_blocks(js)
    fig = {"displacement": F.to_png_base64(F.displacement_histories(res)),
           "influence": F.to_png_base64(F.influence_line(res)),
           "single": F.to_png_base64(F.single_ratios(res)),
           "dual": F.to_png_base64(F.dual_ratios(res)) if dual else None,
           "acc_peaks": None, "spectrum": None, "load_history": None, "load_peaks": None}
    acc_rows = []
    dfa = acc.per_wheel(tree, res.passages, "acceleration")
    if not dfa.empty:
        fig["acc_peaks"] = F.to_png_base64(F.per_wheel_peaks(dfa, "ballast acceleration, peak per wheel"))
        acc_rows = [[ch, T.num(v["peak_min"], 3), T.num(v["peak_max"], 3), T.num(v["peak_mean"], 3),
                     T.num(v["rms_mean"], 3), str(v["n_wheels"])] for ch, v in acc.summary(dfa).items()]
        spec = acc.spectra(tree, res.passages)
        if spec:
            fig["spectrum"] = F.to_png_base64(F.spectrum(spec))
    load_caption = ""
    dfl = acc.per_wheel(tree, res.passages, "rail_seat_load")
    if not dfl.empty:
        ch = dfl["channel"].iloc[0]
        fig["load_history"] = F.to_png_base64(F.signal_history(tree, ch, res.passages[-1], 1e-3, "kN"))
        fig["load_peaks"] = F.to_png_base64(F.per_wheel_peaks(dfl, "rail-seat load, peak per wheel"))
        load_caption = f"Rail-seat load {ch} over passage {res.passages[-1].passage}."
    mh, mr, mn = T.model_table(js["models"])
    body = render(
        "campaign.html.j2", track_rows=track_rows(a), notes=a.get("notes", ""), passage_rows=passage_rows(res),
        applied=list(res.applied), fig=fig,
        single=dict(zip(("header", "rows"), T.ratio_table(single)), methods=methods_text(single)),
        dual=dict(zip(("header", "rows"), T.ratio_table(dual)), methods=methods_text(dual)) if dual else None,
        models={"header": mh, "rows": mr, "notes": mn}, rail_seat=rail_seat_rows(js),
        acceleration=acc_rows, load_caption=load_caption,
        extra=[Markup(s) for s in extra_sections],
        quality=T.quality_groups(tree, res.passages), quality_header=T.QUALITY_HEADER,
        provenance=T.provenance_rows(tree), provenance_header=T.PROVENANCE_HEADER,
        ingest_time=a.get("ingest_time", ""), ingest_version=a.get("loadshare_version", ""),
        version=__version__, made=f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC")
    return page(f"Sleeper load sharing: {a.get('campaign_id', '')}", body, meta_line(a))


def write_report(path, tree, res, extra_sections=()):
    from loadshare.atomic import write_text

    return write_text(path, build_report(tree, res, extra_sections))
