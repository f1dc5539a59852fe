"""Accuracy and speed of the sharing analysis on synthetic campaigns.

For a clean and a sandy campaign (no effect switched on) of N passages:
generate in the field format, ingest, find passages, then time
``share`` + ``report`` and print the largest error of every ratio against
the generator's truth (the support-reaction share under an isolated axle,
normalised over the same sleepers as Eq. 2), for the influence-line
estimate and for the paper's one-instant procedure.

    python benchmarks/sharing.py [--passages 10] [--seed 4]
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

import data_schema
from loadshare.ingest.campaign_writer import ingest_campaign
from loadshare.passages.finder import annotate
from loadshare.report.html import write_report
from loadshare.sharing.campaign_sharing import ShareConfig, compute_sharing
from loadshare.synth import SynthConfig, generate, write_campaign


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passages", type=int, default=10)
    ap.add_argument("--seed", type=int, default=4)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for section in ("clean", "sandy"):
            folder = Path(tmp) / section
            write_campaign(generate(SynthConfig.preset(section, n_passages=args.passages, seed=args.seed)), folder)
            nc = Path(tmp) / f"{section}.nc"
            ingest_campaign(folder, nc, progress=False)
            t0 = time.perf_counter()
            annotate(nc)
            t1 = time.perf_counter()
            with data_schema.open_campaign(nc) as tree:
                res = compute_sharing(tree, ShareConfig())
                t2 = time.perf_counter()
                write_report(Path(tmp) / f"{section}.html", tree, res)
                t3 = time.perf_counter()
            truth = json.loads(Path(f"{folder}.truth.json").read_text())
            ts = np.asarray(truth["single_axle"]["mean_eq2_pct"])
            td = np.asarray(truth["dual_axle"]["ratios_pct"])
            rows.append((section,
                         np.abs(np.asarray(res.single["ratio_pct"]) - ts).max(),
                         np.abs(np.asarray(res.dual["ratio_pct"]) - td).max(),
                         np.abs(np.asarray(res.single["paper"]["ratio_pct"]) - ts).max(),
                         np.abs(np.asarray(res.dual["paper"]["ratio_pct"]) - td).max(),
                         t1 - t0, t2 - t1, t3 - t2))
    print(f"{args.passages} passages per campaign; errors are max |estimate - truth| in percentage points")
    print(f"{'section':<8}{'single':>8}{'dual':>8}{'paper 1':>9}{'paper 2':>9}{'passages s':>12}{'share s':>9}{'report s':>10}")
    for r in rows:
        print(f"{r[0]:<8}{r[1]:8.2f}{r[2]:8.2f}{r[3]:9.2f}{r[4]:9.2f}{r[5]:12.1f}{r[6]:9.1f}{r[7]:10.1f}")
    print("targets: single <= 1.0 pp, dual <= 1.5 pp; share + report under 60 s")


if __name__ == "__main__":
    main()
