"""A short, seeded linear-law run whose end state is kept in
``fixtures/dem_linear_reference.npz``: the regression guard of the linear
contact law (both stiffness modes, dashpots, friction, rolling resistance,
plane walls and a moving sleeper).

The fixture was written by the dem_core that preceded the contact
sub-models (``python tests/dem_linear_reference.py``, run from the
repository root of that version); it uses only the API both versions share.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

FIXTURE = Path(__file__).parent / "fixtures" / "dem_linear_reference.npz"
STEPS = 600


def reference_run():
    """The end state (dict of arrays) of the reference scenario."""
    from dem_core import BoxSleeper, PlaneWall, Simulation
    from dem_core.packing import cubic_lattice

    r = 0.002
    rng = np.random.default_rng(7)
    # a lattice squeezed a little (spacing < 2r) between walls that also
    # overlap it: lasting contacts whose springs carry history
    pts = cubic_lattice((0, 0, 0), (0.024, 0.024, 0.016), r, gap=-0.002, jitter=0.002, seed=5)
    lo, hi = pts.min(axis=0) - 0.999 * r, pts.max(axis=0) + 0.999 * r
    sim = Simulation(lo - r, hi + 4 * r, gravity=(0, 0, -9.81), local_damping=0.1, seed=3)
    sand = sim.add_material("sand", 2650.0)
    stone = sim.add_material("stone", 2700.0)
    steel = sim.add_material("steel", 7800.0)
    sim.set_contact(sand, sand, kn=2e5, ks=1.5e5, mu=0.65, beta_n=0.3, beta_s=0.05, mu_r=0.1)
    sim.set_contact(stone, stone, modulus=1e8, stiffness_ratio=4 / 3, mu=0.7, beta_n=0.2,
                    mu_r=0.05, rolling_stiffness_factor=0.5)
    sim.set_contact(sand, stone, kn=1.5e5, ks=1e5, mu=0.6, beta_n=0.25, beta_s=0.02)
    sim.set_contact(sand, steel, kn=1e6, mu=0.3, beta_n=0.2, mu_r=0.02)
    sim.set_contact(stone, steel, modulus=2e8, stiffness_ratio=1.5, mu=0.4, beta_n=0.1)
    n = len(pts)
    for sel, mat, rad in ((slice(0, n, 2), sand, r), (slice(1, n, 2), stone, 1.002 * r)):
        k = len(pts[sel])
        sim.add_spheres(pts[sel], rad, mat, velocities=rng.normal(0, 0.02, (k, 3)),
                        angular_velocities=rng.normal(0, 2.0, (k, 3)))
    for p, nrm in (((lo[0], 0, 0), (1, 0, 0)), ((hi[0], 0, 0), (-1, 0, 0)),
                   ((0, lo[1], 0), (0, 1, 0)), ((0, hi[1], 0), (0, -1, 0)),
                   ((0, 0, lo[2]), (0, 0, 1))):
        sim.add_wall(PlaneWall(p, nrm, steel))
    top = pts[:, 2].max() + r
    sim.add_sleeper(BoxSleeper((0.012, 0.012, top + 0.002 + 1e-5), (0.008, 0.008, 0.002), steel,
                               velocity=(0.0, 0.0, -0.05)))
    sim.run(steps=STEPS, dt=2e-6)
    c = sim.contacts(include_walls=True)
    out = {"positions": sim.positions, "velocities": sim.velocities,
           "angular_velocities": sim.angular_velocities, "forces": sim.forces,
           "torques": sim.torques, "n_contacts": np.array(len(c["i"])),
           "energy": np.array([sim.energy.absolute()[k] for k in sorted(sim.energy.absolute())]),
           # not in the fixture: the scale of the net forces' round-off
           "contact_force_max": np.max(c["normal_force"]), "radius": np.array(r)}
    return {k: np.array(v) for k, v in out.items()}


if __name__ == "__main__":
    sys.path.insert(0, str(Path.cwd()))
    np.savez(FIXTURE, **reference_run())
    print(f"wrote {FIXTURE}")
