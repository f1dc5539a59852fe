"""Campaigns per hour of ``loadshare batch`` with 1 and 2 workers, and the peak RSS of ingesting the largest.

    python benchmarks/batch.py [--campaigns 4] [--passages 3] [--long-s 600] [--n-boot 200]

Generates (once, cached under ``.bench/batch/``) ``--campaigns`` synthetic
campaigns (clean section, CSV, ``--passages`` passages each) and one long
continuously logged campaign (TDMS, the same few trains with quiet track
between them over about ``--long-s`` seconds per passage).  Then, each in
its own child process so that the timings and memories are separate:

* ``loadshare ingest`` of the long campaign (first, since the peak RSS of
  children is a maximum over all of them): its raw size, the time, and the
  peak RSS of the process (``ru_maxrss``);
* ``loadshare batch`` of the campaigns on a local cluster of 1 worker, then
  of 2 workers (a fresh results folder each time, so nothing is skipped);
  campaigns per hour = campaigns / wall time x 3600.

The two worker counts run one after the other on the same machine: compare
them only with each other.
"""
from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / ".bench" / "batch"


def _generate(folder: Path, **kw):
    from loadshare.synth import SynthConfig, generate, write_campaign

    if (folder / "campaign.toml").exists():
        return
    write_campaign(generate(SynthConfig.preset("clean", **kw)), folder)


def _raw_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def _child(argv) -> tuple[float, int]:
    """Wall time [s] and peak RSS [bytes] of ``python -m loadshare ARGV`` in a child."""
    t0 = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    run = subprocess.run([sys.executable, "-m", "loadshare", *argv], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if run.returncode not in (0, 1):
        sys.exit(f"loadshare {' '.join(argv)} failed:\n{run.stderr[-2000:]}")
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return wall, max(peak, before) * 1024


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", type=int, default=4)
    ap.add_argument("--passages", type=int, default=3)
    ap.add_argument("--long-s", type=float, default=600.0, help="quiet logging per passage of the long campaign [s]")
    ap.add_argument("--n-boot", type=int, default=200)
    args = ap.parse_args(argv)
    CACHE.mkdir(parents=True, exist_ok=True)
    camps = []
    for i in range(args.campaigns):
        folder = CACHE / f"site-{i + 1}-{args.passages}"
        _generate(folder, n_passages=args.passages, seed=100 + i)
        camps.append(str(folder))
    long = CACHE / f"long-{int(args.long_s)}"
    _generate(long, n_passages=3, seed=3, n_wagons=1, log_layout="continuous", passage_interval_s=args.long_s,
              fmt="tdms")
    out = {"campaigns": args.campaigns, "passages": args.passages, "n_boot": args.n_boot}
    # first: the peak RSS of the children is a maximum over every child so far
    nc = CACHE / "long.nc"
    wall, peak = _child(["ingest", str(long), "-o", str(nc), "--quiet"])
    raw = _raw_bytes(long)
    out["largest_ingest"] = {"raw_MB": round(raw / 1e6, 1), "nc_MB": round(nc.stat().st_size / 1e6, 1),
                             "wall_s": round(wall, 1), "peak_rss_MB": round(peak / 1e6, 1)}
    print(f"ingest (with passages) of {raw / 1e6:.0f} MB raw TDMS: {wall:.0f} s, peak RSS {peak / 1e6:.0f} MB",
          flush=True)
    for workers in (1, 2):
        res = CACHE / f"results-{workers}"
        shutil.rmtree(res, ignore_errors=True)
        wall, _ = _child(["batch", *camps, "-o", str(res), "--workers", str(workers), "--n-boot", str(args.n_boot)])
        done = sum(json.loads((res / Path(c).name / "result.json").read_text())["status"] == "done" for c in camps)
        out[f"workers_{workers}"] = {"wall_s": round(wall, 1), "done": done,
                                     "campaigns_per_hour": round(3600 * done / wall, 1)}
        print(f"batch, {workers} worker(s): {done}/{len(camps)} campaigns in {wall:.0f} s = "
              f"{3600 * done / wall:.1f} campaigns/hour", flush=True)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
