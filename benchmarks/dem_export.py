"""Benchmark: a settled sphere bed under a force-driven sleeper plate, run by
dem_core and, exported with :func:`dem_core.liggghts.write_deck`, by
LIGGGHTS, on 1 and 2 threads / MPI ranks.

The bed: ``--n`` spheres of 4 and 4.8 mm radius (half each) in a box of
plane walls, linear law (kn 2e5 N/m, ks 1.5e5 N/m, mu 0.5, beta 0.3),
settled once by dem_core with local damping and cached in ``.bench/``.  The
timed scenario: local damping off, a plate on top driven by a 20 N
load ramp; each engine runs ``--steps`` steps after a warm-up (dem_core's
JIT and first neighbour build, LIGGGHTS's start-up are outside the timed
loop: LIGGGHTS's own "Loop time" summed over its chunked runs).

The machine's speed drifts, so the runs are interleaved (dem_core, LIGGGHTS,
dem_core, ...) and the figure is the median of the per-pair ratios of
seconds per step, with their range.

Usage::

    python benchmarks/dem_export.py                 # n 3000, 3 pairs
    python benchmarks/dem_export.py --n 8000 --pairs 5
    python benchmarks/dem_export.py --n 1500 --tile 2   # 6000 spheres, settled once

``--tile K`` lays K x K copies of the settled bed side by side in plan (the
box K times as wide and long; the copies meet without a wall between them),
a bed K^2 times larger without settling it: dem_core's kernels run on one
thread below ``dem_core.simulation.PARALLEL_MIN_SPHERES`` unless told
otherwise, and their second thread only pays off on beds of some thousands.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BENCH_DIR = ROOT / ".bench"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import dem_core as dc  # noqa: E402  (before numba threads start)
from dem_core import liggghts as lig  # noqa: E402
from dem_core.packing import random_nonoverlapping  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from interleave import interleave  # noqa: E402

R_SMALL, R_LARGE = 0.004, 0.0048


def _box(n):
    # plan 12 x 12 large diameters, height for a loose fill of n spheres
    side = 12 * 2 * R_LARGE
    vol = n * 4 / 3 * np.pi * (0.5 * (R_SMALL ** 3 + R_LARGE ** 3))
    return (0.0, 0.0, 0.0), (side, side, max(0.1, 5.0 * vol / side ** 2))


def build(pos, radii, lo, hi, local_damping=0.0, threads=None):
    sim = dc.Simulation(lo, hi, gravity=(0.0, 0.0, -9.81), seed=1, local_damping=local_damping,
                        threads=threads)
    grain = sim.add_material("grain", 2650.0)
    steel = sim.add_material("steel", 7800.0)
    sim.set_contact(grain, grain, kn=2e5, ks=1.5e5, mu=0.5, beta_n=0.3, beta_s=0.2)
    sim.set_contact(grain, steel, kn=4e5, ks=3e5, mu=0.3, beta_n=0.3, beta_s=0.2)
    for axis in range(3):
        for val, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            p, nrm = np.zeros(3), np.zeros(3)
            p[axis], nrm[axis] = val, sign
            sim.add_wall(dc.PlaneWall(p, nrm, material=steel))
    sim.add_spheres(pos, radii, material=grain)
    return sim, steel


def settled_bed(n: int):
    BENCH_DIR.mkdir(exist_ok=True)
    cache = BENCH_DIR / f"export_bed_n{n}_v1.npz"
    lo, hi = _box(n)
    if cache.exists():
        z = np.load(cache)
        return z["pos"], z["radii"], lo, hi
    rng = np.random.default_rng(1)
    radii = np.where(rng.random(n) < 0.5, R_SMALL, R_LARGE)
    pos = random_nonoverlapping(lo, hi, radii, seed=1)
    sim, _ = build(pos, radii, lo, hi, local_damping=0.7)
    print(f"settling {n} spheres (cached in {cache.relative_to(ROOT)}) ...", flush=True)
    t0 = time.perf_counter()
    ratio = sim.run_to_equilibrium(ratio=1e-4, max_steps=400_000, check_every=2000)
    print(f"  settled to unbalanced ratio {ratio:.1e} in {time.perf_counter() - t0:.0f} s", flush=True)
    np.savez(cache, pos=sim.positions, radii=radii)
    return sim.positions, radii, lo, hi


def tiled(pos, radii, lo, hi, k: int):
    """k x k copies of a bed in plan, in a box k times as wide and long."""
    span = np.asarray(hi, float) - np.asarray(lo, float)
    shifts = [np.array([a * span[0], b * span[1], 0.0]) for a in range(k) for b in range(k)]
    big_hi = (lo[0] + k * span[0], lo[1] + k * span[1], hi[2])
    return np.vstack([pos + s for s in shifts]), np.tile(radii, k * k), lo, big_hi


def scenario(pos, radii, lo, hi, threads):
    sim, steel = build(pos, radii, lo, hi, threads=threads)
    top = float(np.max(pos[:, 2] + radii))
    half = 0.5 * (hi[0] - lo[0]) - 1e-4
    plate = sim.add_sleeper(dc.BoxSleeper((0.5 * hi[0], 0.5 * hi[1], top + 0.004 + 1e-5),
                                          (half, half, 0.004), steel, mass=0.2,
                                          force=[[0.0, 0.0], [0.05, -20.0]]))
    return sim, plate


def time_dem_core(pos, radii, lo, hi, threads, steps, dt):
    import numba

    numba.set_num_threads(threads)
    sim, _ = scenario(pos, radii, lo, hi, threads)
    sim.run(steps=200, dt=dt)
    t0 = time.perf_counter()
    sim.run(steps=steps, dt=dt)
    return (time.perf_counter() - t0) / steps


def time_liggghts(pos, radii, lo, hi, ranks, steps, dt, chunk):
    sim, _ = scenario(pos, radii, lo, hi, 1)
    tmp = Path(tempfile.mkdtemp(prefix="lig_", dir=BENCH_DIR))
    try:
        lig.write_deck(sim, tmp, time_s=steps * dt, dt=dt, chunk_steps=chunk, sample_steps=chunk)
        res = lig.run_deck(tmp, ranks=ranks)
        return res["loop_s"] / res["steps"]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=3000, help="spheres in the bed (default 3000)")
    ap.add_argument("--steps", type=int, default=2000, help="timed steps per run (default 2000)")
    ap.add_argument("--pairs", type=int, default=3, help="interleaved pairs per case (default 3)")
    ap.add_argument("--tile", type=int, default=1,
                    help="lay K x K copies of the settled bed side by side (default 1)")
    ap.add_argument("--chunk", type=int, default=100,
                    help="LIGGGHTS steps per force value (one run command each; default 100)")
    args = ap.parse_args(argv)
    if lig.find_liggghts() is None:
        print("LIGGGHTS not found: apt-get install -y --no-install-recommends liggghts openmpi-bin")
        return 1
    pos, radii, lo, hi = settled_bed(args.n)
    if args.tile > 1:
        pos, radii, lo, hi = tiled(pos, radii, lo, hi, args.tile)
    sim, _ = scenario(pos, radii, lo, hi, 1)
    dt = 0.3 * sim.critical_timestep()
    print(f"bed: {len(radii)} spheres ({args.tile} x {args.tile} copies of {args.n}), dt {dt:.3e} s, {args.steps} timed steps, "
          f"LIGGGHTS chunks of {args.chunk} steps")
    rows = []
    for par in (1, 2):
        def show(k, a, b, par=par):
            print(f"  {par} thread(s)/rank(s), pair {k}: dem_core {1e3 * a:.3f} ms/step, "
                  f"LIGGGHTS {1e3 * b:.3f} ms/step, ratio {a / b:.2f}", flush=True)

        runs = interleave(lambda: time_dem_core(pos, radii, lo, hi, par, args.steps, dt),
                          lambda: time_liggghts(pos, radii, lo, hi, par, args.steps, dt, args.chunk),
                          args.pairs, show)
        rows.append((par, runs.median_a, runs.median_b, runs.ratio, *runs.ratio_range))
    print("\n| threads / ranks | dem_core ms/step (median) | LIGGGHTS ms/step (median) | "
          "dem_core/LIGGGHTS, median of pairs | range |")
    print("| --- | --- | --- | --- | --- |")
    for par, a, b, med, lo_r, hi_r in rows:
        print(f"| {par} | {1e3 * a:.3f} | {1e3 * b:.3f} | {med:.2f} | {lo_r:.2f}-{hi_r:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
