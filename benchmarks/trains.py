"""The train finder on generated traffic: consists, directions, speeds and axle times against the truth.

Campaigns of mixed traffic (``loadshare synth --traffic mixed``: one to three
locomotives, sometimes one at the rear, four- and six-axle wagons loaded,
empty or mixed, trains that accelerate or brake, both directions) are
written in the field format without a ``passages.csv``, ingested, and
their passages found from the data alone.  Each found passage is paired
with the true one whose recording window it overlaps most, and scored:

* consist exactly right (vehicle by vehicle);
* direction right;
* speed error [%] (the found passage's mean speed against the truth's
  mean over the axles' passing of Sleeper 1);
* largest axle-time error [ms] over every axle and instrumented sleeper;
* wagons told loaded or empty right.

It prints one row per campaign and a summary with the fraction of trains
whose consist is exactly right and the axle-time error quantiles, plus the
time the finder took per 10 trains.  Targets (issue "Trains from the data"):
consist right for at least 99 % of 300 trains, axle times within 2 ms,
passages for 10 trains under 30 s.

    python benchmarks/trains.py [--trains 300] [--per-campaign 10] [--seed 1] [--section clean,sandy]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import data_schema
from loadshare.ingest.campaign_writer import ingest_campaign
from loadshare.passages.finder import find_passages
from loadshare.synth import SynthConfig, generate, write_campaign


def _vehicles_of(text):
    out = []
    for term in text.split("+"):
        name, _, n = term.partition("*")
        out.extend([name.strip()] * (int(n) if n else 1))
    return out


def score_campaign(found, truth):
    """Per true passage: dict of scores (``None`` fields where no passage was found for it)."""
    rows = []
    used = set()
    for tp in truth["passages"]:
        a, b = float(tp["t_record_start_s"]), float(tp["t_record_end_s"])
        best, ov = None, 0.0
        for i, p in enumerate(found):
            o = min(b, p.t_end_s) - max(a, p.t_start_s)
            if o > ov and i not in used:
                best, ov = i, o
        row = {"passage": tp["passage"], "consist": tp["consist"], "found": None}
        if best is None:
            rows.append(row)
            continue
        used.add(best)
        p = found[best]
        row["found"] = p.consist
        row["consist_ok"] = _vehicles_of(p.consist) == _vehicles_of(tp["consist"])
        row["direction_ok"] = int(p.direction) == int(tp["direction"])
        row["status"] = p.status
        times = tp["axle_times_s"]
        if row["consist_ok"]:
            T = np.column_stack([np.asarray(times[lab], float) for lab in p.sleepers])
            row["axle_err_ms"] = float(np.max(np.abs(T - p.axle_time_s)) * 1e3)
            t1 = np.asarray(times["1"], float)
            v_true = (tp["axle_offset_m"][-1] - tp["axle_offset_m"][0]) / (t1[-1] - t1[0])
            row["speed_err_pct"] = float((p.speed_mps / v_true - 1.0) * 100.0)
            if "vehicle_loaded" in tp:
                lay = p.layout
                est = [float(np.mean(p.axle_load_N[lay.vehicle_index == v])) / lay.load_N[lay.vehicle_index == v][0]
                       > 0.6 for v in range(len(lay.vehicle))]
                row["loads_ok"] = est == [bool(x) for x in tp["vehicle_loaded"]]
        rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trains", type=int, default=300, help="trains in all (default 300)")
    ap.add_argument("--per-campaign", type=int, default=10, help="trains per campaign (default 10)")
    ap.add_argument("--seed", type=int, default=1, help="first campaign's seed; the others follow")
    ap.add_argument("--section", default="clean,sandy", help="sections to alternate (default clean,sandy)")
    ap.add_argument("--fmt", default="csv,tdms", help="log formats to alternate (default csv,tdms)")
    ap.add_argument("--json", help="write every score to this file")
    args = ap.parse_args(argv)
    sections = args.section.split(",")
    fmts = args.fmt.split(",")
    n_camp = max(1, int(np.ceil(args.trains / args.per_campaign)))
    all_rows, finder_s, n_trains = [], 0.0, 0
    print(f"{'campaign':<18}{'trains':>7}{'consist':>9}{'dir':>6}{'axle max ms':>13}{'speed max %':>13}"
          f"{'loads':>7}{'flagged':>9}{'finder s':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for c in range(n_camp):
            seed = args.seed + c
            section = sections[c % len(sections)]
            fmt = fmts[c % len(fmts)]
            n = min(args.per_campaign, args.trains - c * args.per_campaign)
            cfg = SynthConfig.preset(section, n_passages=n, seed=seed, traffic="mixed", fmt=fmt,
                                     write_passages=False)
            folder = Path(tmp) / f"{section}_{seed}"
            write_campaign(generate(cfg), folder)
            truth = json.loads(Path(f"{folder}.truth.json").read_text())
            nc = Path(tmp) / f"{section}_{seed}.nc"
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ingest_campaign(folder, nc, progress=False)
                with data_schema.open_campaign(nc) as tree:
                    t0 = time.perf_counter()
                    found = find_passages(tree)
                    dt = time.perf_counter() - t0
            finder_s += dt
            n_trains += n
            rows = score_campaign(found, truth)
            for r in rows:
                r["campaign"] = folder.name
            all_rows.extend(rows)
            ok = [r for r in rows if r.get("consist_ok")]
            errs = [r["axle_err_ms"] for r in ok]
            sp = [abs(r["speed_err_pct"]) for r in ok]
            lo = [r.get("loads_ok") for r in ok if "loads_ok" in r]
            print(f"{folder.name:<18}{n:>7}{len(ok):>6}/{n:<2}{sum(r.get('direction_ok', False) for r in rows):>6}"
                  f"{max(errs) if errs else float('nan'):>13.2f}{max(sp) if sp else float('nan'):>13.3f}"
                  f"{sum(lo):>4}/{len(lo):<2}{sum(r.get('status') == 'unexplained' for r in rows):>9}{dt:>10.1f}",
                  flush=True)
            shutil_rm(folder, nc)
    ok = [r for r in all_rows if r.get("consist_ok")]
    errs = np.array([r["axle_err_ms"] for r in ok]) if ok else np.array([np.nan])
    wrong = [r for r in all_rows if not r.get("consist_ok")]
    print(f"\n{n_trains} trains: consist exactly right {len(ok)}/{n_trains} ({100 * len(ok) / n_trains:.1f} %), "
          f"direction right {sum(r.get('direction_ok', False) for r in all_rows)}/{n_trains}")
    print(f"axle-time error over right consists [ms]: median {np.median(errs):.2f}, 99th percentile "
          f"{np.percentile(errs, 99):.2f}, max {np.max(errs):.2f}; within 2 ms: {np.mean(errs <= 2.0) * 100:.1f} %")
    print(f"finder time: {finder_s:.1f} s in all, {10 * finder_s / n_trains:.1f} s per 10 trains")
    for r in wrong[:20]:
        print(f"  wrong: {r['campaign']} {r['passage']}: true {r['consist']}, found {r['found']} "
              f"({r.get('status', 'missed')})")
    print("targets: consist right >= 99 %, axle times within 2 ms, under 30 s per 10 trains")
    if args.json:
        Path(args.json).write_text(json.dumps(all_rows, indent=1, default=float))
    return 0


def shutil_rm(*paths):
    import shutil

    for p in paths:
        p = Path(p)
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        elif p.exists():
            p.unlink()


if __name__ == "__main__":
    sys.exit(main())
