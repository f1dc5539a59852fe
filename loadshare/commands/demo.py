"""``loadshare demo``: the whole pipeline on bundled synthetic campaigns.

Three campaigns are generated with a fixed seed, in the field format:

* ``clean``  — a clean ballast section, CSV logs;
* ``sandy``  — a sand-fouled section, NI TDMS logs;
* ``site-x`` — a sandy section with an effect that nobody declared (the
  demo knows it; the files do not), for the residual loop to find.

Each is ingested into a canonical netCDF, its passages found, its sharing
ratios computed (``share``), the clean and sandy sections compared, the
residual loop run, and an HTML report written.  The generator's truth is
printed beside the estimates.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

#: the undeclared effect of the site-x campaign
SITE_X_EFFECT = {"effect": "voided_sleeper", "sleeper": "5", "gap_mm": 0.3}


def add_arguments(p):
    p.add_argument("-o", "--output", default="demo-output", help="folder to write into (default demo-output)")
    p.add_argument("--passages", type=int, default=10, help="passages per campaign (default 10)")
    p.add_argument("--seed", type=int, default=2021, help="generator seed (default 2021)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples (default 1000)")
    p.add_argument("--no-loop", action="store_true", help="skip the residual loop")
    p.add_argument("--dem", action="store_true", help="also run the DEM validation of the clean and "
                                                      "sandy beds (slow: tens of minutes)")


def _say(msg):
    print(msg, file=sys.stderr, flush=True)


def _campaign(out: Path, name, section, n, seed, fmt, effects=()):
    from loadshare.ingest.campaign_writer import ingest_campaign
    from loadshare.passages.finder import annotate
    from loadshare.synth import SynthConfig, generate, write_campaign

    raw = out / "raw" / name
    if raw.exists():
        import shutil

        shutil.rmtree(raw)
    _say(f"[{name}] generating {n} passages ({section}, {fmt})")
    cfg = SynthConfig.preset(section, n_passages=n, seed=seed, fmt=fmt, effects=[dict(e) for e in effects],
                             campaign_id=f"DEMO-{name}")
    write_campaign(generate(cfg), raw)
    nc = out / f"{name}.nc"
    _say(f"[{name}] ingesting -> {nc}")
    ingest_campaign(raw, nc, progress=False)
    annotate(nc)
    truth = json.loads(Path(f"{raw}.truth.json").read_text())
    return nc, truth


#: the demo's DEM bed (see README, DEM validation): the command's default bed (34-ball
#: stones at twice the EN 13450 sizes under a 0.15 m rail-seat part), coarse sand, and
#: the candidates that need no rebuilt bed
DEM_DEMO_ARGS = ["--sand-cg", "30", "--candidates", "traffic_compaction,subgrade_compliance,subgrade_damping"]


def _dem_validate(out: Path, camps) -> list[str]:
    """The DEM validation of the clean and the sandy bed; one summary line
    each.  A bed the state guard refuses is said so, and the other still runs."""
    import argparse
    import json

    from loadshare.commands import dem_validate
    from loadshare.errors import InputError

    lines = []
    for name in ("clean", "sandy"):
        p = argparse.ArgumentParser()
        dem_validate.add_arguments(p)
        js = out / f"{name}_dem.json"
        a = p.parse_args([str(camps[name][0]), "--bed", name, "--json", str(js),
                          "-o", str(out), "--cache", str(out / "dem-cache"), *DEM_DEMO_ARGS])
        _say(f"[{name}] DEM validation")
        try:
            dem_validate.run(a)
        except InputError as e:
            lines.append(f"  DEM {name} bed: refused, {e}")
            continue
        r = json.loads(js.read_text())
        lines.append(f"  DEM {name} bed: sleeper displacement peak {r['displacement_peak_error_pct']:+.1f} %, "
                     f"mean per-wheel acceleration peak difference "
                     f"{r['acceleration_peak_error_pct']['mean']:.1f} % (below {r['acceleration_band_hz']:.0f} Hz), "
                     f"after {', '.join(st['effect'] for st in r['steps']) or 'no step'}")
    return lines


def _fmt_row(vals):
    return " ".join(f"{v:6.2f}" for v in vals)


def run(args):
    import data_schema

    from loadshare.atomic import write_json
    from loadshare.report.html import write_report
    from loadshare.sharing.campaign_sharing import ShareConfig, compare, compute_sharing

    t_start = time.time()
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    cfg = ShareConfig(n_boot=args.n_boot)
    camps = {
        "clean": _campaign(out, "clean", "clean", args.passages, args.seed, "csv"),
        "sandy": _campaign(out, "sandy", "sandy", args.passages, args.seed + 1, "tdms"),
    }
    if not args.no_loop:
        camps["site-x"] = _campaign(out, "site-x", "sandy", max(4, args.passages // 2 + 1), args.seed + 2,
                                    "csv", effects=(SITE_X_EFFECT,))
    results, loops = {}, {}
    for name, (nc, truth) in camps.items():
        with data_schema.open_campaign(nc) as tree:
            _say(f"[{name}] sharing ratios")
            res = compute_sharing(tree, cfg)
            results[name] = res
            write_json(out / f"{name}_share.json", res.to_json())
            extra = []
            if not args.no_loop and name != "clean":
                from loadshare.loop import run_loop, write_json as write_loop_json
                from loadshare.report.loop_html import html_section

                _say(f"[{name}] residual loop")
                lr = run_loop(tree)
                loops[name] = lr
                write_loop_json(lr.to_json(), out / f"{name}_loop.json")
                extra.append(html_section(lr))
            _say(f"[{name}] report")
            write_report(out / f"{name}_report.html", tree, res, extra)
    diff = compare(results["clean"], results["sandy"])
    write_json(out / "compare_clean_sandy.json", diff)

    dem_lines = _dem_validate(out, camps) if args.dem else []
    lines = [f"loadshare demo: wrote {out}/ in {time.time() - t_start:.0f} s"]
    for name in ("clean", "sandy"):
        res, truth = results[name], camps[name][1]
        js = res.single
        lines.append(f"  {name:<6} single axle {', '.join(js['sleepers'])}")
        lines.append(f"         estimate  {_fmt_row(js['ratio_pct'])}   reduced {js['reduced']}")
        lines.append(f"         truth     {_fmt_row(truth['single_axle']['mean_eq2_pct'])}")
        if "ratio_pct" in res.dual:
            lines.append(f"         dual      {_fmt_row(res.dual['ratio_pct'])}   reduced {res.dual['reduced']}")
            lines.append(f"         truth     {_fmt_row(truth['dual_axle']['ratios_pct'])}")
        m = res.models["eq1_single"]
        lines.append(f"         Eq. 1 sigma {m['sigma_m']:.3f} m")
    lines.append("  difference sandy - clean (single): " + _fmt_row(diff["single"]["difference_pct"]))
    for name, lr in loops.items():
        lines.append(f"  loop on {name}: {lr.verdict()}")
        if name == "site-x":
            lines.append(f"         (the generator's undeclared effect: {SITE_X_EFFECT})")
    lines.extend(dem_lines)
    lines.append("  reports: " + ", ".join(str(out / f"{n}_report.html") for n in camps))
    print("\n".join(lines))
    # a bed the guard refused is a validation that did not happen
    return 1 if any(": refused," in ln for ln in dem_lines) else 0
