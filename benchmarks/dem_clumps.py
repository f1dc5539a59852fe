"""Benchmark: a settled bed of ballast-stone clumps, dem_core against LAMMPS.

The workload of the ballast beds (``loadshare dem validate``) is clumps, and
LIGGGHTS-PUBLIC cannot read a settled clump bed (its ``fix multisphere``
builds bodies from templates at insertion), so the peer here is LAMMPS
(Debian package ``lammps``: packages GRANULAR and RIGID) with the clumps as
rigid bodies of overlapping spheres:

* ``atom_style sphere`` with a molecule id per clump (``fix property/atom
  mol``), ``fix rigid/small molecule`` integrating each clump,
  ``neigh_modify exclude molecule/intra all`` (no contacts inside a clump);
* ``pair_style granular``, ``hooke`` normal spring ``k_n`` with
  ``damping mass_velocity`` (``F_d = eta m_eff v_n``, ``m_eff`` the bodies'
  reduced mass), ``linear_history`` tangential spring ``k_t`` and Coulomb
  limit ``mu``; ``fix wall/gran`` planes with the same law.

dem_core's dashpots are critical ratios (Eqs. 11-12: ``2 beta sqrt(m_c k)``),
LAMMPS's ``eta m_eff``: ``eta = 2 beta sqrt(k / m_c)`` is the same force for
the clump mass ``m_c`` of a pair of equal clumps; all clumps here are one
template.  Each ball's density is scaled so that its clump's balls weigh
what dem_core's clump weighs (the union volume, overlaps counted once);
LAMMPS takes the inertia from the balls, dem_core from the union: the same
bodies to within their overlap, which does not change the cost.

The bed: ``--clumps`` stones of ``--balls`` balls (``ballast_stone_template``,
40 mm), rained from a loose lattice into a box of plane walls and run by
dem_core with local damping until the unbalanced-force ratio is 1e-3 or
for at most 200,000 steps (the ratio reached is printed; cached in
``.bench/``).  The timed scenario: that bed under gravity,
local damping off, ``--steps`` steps after a warm-up in each engine (its
JIT and first neighbour build, LAMMPS's set-up outside the timed loop:
LAMMPS's own "Loop time").  The runs are interleaved (dem_core, LAMMPS,
dem_core, ...) on 1 and 2 threads / MPI ranks; the figure is the median of
the per-pair ratios of seconds per step, with their range, and each
engine's ball-steps per second and microseconds per clump-step.  Both
engines start from the same state (velocities zero); the speed of
the fastest ball at the end of each run is printed beside the times, so that
a bed that does not stay at rest in one engine (a law mapped wrong) shows.

Usage::

    python benchmarks/dem_clumps.py                      # 300 clumps of 8 balls
    python benchmarks/dem_clumps.py --clumps 600 --balls 34 --pairs 5
"""
from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import subprocess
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
from dem_core.output import particle_arrays  # noqa: E402
from dem_core.quaternion import quat_mul  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from interleave import interleave  # noqa: E402

SIZE = 0.04           # stone length, m
DENSITY = 2650.0      # kg/m^3
KN, KS, MU = 1e6, 7.5e5, 0.6
BETA_N, BETA_S = 0.3, 0.2


def _box(n_clumps: int):
    side = 6 * SIZE
    height = max(0.3, 4.0 * n_clumps * SIZE ** 3 / side ** 2)
    return (0.0, 0.0, 0.0), (side, side, height)


def build(template, positions, orientations, lo, hi, *, threads=None, local_damping=0.0):
    sim = dc.Simulation(lo, hi, gravity=(0.0, 0.0, -9.81), seed=1, local_damping=local_damping,
                        threads=threads)
    stone = sim.add_material("stone", DENSITY)
    steel = sim.add_material("steel", 7800.0)
    sim.set_contact(stone, stone, kn=KN, ks=KS, mu=MU, beta_n=BETA_N, beta_s=BETA_S)
    sim.set_contact(stone, steel, kn=KN, ks=KS, mu=MU, beta_n=BETA_N, beta_s=BETA_S)
    for axis in range(3):
        for val, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            p, nrm = np.zeros(3), np.zeros(3)
            p[axis], nrm[axis] = val, sign
            sim.add_wall(dc.PlaneWall(p, nrm, material=steel))
    sim.add_clumps(template, positions, orientations=orientations, material=stone)
    return sim


def settled_bed(n_clumps: int, balls: int):
    """Clump centres and orientations of a bed settled by dem_core (cached)."""
    template = dc.ballast_stone_template(SIZE, balls, seed=2)
    lo, hi = _box(n_clumps)
    BENCH_DIR.mkdir(exist_ok=True)
    cache = BENCH_DIR / f"clump_bed_n{n_clumps}_b{balls}_v3.npz"
    if cache.exists():
        z = np.load(cache)
        return template, z["pos"], z["quat"], lo, tuple(z["hi"])
    # a loose lattice of stones, randomly turned, rained in and settled with local damping
    # a stone turned any way stays within its bounding sphere: no ball starts behind a wall
    reach = 1.02 * template.bounding_radius
    pitch = 2.0 * reach
    per = int((hi[0] - lo[0]) // pitch)
    cells = [(i, j, k) for k in range(10 ** 4) for j in range(per) for i in range(per)][:n_clumps]
    pos = np.array([[lo[0] + reach + i * pitch, lo[1] + reach + j * pitch,
                     lo[2] + reach + k * pitch] for i, j, k in cells])
    hi = (hi[0], hi[1], max(hi[2], float(pos[:, 2].max() + SIZE)))
    sim = build(template, pos, "random", lo, hi, local_damping=0.7)
    print(f"settling {n_clumps} clumps of {balls} balls (cached in {cache.relative_to(ROOT)}) ...",
          flush=True)
    t0 = time.perf_counter()
    ratio = sim.run_to_equilibrium(ratio=1e-3, max_steps=200_000, check_every=2000)
    print(f"  unbalanced ratio {ratio:.1e} after {time.perf_counter() - t0:.0f} s", flush=True)
    # clump_orientations turn the principal frame to the lab; add_clumps takes the
    # turn of the template's input frame: q_input = q_principal * conj(frame_quat)
    inv = np.asarray(template.frame_quat, float) * np.array([1.0, -1.0, -1.0, -1.0])
    quat = np.array([quat_mul(np.asarray(q, float), inv) for q in sim.clump_orientations])
    np.savez(cache, pos=sim.clump_positions, quat=quat, hi=np.asarray(hi))
    return template, sim.clump_positions.copy(), quat, lo, hi


def time_dem_core(template, pos, quat, lo, hi, threads, steps, dt):
    import numba

    numba.set_num_threads(threads)
    sim = build(template, pos, quat, lo, hi, threads=threads)
    sim.run(steps=200, dt=dt)
    t0 = time.perf_counter()
    sim.run(steps=steps, dt=dt)
    return (time.perf_counter() - t0) / steps, sim


def _lammps_files(sim, folder: Path, dt: float, steps: int, warmup: int) -> None:
    """The dem_core bed as a LAMMPS data file and input deck (see the module doc)."""
    x, r = sim.positions, sim.radii
    body = np.asarray(particle_arrays(sim)["body"])
    m_clump = sim.clump_masses[0]
    ball_vol = 4.0 / 3.0 * math.pi * r ** 3
    per_body = np.bincount(body, weights=ball_vol)
    rho = m_clump / per_body[body]  # each clump's balls weigh the clump's union mass
    lo, hi = sim.lo, sim.hi
    skin = 0.3 * float(np.mean(r))
    lines = ["dem_core clump bed for LAMMPS", "", f"{len(r)} atoms", "1 atom types", ""]
    lines += [f"{lo[d]:.17g} {hi[d]:.17g} {a}lo {a}hi" for d, a in enumerate("xyz")]
    lines += ["", "Atoms # sphere", ""]
    lines += [f"{k + 1} 1 {2 * r[k]:.17g} {rho[k]:.17g} {x[k, 0]:.17g} {x[k, 1]:.17g} {x[k, 2]:.17g}"
              for k in range(len(r))]
    lines += ["", "Molecules", ""] + [f"{k + 1} {body[k] + 1}" for k in range(len(r))]
    (folder / "bed.data").write_text("\n".join(lines) + "\n")
    m_c = 0.5 * m_clump
    eta_n = 2.0 * BETA_N * math.sqrt(KN / m_c)
    eta_t = 2.0 * BETA_S * math.sqrt(KS / m_c)
    law = (f"hooke {KN:.17g} {eta_n:.17g} tangential linear_history {KS:.17g} {eta_t / eta_n:.17g} "
           f"{MU:.17g} damping mass_velocity")
    deck = [
        "units si", "atom_style sphere", "atom_modify map array", "boundary f f f", "newton off",
        # ghosts as far as a whole stone reaches, so that each rank sees its bodies whole
        f"comm_modify vel yes cutoff {1.2 * SIZE + 2 * float(r.max()) + skin:.17g}",
        "fix mol all property/atom mol ghost yes",
        "read_data bed.data fix mol NULL Molecules",
        f"neighbor {skin:.17g} bin", "neigh_modify delay 0 exclude molecule/intra all",
        "pair_style granular", f"pair_coeff * * {law}",
        f"timestep {dt:.17g}",
        "fix grav all gravity 9.81 vector 0 0 -1",
        f"fix wx all wall/gran granular {law} xplane {lo[0]:.17g} {hi[0]:.17g}",
        f"fix wy all wall/gran granular {law} yplane {lo[1]:.17g} {hi[1]:.17g}",
        f"fix wz all wall/gran granular {law} zplane {lo[2]:.17g} {hi[2]:.17g}",
        "fix bodies all rigid/small molecule",
        "thermo_style custom step atoms cpu", "thermo 1000",
        f"run {warmup}",
        f"run {steps}",
        "write_dump all custom final.dump id vx vy vz modify sort id",
    ]
    (folder / "in.clumps").write_text("\n".join(deck) + "\n")


_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps")


def time_lammps(sim, ranks, steps, dt, warmup=200):
    tmp = Path(tempfile.mkdtemp(prefix="lmp_", dir=BENCH_DIR))
    try:
        _lammps_files(sim, tmp, dt, steps, warmup)
        cmd = ["lmp", "-in", "in.clumps", "-log", "log.lammps", "-nocite", "-screen", "none"]
        if shutil.which("mpirun"):
            cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
        env = dict(os.environ, OMP_NUM_THREADS="1")
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, env=env)
        log = (tmp / "log.lammps").read_text(errors="replace") if (tmp / "log.lammps").exists() else ""
        loops = _LOOP.findall(log)
        if proc.returncode != 0 or len(loops) < 2:
            tail = " | ".join((log + proc.stderr).strip().splitlines()[-5:])
            raise RuntimeError(f"LAMMPS failed (exit {proc.returncode}): {tail}")
        v = np.loadtxt(tmp / "final.dump", skiprows=9, ndmin=2)[:, 1:4]
        return float(loops[-1][0]) / int(loops[-1][2]), float(np.max(np.linalg.norm(v, axis=1)))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--clumps", type=int, default=300, help="stones in the bed (default 300)")
    ap.add_argument("--balls", type=int, default=8, help="balls per stone (default 8; the beds use 34)")
    ap.add_argument("--steps", type=int, default=2000, help="timed steps per run (default 2000)")
    ap.add_argument("--pairs", type=int, default=3, help="interleaved pairs per case (default 3)")
    ap.add_argument("--threads", type=str, default="1,2", help="thread / rank counts (default 1,2)")
    args = ap.parse_args(argv)
    if shutil.which("lmp") is None:
        print("LAMMPS not found: apt-get install -y --no-install-recommends lammps openmpi-bin")
        return 1
    template, pos, quat, lo, hi = settled_bed(args.clumps, args.balls)
    probe = build(template, pos, quat, lo, hi)
    dt = 0.3 * probe.critical_timestep()
    n_balls = probe.n_spheres
    print(f"bed: {args.clumps} clumps of {args.balls} balls ({n_balls} balls), dt {dt:.3e} s, "
          f"{args.steps} timed steps")
    rows = []
    for par in (int(v) for v in args.threads.split(",")):
        last = {}

        def ours(par=par):
            a, sim = time_dem_core(template, pos, quat, lo, hi, par, args.steps, dt)
            last["v"] = float(np.max(np.linalg.norm(sim.velocities, axis=1)))
            return a

        def theirs(par=par):
            b, last["v_lammps"] = time_lammps(probe, par, args.steps, dt)
            return b

        def show(k, a, b, par=par):
            print(f"  {par} thread(s)/rank(s), pair {k}: dem_core {1e3 * a:.3f} ms/step, "
                  f"LAMMPS {1e3 * b:.3f} ms/step, ratio {a / b:.2f}; fastest ball at the end "
                  f"{1e3 * last['v']:.2f} / {1e3 * last['v_lammps']:.2f} mm/s", flush=True)

        runs = interleave(ours, theirs, args.pairs, show)
        rows.append((par, runs.median_a, runs.median_b, runs.ratio, *runs.ratio_range))
    print("\n| threads / ranks | dem_core ms/step | LAMMPS ms/step | dem_core/LAMMPS, median of pairs "
          "| range | dem_core ball-steps/s | LAMMPS ball-steps/s | dem_core us per clump-step |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for par, a, b, med, r_lo, r_hi in rows:
        print(f"| {par} | {1e3 * a:.3f} | {1e3 * b:.3f} | {med:.2f} | {r_lo:.2f}-{r_hi:.2f} | "
              f"{n_balls / a:.3g} | {n_balls / b:.3g} | {1e6 * a / args.clumps:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
