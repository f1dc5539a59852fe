"""Reports a person reads: contents, readable tables, legends, the loop heading, a PDF that is a document."""
import re
import shutil
import subprocess
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

import data_schema
from synth_campaigns import campaign


@pytest.fixture(scope="module")
def analysed():
    from loadshare.sharing.campaign_sharing import ShareConfig, compute_sharing

    nc = campaign("clean")[0]
    tree = data_schema.open_campaign(nc)
    res = compute_sharing(tree, ShareConfig(n_boot=20))
    yield tree, res
    tree.close()


def _tables(html):
    return re.findall(r"<table.*?</table>", html, re.S)


def test_campaign_report_has_contents_and_readable_tables(analysed):
    from loadshare.report.html import build_report

    tree, res = analysed
    html = build_report(tree, res, extra_sections=['<section><h2 id="extra">Extra part</h2></section>'])
    toc = re.search(r'<nav class="toc">(.*?)</nav>', html, re.S)
    assert toc, "no table of contents"
    targets = re.findall(r'href="#([^"]+)"', toc.group(1))
    ids = set(re.findall(r'<h[23] id="([^"]+)"', html))
    assert set(targets) == ids  # every heading listed, every link lands
    for hid in ("track", "passages", "ratios", "models", "quality", "provenance", "extra"):
        assert hid in targets
    assert targets.index("extra") < targets.index("quality")
    tables = "".join(_tables(html))
    assert "{'" not in html and "{&#39;" not in html  # no Python dict reprs anywhere
    assert not re.search(r"\d[eE][+-]\d", tables)  # no exponents in the tables
    assert "kN/mm" in tables and "N_m" not in tables
    # the 95 % intervals are compact cells that do not wrap
    assert re.search(r'<td class="iv">\d+\.\d\d<span class="ci">\d+\.\d\d–\d+\.\d\d</span></td>', tables)
    assert "td.iv" in html and "white-space: nowrap" in html
    # data quality: grouped by kind, each group a heading of its own
    q = html[html.index('id="quality"'):html.index('id="provenance"')]
    assert q.count("<h3 id=\"quality-") >= 1 and "Gaps between log files" in q


def test_model_table_in_engineering_units():
    from loadshare.report.tables import model_table

    models = {"winkler": {"EI_Nm2": 6.627e6, "u_N_m2": 6.0e7, "u_stderr_N_m2": 5.9e3, "k_support_N_m": 3.6e7,
                          "rail": "CHN60N"},
              "discrete_beam": {"sleepers": ["1", "2"], "k_support_N_m": [3.6e7, 3.5e7],
                                "k_support_stderr_N_m": [4.6e4, 7.3e4]}}
    header, rows, notes = model_table(models)
    by = {(r[1], r[4]): r for r in rows}
    assert by[("rail bending stiffness EI", "kN·m²")][2] == "6627"
    assert by[("track modulus u", "kN/mm per m")][2:4] == ["60.00", "0.0059"]
    assert by[("support stiffness k", "kN/mm")][2] == "36.00"
    assert by[("support stiffness k, sleeper 2", "kN/mm")][2:4] == ["35.00", "0.073"]
    assert notes["Winkler beam (continuous support)"] == ["rail: CHN60N"]


def test_per_wheel_plot_keeps_a_legend_beyond_eight_lines():
    from loadshare.report.figures import per_wheel_peaks

    rows = [{"passage": f"run{p:02d}", "channel": ch, "axle": a, "peak": 0.5 + 0.01 * p}
            for p in range(6) for ch in ("SBA4L", "SBA4R") for a in range(10)]
    df = pd.DataFrame(rows)
    df.attrs["unit"] = "g"
    fig = per_wheel_peaks(df, "12 lines")
    ax = fig.axes[0]
    legend = ax.get_legend()
    assert legend is not None and [t.get_text() for t in legend.get_texts()] == ["SBA4L", "SBA4R"]
    assert len(fig.axes) == 2  # the colour bar naming the passages
    assert [t.get_text() for t in fig.axes[1].get_yticklabels()][:2] == ["run00", "run01"]
    small = per_wheel_peaks(df[df["passage"] < "run02"], "4 lines")
    assert len(small.axes[0].get_legend().get_texts()) == 4


def _fake_loop_result():
    diag = {"rmse_mm": 0.03, "lr_asymmetry": 0.01, "ljung_box_fraction_rejected": 0.5,
            "correlation_length_samples": 12.0, "loaded_rmse_mm": 0.04, "light_rmse_mm": 0.02,
            "spectral_lines_hz": [(12.345, 1.0)]}
    share = {"sleepers": ["3", "4", "5", "6", "7"], "baseline_pct": [10, 20, 40, 20, 10],
             "corrected_pct": [12, 24, 28, 24, 12], "displacement_pct": [9, 19, 44, 19, 9]}
    j = {"baseline": {"k_kN_per_mm": 60.0, "k_pad_kN_per_mm": 250.0, "c_kN_s_per_m": 50.0},
         "rmse_before_mm": 0.03, "noise_floor_mm": 0.0007, "n_passages": 4, "rate_hz": 100.0,
         "accepted": [{"effect": "voided_sleeper", "where": {"sleeper": "5", "side": "both"},
                       "params": {"gap_mm": 0.2978}, "interval_95": {"gap_mm": [0.29, 0.31]}, "delta_bic": 812.0,
                       "rmse_after_mm": 0.0015, "heldout_rmse_before_mm": 0.031, "heldout_rmse_after_mm": 0.0016,
                       "cv_gain": 0.95}],
         "unexplained": [{"where": {"passage": "run04"}, "what": "passage run04 leaves 0.0025 mm RMS"}],
         "sharing": {"single_axle": {"labels": ["3'", "2'", "1", "2", "3"], "by_sleeper": {"5": share}}}}
    return SimpleNamespace(to_json=lambda: j, verdict=lambda: "Found: voided_sleeper at sleeper 5.",
                           diagnostics_before=diag, diagnostics_after=diag,
                           steps=[SimpleNamespace(effect=SimpleNamespace(where={"sleeper": "5", "side": "both"}))],
                           data=SimpleNamespace(sleeper_labels=["3", "4", "5", "6", "7"], source="SITE-X"))


def test_loop_section_names_the_sleeper_and_shows_no_reprs():
    from loadshare.report.loop_html import context
    from loadshare.report.templating import render

    html = str(render("loop.html.j2", fig={k: "" for k in ("rmse_per_sleeper", "worst_channel", "axle_locked",
                                                            "spectrum", "sharing")}, **context(_fake_loop_result())))
    # the heading once named the last diagnostic key instead of the sleeper
    assert "single axle above Sleeper 5" in html
    assert "Sleeper light_rmse_mm" not in html and "light_rmse_mm" not in html
    assert "{'" not in html and "{&#39;" not in html and "{}" not in html and "[(" not in html
    assert "sleeper 5, side both" in html and "passage run04" in html and "whole track" in html
    assert "gap_mm = 0.2978 (0.290–0.310)" in html and "12.35" in html


def _page_count(pdf: bytes) -> int:
    return len(re.findall(rb"/Type\s*/Page(?![s\w])", pdf))


def test_pdf_is_a_report(analysed, tmp_path):
    from loadshare import __version__
    from loadshare.report.pdf import write_pdf

    tree, res = analysed
    path = write_pdf(tmp_path / "r.pdf", tree, res)
    data = path.read_bytes()
    assert data[:4] == b"%PDF"
    cid = tree.attrs["campaign_id"]
    n = _page_count(data)
    assert n >= 7  # title, five figure pages with tables, data quality, provenance
    assert f"Sleeper load sharing: {cid}".encode() in data  # the Title in the metadata
    assert f"loadshare {__version__}".encode() in data  # the Creator
    if shutil.which("pdftotext"):
        first = subprocess.run(["pdftotext", "-f", "1", "-l", "1", "-layout", str(path), "-"],
                               capture_output=True, text=True).stdout
        for needle in ("Sleeper load sharing", cid, "section", tree.attrs["section"], "campaign start",
                       f"loadshare {__version__}", "Provenance", f"page 1 of {n}"):
            assert needle in first, needle
        text = subprocess.run(["pdftotext", "-layout", str(path), "-"], capture_output=True, text=True).stdout
        assert "Fig. 3." in text and "Single axle [%]" in text and f"page {n} of {n}" in text
        assert "Track models" in text and "kN/mm" in text


def test_intervals_and_numbers_are_compact():
    from loadshare.report.tables import Interval, num, sig, where_text

    assert str(Interval(34.3, 33.9, 34.71)) == "34.30 (33.90–34.71)"
    assert num(np.nan) == "–" and sig(6.0e7) == "60,000,000" and sig(0.000123456) == "0.0001235"
    assert where_text({}) == "whole track"
    assert where_text({"vehicle": 1, "vehicle_type": "C70E", "axle": 2}) == "vehicle 2 (C70E), axle 3"
