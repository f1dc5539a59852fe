"""The report as a PDF (matplotlib's PdfPages): a document, not a stack of figures.

A4 landscape pages: a title page (campaign, section, dates, tool version,
provenance), then one page per figure with its table beside it and a
caption under it, then the data quality and the provenance in full. Every
page has a running head (campaign, section) and "page i of n" at its foot.
The PDF's metadata name the campaign and the tool.
"""
from __future__ import annotations

import datetime as _dt

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402

from loadshare import __version__  # noqa: E402
from loadshare.atomic import atomic_path  # noqa: E402
from loadshare.report import figures as F  # noqa: E402
from loadshare.report import tables as T  # noqa: E402

A4_LANDSCAPE = (11.69, 8.27)
#: rows of a table drawn on one page before the rest is summarised
MAX_ROWS = 32


def _cells(rows, width=60):
    out = []
    for r in rows:
        line = []
        for c in r:
            s = str(c)
            line.append(s if len(s) <= width else s[: width - 1] + "…")
        out.append(line)
    return out


def _draw_table(ax, header, rows, title=None, fontsize=7.5, max_rows=MAX_ROWS):
    ax.axis("off")
    rows = list(rows)
    if len(rows) > max_rows:
        n = len(rows) - max_rows + 1
        rows = rows[: max_rows - 1] + [[f"… and {n} more rows (see the HTML report)"] + [""] * (len(header) - 1)]
    if not rows:
        ax.text(0, 1, "none", transform=ax.transAxes, va="top", fontsize=fontsize)
        return
    tab = ax.table(cellText=_cells(rows), colLabels=list(header), loc="upper left", cellLoc="left",
                   colLoc="left")
    tab.auto_set_font_size(False)
    tab.set_fontsize(fontsize)
    tab.auto_set_column_width(list(range(len(header))))
    tab.scale(1.0, 1.25)
    for (r, _), cell in tab.get_celld().items():
        cell.set_edgecolor("#c4c8d0")
        if r == 0:
            cell.set_facecolor("#eef1f6")
            cell.set_text_props(weight="bold")
    if title:
        ax.set_title(title, fontsize=fontsize + 1, loc="left")


class _Document:
    """Pages drawn once their count is known, so each can say "page i of n"."""

    def __init__(self, attrs):
        self.attrs = attrs
        self.pages = []  # (draw(fig), kind)

    def add(self, draw):
        self.pages.append(draw)

    def _frame(self, fig, i, n):
        a = self.attrs
        if i > 1:
            fig.text(0.04, 0.965, f"Sleeper load sharing · {a.get('campaign_id', '')} · section "
                                  f"{a.get('section', '') or '–'}", fontsize=8, color="0.35")
        fig.text(0.96, 0.025, f"page {i} of {n}", fontsize=8, color="0.35", ha="right")
        fig.text(0.04, 0.025, f"loadshare {__version__}", fontsize=8, color="0.35")

    def write(self, path, metadata):
        with PdfPages(path, metadata=metadata) as pdf:
            n = len(self.pages)
            for i, draw in enumerate(self.pages, start=1):
                fig = plt.figure(figsize=A4_LANDSCAPE)
                draw(fig)
                self._frame(fig, i, n)
                pdf.savefig(fig)
                plt.close(fig)


def _figure_page(title, plot, caption, header=None, rows=None, table_title=None, table_width=0.36):
    """A page: heading, the figure on the left (``plot(ax)``), its table on the right, caption below."""

    def draw(fig):
        fig.text(0.04, 0.91, title, fontsize=14, weight="bold")
        right = 0.96 - table_width - 0.03 if header else 0.96
        ax = fig.add_axes([0.07, 0.24, right - 0.09, 0.6])
        plot(ax)
        fig.text(0.07, 0.13, caption, fontsize=9, color="0.2", wrap=True, va="top")
        if header:
            tax = fig.add_axes([right + 0.03, 0.12, table_width, 0.72])
            _draw_table(tax, header, rows, table_title)

    return draw


def _tables_page(title, tables, intro=None):
    """A page of tables only: ``[(heading, header, rows)]`` stacked."""

    def draw(fig):
        fig.text(0.04, 0.91, title, fontsize=14, weight="bold")
        if intro:
            fig.text(0.04, 0.875, intro, fontsize=9, color="0.3")
        n = max(1, len(tables))
        h = 0.74 / n
        for k, (head, header, rows) in enumerate(tables):
            ax = fig.add_axes([0.04, 0.84 - (k + 1) * h + 0.02, 0.92, h - 0.04])
            _draw_table(ax, header, rows, head, max_rows=max(3, int(MAX_ROWS / n)))

    return draw


def _title_page(tree, res):
    a = tree.attrs
    made = f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC"
    prov = T.provenance_rows(tree)

    def draw(fig):
        fig.text(0.07, 0.83, "Sleeper load sharing", fontsize=26, weight="bold")
        fig.text(0.07, 0.77, f"campaign {a.get('campaign_id', '')}" + (f": {a['title']}" if a.get("title") else ""),
                 fontsize=15)
        facts = [("section", a.get("section", "") or "–"), ("campaign start", a.get("start_time", "")),
                 ("passages", f"{len(res.passages)} ({', '.join(p.passage for p in res.passages[:8])}"
                              f"{' …' if len(res.passages) > 8 else ''})"),
                 ("track", f"rail {a.get('track_rail', '')}, sleeper spacing "
                           f"{T.num(a.get('track_sleeper_spacing_m'), 3)} m, ballast depth "
                           f"{T.num(a.get('track_ballast_depth_m'), 3)} m"),
                 ("ingested", f"{a.get('ingest_time', '')} by loadshare {a.get('loadshare_version', '')}"),
                 ("report made", f"{made} by loadshare {__version__}"),
                 ("processing", "; ".join(res.applied))]
        y = 0.69
        for k, v in facts:
            fig.text(0.07, y, k, fontsize=10, color="0.35", va="top")
            fig.text(0.22, y, str(v), fontsize=10, wrap=True, va="top")
            y -= 0.04 if len(str(v)) < 110 else 0.065
        ax = fig.add_axes([0.07, 0.08, 0.86, y - 0.1])
        _draw_table(ax, T.PROVENANCE_HEADER, prov, f"Provenance: {len(prov)} source files", max_rows=10)

    return draw


def write_pdf(path, tree, res):
    """The report of ``res`` (a sharing result of ``tree``) as a PDF at ``path`` (atomic)."""
    from loadshare.report.html import passage_rows, rail_seat_rows, ratio_blocks
    from loadshare.sharing import acceleration as acc

    a = tree.attrs
    js = res.to_json()
    single, dual = ratio_blocks(js)
    doc = _Document(a)
    doc.add(_title_page(tree, res))
    last = res.passages[-1] if res.passages else None
    doc.add(_figure_page(
        "Sleeper displacement", lambda ax: F.displacement_histories(res, ax=ax),
        "Fig. 1. Sleeper displacement around the last axle of the last passage, against the axle's position "
        "past Sleeper 1 (as the paper's Figs. 7 and 9). Right: the passages of the campaign.",
        ["passage", "dir", "km/h", "crew", "consist", "axles", "source"], passage_rows(res), "Passages"))
    mh, mr, _ = T.model_table(js["models"])
    model_rows = []
    for r in mr:  # the model's name as a row of its own over its parameters: the table is narrow
        if r[0]:
            model_rows.append([r[0].upper(), "", "", ""])
        model_rows.append(r[1:])
    doc.add(_figure_page(
        "Influence line and track models", lambda ax: F.influence_line(res, ax=ax),
        "Fig. 2. Influence line deconvolved from every axle of every passage, per 100 kN of axle load, with "
        "the fitted Winkler beam. Right: the fitted track models (stiffness in kN/mm, track modulus in kN/mm "
        "per metre of rail).", mh[1:], model_rows, "Track models", table_width=0.4))
    sh, srows = T.ratio_table(single)
    doc.add(_figure_page(
        "Load sharing: single axle", lambda ax: F.single_ratios(res, ax=ax),
        "Fig. 3. Single-axle sharing ratios with their 95 % intervals over passages and the fitted Eq. 1 and "
        "Eq. 3 curves (the paper's Fig. 8). Right: ratio [%] (95 % interval), 100 % in total (Table 1 style).",
        sh, srows, "Single axle [%]"))
    if dual:
        dh, drows = T.ratio_table(dual)
        doc.add(_figure_page(
            "Load sharing: dual axle", lambda ax: F.dual_ratios(res, ax=ax),
            "Fig. 4. Dual-axle (bogie) sharing ratios with their 95 % intervals (the paper's Fig. 10). Right: "
            "ratio [%] (95 % interval), 200 % in total (Table 2 style).", dh, drows, "Dual axle [%]",
            table_width=0.45))
    dfa = acc.per_wheel(tree, res.passages, "acceleration")
    if not dfa.empty:
        rows = [[ch, T.num(v["peak_min"], 3), T.num(v["peak_max"], 3), T.num(v["peak_mean"], 3),
                 T.num(v["rms_mean"], 3), str(v["n_wheels"])] for ch, v in acc.summary(dfa).items()]
        doc.add(_figure_page(
            "Ballast acceleration per wheel",
            lambda ax: F.per_wheel_peaks(dfa, "ballast acceleration, peak per wheel", ax=ax),
            "Fig. 5. Peak ballast acceleration under each wheel of every passage (the paper's Fig. 16b). "
            "Right: per channel, in g.", ["channel", "min", "max", "mean", "RMS", "wheels"], rows,
            "Peaks per channel [g]", table_width=0.3))
    dfl = acc.per_wheel(tree, res.passages, "rail_seat_load")
    if not dfl.empty and last is not None:
        doc.add(_figure_page(
            "Rail-seat load per wheel", lambda ax: F.per_wheel_peaks(dfl, "rail-seat load, peak per wheel", ax=ax),
            "Fig. 6. Peak rail-seat load under each wheel of every passage (the paper's Fig. 15). Right: the "
            "rail-seat share measured directly against the one from the displacements.",
            ["channel", "sleeper", "side", "direct %", "from displ. %", "diff. pp"], rail_seat_rows(js),
            "Rail-seat check", table_width=0.36))
    groups = T.quality_groups(tree, res.passages)
    doc.add(_tables_page("Data quality", [(g["title"], T.QUALITY_HEADER, g["rows"]) for g in groups]
                         or [("No findings", ["—"], [])],
                         "Findings grouped by kind, then by channel or stream, with the span of time they cover."))
    doc.add(_tables_page("Provenance", [("Source files", T.PROVENANCE_HEADER, T.provenance_rows(tree))]))
    meta = {"Title": f"Sleeper load sharing: {a.get('campaign_id', '')}",
            "Subject": f"campaign {a.get('campaign_id', '')}, section {a.get('section', '')}, "
                       f"start {a.get('start_time', '')}",
            "Creator": f"loadshare {__version__}", "Keywords": "railway sleeper load sharing"}
    with atomic_path(path, suffix=".pdf") as tmp:
        doc.write(tmp, meta)
    return path
