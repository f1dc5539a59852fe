"""Campaigns per hour of ``loadshare batch`` with 1 and 2 workers, and the peak RSS of ingesting the largest.

    python benchmarks/batch.py [--campaigns 4] [--passages 3] [--long-s 300 600] [--n-boot 200] [--ingest-only]

Generates (once, cached under ``.bench/batch/``) ``--campaigns`` synthetic
campaigns (clean section, CSV, ``--passages`` passages each) and two long
continuously logged campaigns (TDMS, the same few trains with quiet track
between them over about ``--long-s`` seconds per passage).  Then, each in
its own child process so that the timings and memories are separate:

* ``loadshare ingest --no-passages`` and ``loadshare ingest`` of each long
  campaign: its raw size, the time, and the peak RSS of the process, which
  should not grow with the raw size.  The peak is the child's own
  ``VmHWM``: ``ru_maxrss`` of a child also counts the parent's resident
  memory at the spawn (the address space it replaced at exec), so a parent
  that had just generated a large campaign made a small ingest look big;
* ``loadshare batch`` of the campaigns on a local cluster of 1 worker, then
  of 2 workers (a fresh results folder each time, so nothing is skipped);
  campaigns per hour = campaigns / wall time x 3600.

The two worker counts run one after the other on the same machine: compare
them only with each other.
"""
from __future__ import annotations

import argparse
import json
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


# the child's own peak, read as it exits
_RUN = """
import sys
from loadshare.commands.cli import main
try:
    rc = main(sys.argv[1:])
finally:
    hwm = next(line.split()[1] for line in open("/proc/self/status") if line.startswith("VmHWM:"))
    print("VmHWM", int(hwm) * 1024, file=sys.stderr)
sys.exit(rc)
"""


def _child(argv) -> tuple[float, int]:
    """Wall time [s] and peak RSS [bytes] of ``loadshare ARGV`` in a child."""
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", _RUN, *argv], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if run.returncode not in (0, 1):
        sys.exit(f"loadshare {' '.join(argv)} failed:\n{run.stderr[-2000:]}")
    peak = [int(line.split()[1]) for line in run.stderr.splitlines() if line.startswith("VmHWM ")]
    return wall, peak[-1] if peak else 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", type=int, default=4)
    ap.add_argument("--passages", type=int, default=3)
    ap.add_argument("--long-s", type=float, nargs=2, default=[300.0, 600.0],
                    help="quiet logging per passage of the two long campaigns [s]")
    ap.add_argument("--n-boot", type=int, default=200)
    ap.add_argument("--ingest-only", action="store_true", help="only the ingests of the long campaigns")
    args = ap.parse_args(argv)
    CACHE.mkdir(parents=True, exist_ok=True)
    out = {"campaigns": args.campaigns, "passages": args.passages, "n_boot": args.n_boot, "ingest": []}
    for long_s in args.long_s:
        long = CACHE / f"long-{int(long_s)}"
        _generate(long, n_passages=3, seed=3, n_wagons=1, log_layout="continuous", passage_interval_s=long_s,
                  fmt="tdms")
        raw = _raw_bytes(long)
        nc = CACHE / f"long-{int(long_s)}.nc"
        for extra, what in ((["--no-passages"], "ingest only"), ([], "with passages")):
            wall, peak = _child(["ingest", str(long), "-o", str(nc), "--quiet", *extra])
            out["ingest"].append({"long_s": long_s, "passages": not extra, "raw_MB": round(raw / 1e6, 1),
                                  "nc_MB": round(nc.stat().st_size / 1e6, 1), "wall_s": round(wall, 1),
                                  "peak_rss_MB": round(peak / 1e6, 1)})
            print(f"ingest ({what}) of {raw / 1e6:.0f} MB raw TDMS: {wall:.0f} s, peak RSS {peak / 1e6:.0f} MB",
                  flush=True)
    camps = []
    for i in range(0 if args.ingest_only else args.campaigns):
        folder = CACHE / f"site-{i + 1}-{args.passages}"
        _generate(folder, n_passages=args.passages, seed=100 + i)
        camps.append(str(folder))
    for workers in (1, 2) if camps else ():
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
