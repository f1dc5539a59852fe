"""Ingest throughput against pyarrow's CSV reader on the same files.

    python benchmarks/ingest.py [--size-gb 1.0]

Generates (once, cached under ``.bench/``) a campaign of ``--size-gb`` of
raw CSV in the field layout: two streams (2 kHz displacement in mm, 5 kHz
acceleration in g and rail-seat load in kN), each ``time_s`` + 12 channels
of float text, split into files of about 256 MB, a few empty cells.  Then,
each in its own child process (so peak memories are separate), after the
files are in the page cache:

* ``pyarrow read_csv``: the whole file at once, multithreaded, float64;
* ``pyarrow open_csv``: pyarrow's streaming reader, block by block;
* ``loadshare ingest``: the complete ingest to netCDF (parse, time checks,
  calibration, SI conversion, sha256, writing, quality pass, validation).

Prints MB/s of raw CSV and peak RSS of each (the child's ``VmHWM``), and
the ratio ingest/pyarrow.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FILE_BYTES = 256 << 20
CHANNELS = 12

TOML = """[campaign]
id = "BENCH"
section = "clean"
start_time = "2021-06-14T10:22:03Z"

[track]
sleeper_spacing_m = 0.6

[vehicles.C70E]
axle_positions_m = [0.0, 1.83, 9.21, 11.04]
axle_load_kN = 225.6
front_overhang_m = 1.468
length_m = 13.976
"""


def _stream_defs():
    disp = [f"SD{s}{k}" for k in range(1, 5) for s in "LCR"]
    acc = [f"ACC{k}" for k in range(1, 7)] + [f"LOAD{k}" for k in range(1, 7)]
    return [("disp", 2000.0, disp), ("acc", 5000.0, acc)]


def _sensors_csv():
    rows = ["channel,quantity,unit,sleeper,x_m,y_m,side,depth_m,gain,offset"]
    for name in _stream_defs()[0][2]:
        k = int(name[-1])
        side = name[2]
        rows.append(f"{name},displacement,mm,{k},{-(k - 1) * 0.6},{ {'L': -0.75, 'C': 0.0, 'R': 0.75}[side]},{side},,1,0")
    for k in range(1, 7):
        rows.append(f"ACC{k},acceleration,g,{k},{-(k - 1) * 0.6},0,C,0.2,1,0")
    for k in range(1, 7):
        rows.append(f"LOAD{k},rail_seat_load,kN,{k},{-(k - 1) * 0.6},-0.75,L,,1,0")
    return "\n".join(rows) + "\n"


def _text_block(t, cols, decimals, rng):
    """CSV text of rows: fast, vectorised through pyarrow string kernels."""
    import pyarrow as pa
    import pyarrow.compute as pc

    strings = [pc.cast(pa.array(np.round(t, 6)), pa.string())]
    for c, d in zip(cols, decimals):
        s = pc.cast(pa.array(np.round(c, d)), pa.string())
        hole = rng.random(t.size) < 1e-4
        strings.append(pc.if_else(pa.array(hole), pa.scalar(""), s))
    joined = pc.binary_join_element_wise(*strings, ",")
    lines = pc.binary_join_element_wise(joined, pa.scalar(""), "\n")
    arr = lines.combine_chunks() if hasattr(lines, "combine_chunks") else lines
    offsets = np.frombuffer(arr.buffers()[1], dtype=np.int32, count=len(arr) + 1, offset=arr.offset * 4)
    return memoryview(arr.buffers()[2])[offsets[0]: offsets[-1]]


def generate(folder: Path, size_gb: float):
    stamp = folder / "GENERATED"
    want = f"size_gb={size_gb} channels={CHANNELS} v1"
    if stamp.exists() and stamp.read_text() == want:
        return
    print(f"generating {size_gb} GB of CSV under {folder} ...", file=sys.stderr)
    data = folder / "data"
    data.mkdir(parents=True, exist_ok=True)
    for p in data.glob("*"):
        p.unlink()
    (folder / "campaign.toml").write_text(TOML)
    (folder / "sensors.csv").write_text(_sensors_csv())
    rng = np.random.default_rng(7)
    per_stream = size_gb * 1e9 / 2
    rows = 1 << 18
    for name, rate, chans in _stream_defs():
        decimals = [4] * 12 if name == "disp" else [5] * 6 + [3] * 6
        written, i0, k = 0, 0, 0
        fh = None
        while written < per_stream:
            if fh is None or fh.tell() >= FILE_BYTES:
                if fh is not None:
                    fh.close()
                k += 1
                fh = open(data / f"{name}_{k:03d}.csv", "wb")
                fh.write(b"# logger: bench generator\n" + ",".join(["time_s"] + chans).encode() + b"\n")
            t = (i0 + np.arange(rows)) / rate
            base = np.sin(2 * np.pi * 1.3 * t)
            if name == "disp":
                cols = [1.2 * base + 0.01 * rng.standard_normal(rows) for _ in chans]
            else:
                cols = [0.3 * base + 0.02 * rng.standard_normal(rows) for _ in range(6)] + \
                       [60 + 40 * base + 0.5 * rng.standard_normal(rows) for _ in range(6)]
            buf = _text_block(t, cols, decimals, rng)
            fh.write(buf)
            written += len(buf)
            i0 += rows
        fh.close()
    stamp.write_text(want)


def _csv_files(folder):
    return sorted((folder / "data").glob("*.csv"))


def _warm_up(tmp: Path, ingest_campaign):
    (tmp / "data").mkdir()
    (tmp / "campaign.toml").write_text(TOML)
    (tmp / "sensors.csv").write_text("channel,quantity,unit,sleeper,x_m,y_m,side\nA,displacement,mm,1,0,0,C\n")
    (tmp / "data" / "a.csv").write_text("time_s,A\n" + "".join(f"{i / 1000},{i % 7}\n" for i in range(100)))
    ingest_campaign(tmp, tmp / "a.nc", progress=False)


def _header(path):
    with open(path) as fh:
        fh.readline()
        return fh.readline().strip().split(",")


def _child(mode, folder: Path, out: Path):
    import pyarrow as pa
    import pyarrow.csv as pacsv

    files = _csv_files(folder)
    nbytes = sum(p.stat().st_size for p in files)
    if mode == "ingest":
        # imports and the one-time loading of compiled kernels are not
        # throughput: a tiny campaign is ingested before the clock starts
        import tempfile
        import warnings

        from loadshare.ingest.campaign_writer import ingest_campaign

        warnings.simplefilter("ignore")
        with tempfile.TemporaryDirectory() as tmp:
            _warm_up(Path(tmp), ingest_campaign)
    ru = resource.getrusage(resource.RUSAGE_SELF)
    cpu0 = ru.ru_utime + ru.ru_stime
    t0 = time.perf_counter()
    if mode == "read_csv":
        for p in files:
            names = _header(p)
            tab = pacsv.read_csv(p, read_options=pacsv.ReadOptions(skip_rows=1),
                                 convert_options=pacsv.ConvertOptions(column_types={n: pa.float64() for n in names}))
            del tab
    elif mode == "open_csv":
        for p in files:
            names = _header(p)
            reader = pacsv.open_csv(p, read_options=pacsv.ReadOptions(skip_rows=1, block_size=1 << 24),
                                    convert_options=pacsv.ConvertOptions(column_types={n: pa.float64() for n in names}))
            for _ in reader:
                pass
    elif mode == "ingest":
        ingest_campaign(folder, out, progress=False)
    wall = time.perf_counter() - t0
    ru = resource.getrusage(resource.RUSAGE_SELF)
    cpu = ru.ru_utime + ru.ru_stime - cpu0
    # VmHWM, not ru_maxrss: a child's ru_maxrss keeps the parent's resident size from before exec
    hwm = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:"))
    print(json.dumps({"mode": mode, "bytes": nbytes, "wall_s": wall, "cpu_s": cpu, "peak_rss": hwm * 1024}))


def _run_child(mode, folder, out):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, __file__, "--child", mode, "--dir", str(folder), "--out", str(out)],
                       capture_output=True, text=True, check=False, env=env)
    if r.returncode:
        raise SystemExit(f"{mode} failed:\n{r.stderr}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-gb", type=float, default=1.0, help="raw CSV size of the campaign (default 1.0)")
    ap.add_argument("--cache", type=Path, default=ROOT / ".bench", help="where the generated campaign lives")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each reader (the best is kept)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--dir", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child, args.dir, args.out)
        return 0
    folder = args.cache / f"campaign_{args.size_gb:g}gb"
    generate(folder, args.size_gb)
    out = args.cache / "bench_out.nc"
    for p in _csv_files(folder):  # warm the page cache so that every reader sees the same disk state
        with open(p, "rb") as fh:
            while fh.read(1 << 24):
                pass
    results = {}
    try:
        for _ in range(max(1, args.repeat)):
            for mode in ("read_csv", "open_csv", "ingest"):
                r = _run_child(mode, folder, out)
                if mode not in results or r["wall_s"] < results[mode]["wall_s"]:
                    results[mode] = r
        out_size = out.stat().st_size if out.exists() else 0
    finally:
        out.unlink(missing_ok=True)
    mb = 1e6
    print(f"campaign: {results['ingest']['bytes'] / 1e9:.2f} GB of CSV in {len(_csv_files(folder))} files, "
          f"{os.cpu_count()} CPU cores; netCDF written: {out_size / 1e9:.2f} GB")
    print(f"{'reader':<22} {'MB/s':>8} {'wall s':>8} {'CPU s':>8} {'peak RSS MB':>12}")
    for mode, label in (("read_csv", "pyarrow read_csv"), ("open_csv", "pyarrow open_csv"),
                        ("ingest", "loadshare ingest")):
        r = results[mode]
        print(f"{label:<22} {r['bytes'] / mb / r['wall_s']:>8.1f} {r['wall_s']:>8.2f} {r['cpu_s']:>8.2f} "
              f"{r['peak_rss'] / mb:>12.0f}")
    ratio = results["read_csv"]["wall_s"] / results["ingest"]["wall_s"]
    ratio_s = results["open_csv"]["wall_s"] / results["ingest"]["wall_s"]
    print(f"ingest / pyarrow read_csv rate: {ratio:.2f}  (target >= 0.7); ingest / open_csv: {ratio_s:.2f}")
    best = min(results["read_csv"]["cpu_s"], results["open_csv"]["cpu_s"])
    print(f"CPU work, best pyarrow / ingest: {best / results['ingest']['cpu_s']:.2f} "
          "(the same ratio on a machine whose cores are not shared)")
    print(f"ingest peak RSS: {results['ingest']['peak_rss'] / mb:.0f} MB (target < 1000 MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
