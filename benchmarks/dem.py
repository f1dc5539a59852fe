"""Benchmark: dem_core against LIGGGHTS on a settled box of sand grains.

Scenario (the same in both codes)
---------------------------------
Monodisperse spheres, diameter d = 2.5 mm, density 2650 kg/m^3, in a box of
six plane walls, under gravity g = 9.81 m/s^2, linear contact law (the
paper's Eqs. 8-12, sand of Table 4):

* normal spring  F_n = k_n x_n,             k_n = 2e5 N/m
* shear spring   F_s = (F_s)_0 - k_s dx_s,  k_s = 1.5e5 N/m
* Coulomb slider |F_s| <= mu F_n,           mu = 0.65
* normal and shear dashpots; in LIGGGHTS
  ``pair_style gran model hooke/stiffness tangential history
  absolute_damping on`` with gamma_n = gamma_t = 0.6346 N s/m, which is
  restitution e = 0.5 for a sphere pair: with m_c = m/2,
  beta_n = gamma_n / (2 sqrt(m_c k_n)) = 0.2154 and e = exp(-pi beta / sqrt(1-beta^2)).
  dem_core's dashpots are given as critical damping ratios (Eqs. 11-12), so
  beta_n = 0.2154 and beta_s = gamma_t / (2 sqrt(m_c k_s)) = 0.2487 give the
  same coefficients for sphere pairs.  (Against a wall dem_core takes
  m_c = m, so its wall dashpot is sqrt(2) stiffer than LIGGGHTS's absolute
  value: a boundary detail that does not change the cost.)

Time step dt = 1e-6 s.  The packing is settled once (a lattice fill with
small random offsets, dropped under gravity for a short time) and cached in
``.bench/``; both codes start from the same settled positions (LIGGGHTS via
``read_data``) and are timed over a fixed number of steps after a short
warm-up (JIT compilation and the first neighbour build excluded from the
timing in both codes).

Figure of merit: sphere-steps per second, N * steps / loop wall time, on 1
and 2 threads (numba threads for dem_core, MPI ranks for LIGGGHTS).  The two
codes run interleaved, dem_core, LIGGGHTS, dem_core, ... (``--pairs``); the
ratio printed is the median of the per-pair ratios with their range
(``benchmarks/interleave.py``), because this machine's speed drifts within
minutes.

Usage::

    python benchmarks/dem.py            # --quick: N = 10,000 (default)
    python benchmarks/dem.py --full     # N = 10,000 and 50,000
    python benchmarks/dem.py --profile  # also time dem_core's phases
    python benchmarks/dem.py clumps [--clumps 300 --balls 8 --pairs 3]
                                        # the clump-bed case against LAMMPS
                                        # (benchmarks/dem_clumps.py)

LIGGGHTS is the Debian package ``liggghts``; when the executable is missing
the script installs it with ``apt-get update && apt-get install -y liggghts``
(and says so), unless ``--no-install`` is given.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BENCH_DIR = ROOT / ".bench"
if str(ROOT) not in sys.path:       # run as a script from anywhere
    sys.path.insert(0, str(ROOT))

# dem_core picks numba's threading layer (OpenMP first) on import; that only
# holds if it is imported before anything launches numba's threads, such as
# numba.set_num_threads in run_dem_core.  Imported late, numba launches its
# default layer (TBB where libtbb is installed, as LIGGGHTS's package pulls in)
# and the many short parallel regions per step cost noticeably more.
import dem_core  # noqa: E402,F401

sys.path.insert(0, str(Path(__file__).resolve().parent))
from interleave import interleave  # noqa: E402

# --- the scenario ----------------------------------------------------------
D = 2.5e-3            # m
RHO = 2650.0          # kg/m^3
KN = 2.0e5            # N/m
KS = 1.5e5            # N/m
MU = 0.65             # -
GAMMA = 0.6346        # N s/m, both normal and shear (LIGGGHTS absolute damping)
DT = 1.0e-6           # s
G = 9.81              # m/s^2
SKIN = 0.2 * D        # neighbour skin, m (both codes)
LATTICE = 1.02        # lattice spacing / d for the fill
JITTER = 0.01         # random offset amplitude / d
SETTLE_CHUNK = 20_000  # steps per settling stage (20 ms)
SETTLE_MAX = 400_000   # give up settling further after 0.4 s
SETTLE_RATIO = 1e-3    # settled: kinetic energy < SETTLE_RATIO * N m g d
SCENARIO_VERSION = 1


def sphere_mass() -> float:
    return RHO * math.pi / 6.0 * D ** 3


def damping_ratios() -> tuple[float, float]:
    """dem_core critical damping ratios equal to LIGGGHTS's gamma for a pair."""
    mc = 0.5 * sphere_mass()
    return GAMMA / (2 * math.sqrt(mc * KN)), GAMMA / (2 * math.sqrt(mc * KS))


def lattice_fill(n: int, seed: int = 12345):
    """n sphere centres on a simple cubic lattice of spacing LATTICE*d with
    uniform offsets of +-JITTER*d, filled from the bottom, in a box that
    leaves one spacing of head room.  Returns (positions, box_lo, box_hi)."""
    rng = np.random.default_rng(seed)
    s = LATTICE * D
    nx = ny = max(2, int(math.ceil((n / 1.5) ** (1.0 / 3.0))))
    nz = int(math.ceil(n / (nx * ny)))
    k = np.arange(nx * ny * nz)
    ix, iy, iz = k % nx, (k // nx) % ny, k // (nx * ny)
    pos = (np.stack([ix, iy, iz], axis=1)[:n] + 0.5) * s
    pos += rng.uniform(-JITTER * D, JITTER * D, pos.shape)
    lo = np.zeros(3)
    hi = np.array([nx * s, ny * s, (nz + 1) * s])
    return pos, lo, hi


# --- LIGGGHTS --------------------------------------------------------------

def find_liggghts(install: bool) -> str | None:
    exe = shutil.which("liggghts") or shutil.which("lmp_liggghts")
    if exe or not install:
        return exe
    print("LIGGGHTS not found: installing the Debian package "
          "(apt-get update && apt-get install -y liggghts)", flush=True)
    try:
        subprocess.run(["apt-get", "update"], check=True, stdout=subprocess.DEVNULL)
        subprocess.run(["apt-get", "install", "-y", "liggghts"], check=True,
                       stdout=subprocess.DEVNULL)
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"could not install LIGGGHTS: {exc}", flush=True)
        return None
    return shutil.which("liggghts")


def write_liggghts_data(path: Path, pos, lo, hi, vel=None) -> None:
    """``read_data`` file for ``atom_style granular``:
    ``id type diameter density x y z`` (SI)."""
    n = len(pos)
    lines = ["dem_core benchmark packing", "", f"{n} atoms", "1 atom types", "",
             f"{lo[0]:.17g} {hi[0]:.17g} xlo xhi", f"{lo[1]:.17g} {hi[1]:.17g} ylo yhi",
             f"{lo[2]:.17g} {hi[2]:.17g} zlo zhi", "", "Atoms", ""]
    lines += [f"{k + 1} 1 {D:.17g} {RHO:.17g} {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}"
              for k, p in enumerate(np.asarray(pos, dtype=float))]
    if vel is not None:
        lines += ["", "Velocities", ""]
        lines += [f"{k + 1} {v[0]:.17g} {v[1]:.17g} {v[2]:.17g} 0 0 0"
                  for k, v in enumerate(np.asarray(vel, dtype=float))]
    path.write_text("\n".join(lines) + "\n")


def liggghts_input(data_file: str, lo, hi, warmup: int, steps: int, dump: str | None) -> str:
    walls = []
    for axis, name in enumerate("xyz"):
        for val in (lo[axis], hi[axis]):
            walls.append(f"fix w{len(walls)} all wall/gran model hooke/stiffness tangential history "
                         f"primitive type 1 {name}plane {val:.17g} absolute_damping on")
    dump_cmds = []
    if dump:
        dump_cmds = [f"dump d all custom {warmup + steps} {dump} id x y z vx vy vz",
                     "dump_modify d sort id"]
    return "\n".join([
        "atom_style granular",
        "atom_modify map array",
        "boundary f f f",
        "newton off",
        "communicate single vel yes",
        "units si",
        "processors * * 1",
        f"read_data {data_file}",
        f"neighbor {SKIN:.17g} bin",
        "neigh_modify delay 0",
        f"fix m1 all property/global kn peratomtypepair 1 {KN:.17g}",
        f"fix m2 all property/global kt peratomtypepair 1 {KS:.17g}",
        f"fix m3 all property/global gamman_abs peratomtypepair 1 {GAMMA:.17g}",
        f"fix m4 all property/global gammat_abs peratomtypepair 1 {GAMMA:.17g}",
        f"fix m5 all property/global coefficientFriction peratomtypepair 1 {MU:.17g}",
        "pair_style gran model hooke/stiffness tangential history absolute_damping on",
        "pair_coeff * *",
        f"timestep {DT:.17g}",
        f"fix gravi all gravity {G:.17g} vector 0.0 0.0 -1.0",
        *walls,
        "fix integr all nve/sphere",
        "compute ke all ke",
        "thermo_style custom step atoms c_ke",
        f"thermo {max(1, warmup + steps)}",
        *dump_cmds,
        f"run {warmup}",
        f"run {steps}",
        "",
    ])


_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def run_liggghts(exe: str, pos, lo, hi, steps: int, ranks: int, *, warmup: int = 200,
                 dump: bool = False, vel=None, workdir: Path | None = None) -> dict:
    """Run the scenario in LIGGGHTS on ``ranks`` MPI ranks; return the loop
    time of the timed run (s), sphere-steps/s and, with ``dump``, the final
    positions and velocities (sorted by id)."""
    tmp = Path(tempfile.mkdtemp(prefix="lig_", dir=workdir))
    try:
        write_liggghts_data(tmp / "packing.data", pos, lo, hi, vel)
        (tmp / "in.bench").write_text(liggghts_input("packing.data", lo, hi, warmup, steps,
                                                     "final.dump" if dump else None))
        cmd = [exe, "-in", "in.bench", "-log", "log.liggghts", "-nocite"]
        if ranks > 1 or shutil.which("mpirun"):
            mpirun = shutil.which("mpirun")
            if mpirun:
                cmd = [mpirun, "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
            elif ranks > 1:
                raise RuntimeError("mpirun not found: cannot run LIGGGHTS on several ranks")
        env = dict(os.environ, OMP_NUM_THREADS="1")
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, env=env)
        out = proc.stdout + proc.stderr
        loops = _LOOP.findall(out)
        if proc.returncode != 0 or not loops:
            tail = "\n".join(out.strip().splitlines()[-15:])
            raise RuntimeError(f"LIGGGHTS failed (exit {proc.returncode}):\n{tail}")
        loop_s, nproc, nsteps, natoms = loops[-1]
        loop_s, nsteps, natoms = float(loop_s), int(nsteps), int(natoms)
        res = {"code": "LIGGGHTS", "ranks": int(nproc), "steps": nsteps, "n": natoms,
               "loop_s": loop_s, "sphere_steps_per_s": natoms * nsteps / loop_s}
        if natoms != len(pos):
            raise RuntimeError(f"LIGGGHTS lost particles: {natoms} of {len(pos)} left")
        if dump:
            res.update(read_dump(tmp / "final.dump"))
        return res
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def read_dump(path: Path) -> dict:
    """Last frame of a LIGGGHTS custom dump ``id x y z vx vy vz``."""
    lines = path.read_text().splitlines()
    last = max(i for i, s in enumerate(lines) if s.startswith("ITEM: TIMESTEP"))
    n = int(lines[last + 3])
    rows = np.array([[float(v) for v in s.split()] for s in lines[last + 9:last + 9 + n]])
    rows = rows[np.argsort(rows[:, 0])]
    return {"positions": rows[:, 1:4], "velocities": rows[:, 4:7]}


# --- dem_core --------------------------------------------------------------

def build_dem_core(pos, lo, hi):
    """The scenario as a dem_core Simulation (walls on the six box faces)."""
    import dem_core as dc

    beta_n, beta_s = damping_ratios()
    sim = dc.Simulation(lo, hi, gravity=(0.0, 0.0, -G), seed=1)
    sand = sim.add_material("sand", RHO)
    sim.set_contact(sand, sand, dc.ContactLaw(kn=KN, ks=KS, mu=MU, beta_n=beta_n, beta_s=beta_s))
    sim.add_spheres(np.asarray(pos, dtype=float), np.full(len(pos), 0.5 * D), material=sand)
    for axis in range(3):
        for val, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            point = np.zeros(3)
            point[axis] = val
            normal = np.zeros(3)
            normal[axis] = sign
            sim.add_wall(dc.PlaneWall(point, normal, material=sand))
    return sim


def _sim_set_skin(sim):
    for name in ("skin", "neighbor_skin", "verlet_skin"):
        if hasattr(sim, name):
            try:
                setattr(sim, name, SKIN)
            except AttributeError:
                pass
            return


def _rss_bytes() -> int:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return 0


def run_dem_core(pos, lo, hi, steps: int, threads: int, *, warmup: int = 200) -> dict:
    import numba

    numba.set_num_threads(threads)
    rss0 = _rss_bytes()
    sim = build_dem_core(pos, lo, hi)
    _sim_set_skin(sim)
    sim.run(steps=warmup, dt=DT)
    t0 = time.perf_counter()
    sim.run(steps=steps, dt=DT)
    wall = time.perf_counter() - t0
    rss1 = _rss_bytes()
    n = len(pos)
    state = sim.state_arrays()
    state_bytes = sum(np.asarray(v).nbytes for v in state.values())
    res = {"code": "dem_core", "threads": threads, "steps": steps, "n": n, "loop_s": wall,
           "sphere_steps_per_s": n * steps / wall,
           "state_bytes_per_particle": state_bytes / n,
           "rss_growth_bytes_per_particle": max(0, rss1 - rss0) / n}
    return res


def profile_dem_core(pos, lo, hi, threads: int, reps: int = 200) -> dict:
    """Seconds per call of each phase of dem_core's step, timed by calling
    its kernels one by one on the settled state (uses the package's
    internal kernels and state tuples; for diagnosis only)."""
    import numba
    from dem_core.contact import pair_forces, sphere_forces
    from dem_core.integrate import kick_drift_spheres
    from dem_core.stepper import boundary_reactions, rebuild

    numba.set_num_threads(threads)
    sim = build_dem_core(pos, lo, hi)
    _sim_set_skin(sim)
    sim.run(steps=200, dt=DT)
    rb0, st0 = sim.n_rebuilds, sim.step_count
    t0 = time.perf_counter()
    sim.run(steps=reps, dt=DT)
    step = (time.perf_counter() - t0) / reps
    rebuild_every = reps / max(1, sim.n_rebuilds - rb0)
    S, C, B, NB = sim._tuples()
    x, v, w, f, t, fd, td, r, mat, me, inv_m, inv_i, body, x_ref, eacc = S
    (btype, bpar, bvel, bmat, bmode, bmass, bweight, btrack, bforce, bwork, bext,
     whist, wforce, wfn) = B
    nb_start, nb_j, hist, pf, ptj, pfn, tr_start, tr_k, wc_start, wc_b = NB

    def timed(fn, k):
        fn()
        t1 = time.perf_counter()
        for _ in range(k):
            fn()
        return (time.perf_counter() - t1) / k

    out = {"step_s": step, "steps_between_rebuilds": rebuild_every,
           "list_pairs_per_sphere": len(nb_j) / len(r),
           "contacts_per_sphere": 2 * float(np.count_nonzero(pfn)) / len(r),
           "wall_candidates_per_sphere": len(wc_b) / len(r)}
    out["pair_forces_s"] = timed(lambda: pair_forces(x, v, w, r, mat, me, sim.table, nb_start,
                                                     nb_j, hist, pf, ptj, pfn, f, t, eacc, 0.0),
                                 reps)
    out["sphere_forces_walls_gather_s"] = timed(lambda: sphere_forces(
        x, v, w, r, mat, me, body, sim.table, sim.gravity, pf, ptj, tr_start, tr_k,
        wc_start, wc_b, btype, bpar, bvel, bmat, whist, wforce, wfn, f, t, fd, td,
        sim.local_damping, eacc, 0.0), reps)
    react = np.zeros((len(btype), 3))
    out["boundary_reactions_s (moving walls only)"] = timed(lambda: boundary_reactions(wforce, btrack, react), reps)
    zero_f = np.zeros_like(f)
    # one sweep per step: previous second half kick, first half kick, drift
    # (zero forces and velocities allocated once: the state does not move)
    zero_v, zero_w = np.zeros_like(v), np.zeros_like(w)
    out["integration_s"] = timed(lambda: kick_drift_spheres(
        x, zero_v, zero_w, zero_f, zero_f, zero_f, zero_f, inv_m, inv_i, body, x_ref, 0.0, 2),
        reps)
    out["neighbor_rebuild_s"] = timed(lambda: rebuild(S, B, NB, sim._skin(), sim.lo, sim.hi), 3)
    out["rebuild_per_step_s"] = out["neighbor_rebuild_s"] / rebuild_every
    return out


def _dem_positions_velocities(sim):
    from dem_core.output import particle_arrays

    arr = particle_arrays(sim)
    return {"positions": np.asarray(arr["position"]), "velocities": np.asarray(arr["velocity"])}


# --- the cached settled packing ----------------------------------------------

def settled_packing(n: int, settle_with: str, lig_exe: str | None) -> dict:
    BENCH_DIR.mkdir(exist_ok=True)
    cache = BENCH_DIR / f"dem_settled_n{n}_v{SCENARIO_VERSION}.npz"
    if cache.exists():
        z = np.load(cache)
        print(f"settled packing of {n} spheres read from {cache.relative_to(ROOT)} "
              f"(settled by {str(z['settled_by'])})", flush=True)
        return {k: z[k] for k in z.files}
    pos, lo, hi = lattice_fill(n)
    who = settle_with
    if who == "auto":
        who = "liggghts" if lig_exe else "dem_core"
    print(f"settling {n} spheres from a lattice fill with {who}, in stages of "
          f"{SETTLE_CHUNK} steps until kinetic energy < {SETTLE_RATIO:g} N m g d ...", flush=True)
    t0 = time.perf_counter()
    m = sphere_mass()
    pe_scale = n * m * G * D
    vel = np.zeros_like(pos)
    done = 0
    sim = None
    while True:
        if who == "liggghts":
            if not lig_exe:
                raise SystemExit("--settle-with liggghts but LIGGGHTS is not available")
            out = run_liggghts(lig_exe, pos, lo, hi, SETTLE_CHUNK,
                               ranks=min(2, os.cpu_count() or 1), warmup=0, dump=True, vel=vel)
        else:
            if sim is None:
                sim = build_dem_core(pos, lo, hi)
                _sim_set_skin(sim)
            sim.run(steps=SETTLE_CHUNK, dt=DT)
            out = _dem_positions_velocities(sim)
        pos, vel = out["positions"], out["velocities"]
        done += SETTLE_CHUNK
        ke = 0.5 * m * float(np.sum(vel ** 2))
        print(f"  {done * DT * 1e3:.0f} ms: kinetic energy / (N m g d) = {ke / pe_scale:.2e}", flush=True)
        if ke / pe_scale < SETTLE_RATIO or done >= SETTLE_MAX:
            break
    print(f"  settled in {time.perf_counter() - t0:.0f} s", flush=True)
    data = {"positions": out["positions"], "lo": lo, "hi": hi,
            "settled_by": np.array(who), "kinetic_ratio": np.array(ke / pe_scale)}
    tmp = cache.with_suffix(".tmp.npz")
    np.savez(tmp, **data)
    os.replace(tmp, cache)
    return data


# --- main --------------------------------------------------------------------

def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["clumps"]:
        import dem_clumps

        return dem_clumps.main(argv[1:])
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="N = 10,000 only (default)")
    g.add_argument("--full", action="store_true", help="N = 10,000 and 50,000")
    ap.add_argument("--sizes", type=str, default=None, help="comma separated N (overrides)")
    ap.add_argument("--steps", type=int, default=None,
                    help="timed steps (default 3000 quick, 5000 full)")
    ap.add_argument("--threads", type=str, default="1,2", help="thread / rank counts")
    ap.add_argument("--settle-with", choices=("auto", "liggghts", "dem_core"), default="auto")
    ap.add_argument("--no-liggghts", action="store_true", help="time dem_core only")
    ap.add_argument("--no-dem-core", action="store_true", help="time LIGGGHTS only")
    ap.add_argument("--no-install", action="store_true", help="do not apt-get install LIGGGHTS")
    ap.add_argument("--profile", action="store_true", help="print dem_core phase timings")
    ap.add_argument("--json", type=str, default=None, help="write the results here")
    ap.add_argument("--pairs", type=int, default=3,
                    help="interleaved dem_core / LIGGGHTS pairs per case; the ratio is the median "
                         "of the per-pair ratios (default 3)")
    args = ap.parse_args(argv)

    sizes = [10_000, 50_000] if args.full else [10_000]
    if args.sizes:
        sizes = [int(s) for s in args.sizes.split(",")]
    steps = args.steps or (5000 if args.full else 3000)
    threads = [int(t) for t in args.threads.split(",")]

    lig = None if args.no_liggghts else find_liggghts(install=not args.no_install)
    if not args.no_liggghts and lig is None:
        print("LIGGGHTS unavailable: timing dem_core only", flush=True)
    results = []
    for n in sizes:
        pack = settled_packing(n, args.settle_with, lig)
        pos, lo, hi = pack["positions"], pack["lo"], pack["hi"]
        print(f"\nN = {n}, {steps} steps of dt = {DT:g} s from the settled state "
              f"(load average now {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)", flush=True)
        row = {"n": n, "steps": steps}
        for t in threads:
            last = {}

            def ours(t=t):
                last["dem_core"] = run_dem_core(pos, lo, hi, steps, t)
                return last["dem_core"]["sphere_steps_per_s"]

            def theirs(t=t):
                return run_liggghts(lig, pos, lo, hi, steps, t)["sphere_steps_per_s"]

            def show(k, a, b, t=t):
                print(f"  {t} thread(s)/rank(s), pair {k}: dem_core {a:.3e}, LIGGGHTS {b:.3e} "
                      f"sphere-steps/s, ratio {a / b:.2f}", flush=True)

            if lig and not args.no_dem_core:
                runs = interleave(ours, theirs, args.pairs, show)
                row[f"dem_core_{t}"], row[f"liggghts_{t}"] = runs.median_a, runs.median_b
                row[f"ratio_{t}"] = runs.ratio
                row[f"ratio_{t}_range"] = runs.ratio_range
            else:
                one = theirs if lig else ours
                rates = [one() for _ in range(args.pairs)]
                row[f"{'liggghts' if lig else 'dem_core'}_{t}"] = statistics.median(rates)
            if "dem_core" in last:
                row["dem_core_state_bytes_per_particle"] = last["dem_core"]["state_bytes_per_particle"]
                row["dem_core_rss_bytes_per_particle"] = last["dem_core"]["rss_growth_bytes_per_particle"]
            for code in ("liggghts", "dem_core"):
                if f"{code}_{t}" in row:
                    print(f"  {code:9s} {t} thread(s)/rank(s): {row[f'{code}_{t}']:.3e} sphere-steps/s "
                          f"(median of {args.pairs})", flush=True)
        if not args.no_dem_core:
            import numba
            row["numba_threading_layer"] = numba.threading_layer()
            print(f"  dem_core ran on numba's {row['numba_threading_layer']} threading layer")
        if args.profile and not args.no_dem_core:
            for t in threads:
                prof = profile_dem_core(pos, lo, hi, t)
                row[f"dem_core_profile_{t}"] = prof
                print(f"  dem_core profile, {t} thread{'s' if t > 1 else ''} (per step unless noted):")
                for k, val in prof.items():
                    print(f"    {k:32s} {val:.4g}")
        for t in threads:
            if f"ratio_{t}" in row:
                r_lo, r_hi = row[f"ratio_{t}_range"]
                print(f"  dem_core / LIGGGHTS sphere-steps/s on {t}: {row[f'ratio_{t}']:.2f} "
                      f"(median of {args.pairs} interleaved pairs, range {r_lo:.2f}-{r_hi:.2f})")
        for code in ("dem_core", "liggghts"):
            if f"{code}_1" in row and f"{code}_2" in row:
                row[f"{code}_speedup_2"] = row[f"{code}_2"] / row[f"{code}_1"]
                print(f"  {code} 2-thread speedup: {row[f'{code}_speedup_2']:.2f}")
        if "dem_core_state_bytes_per_particle" in row:
            print(f"  dem_core memory per particle: state {row['dem_core_state_bytes_per_particle']:.0f} B, "
                  f"process growth {row['dem_core_rss_bytes_per_particle']:.0f} B")
        results.append(row)
    ok = any("ratio_1" in row or "dem_core_speedup_2" in row for row in results)
    for row in results:
        if "ratio_1" in row:
            ok &= row["ratio_1"] >= 1.0
        if "dem_core_speedup_2" in row:
            ok &= row["dem_core_speedup_2"] >= 1.7
    print("\ntargets (dem_core >= LIGGGHTS on 1 core, 2-thread speedup >= 1.7): "
          + ("met" if ok else "NOT met (or not measured)"))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
