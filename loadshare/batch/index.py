"""The index page of a batch: every campaign with a link to its report, the failures with their error."""
from __future__ import annotations

import html
from urllib.parse import quote


def _ratios(block) -> str:
    if not block or "ratio_pct" not in block:
        return ""
    return ", ".join(f"{lab}: {v:.1f}" for lab, v in zip(block["sleepers"], block["ratio_pct"]))


def _rmse(loop) -> str:
    if not loop or loop.get("rmse_before_mm") is None:
        return ""
    return f"{loop['rmse_before_mm']:.4f} &rarr; {loop['rmse_after_mm']:.4f}"


def build_index(results: list[dict], title="loadshare batch") -> str:
    e = html.escape
    done = [r for r in results if r.get("status") == "done"]
    failed = [r for r in results if r.get("status") != "done"]
    rows = []
    for r in done:
        name = r["campaign"]
        link = f"{quote(name)}/{quote(r.get('report', 'report.html'))}"
        loop = r.get("loop") or {}
        effects = ", ".join(s["effect"] for s in loop.get("accepted", [])) or ("none" if loop else "")
        took = "skipped (unchanged)" if r.get("skipped") else f"{r.get('elapsed_s', 0):.0f} s"
        rows.append(f"<tr><td><a href=\"{e(link)}\">{e(name)}</a></td>"
                    f"<td>{r['share'].get('n_passages', '')}</td>"
                    f"<td>{e(_ratios(r['share'].get('single')))}</td><td>{e(_ratios(r['share'].get('dual')))}</td>"
                    f"<td>{_rmse(loop)}</td><td>{e(effects)}</td>"
                    f"<td>{took}</td></tr>")
    fails = "".join(f"<li><b>{e(r['campaign'])}</b> ({e(r.get('source', ''))}): {e(r.get('error', ''))}</li>"
                    for r in failed)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(title)}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}
td,th{{border:1px solid #bbb;padding:3px 8px;text-align:left}}.fail{{color:#a00}}</style></head>
<body><h1>{e(title)}</h1>
<p>{len(done)} campaign(s) done, {len(failed)} failed. The tidy table of every campaign is in
<a href="table.csv">table.csv</a> and <a href="table.nc">table.nc</a>.</p>
<table><tr><th>campaign (report)</th><th>passages</th><th>single axle ratios [%]</th>
<th>dual axle ratios [%]</th><th>loop RMSE before &rarr; after [mm]</th><th>accepted effects</th><th>time</th></tr>
{''.join(rows)}</table>
{f'<h2 class="fail">Failed</h2><ul class="fail">{fails}</ul>' if failed else ''}
</body></html>
"""


def write_index(path, results, title="loadshare batch"):
    from loadshare.atomic import write_text

    return write_text(path, build_index(results, title))
