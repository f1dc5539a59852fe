"""Energy: conservation for undamped frictionless systems, momentum in
collisions, and closure of the paper's balance (Eqs. 15-23) on a packing
loaded by a sleeper."""
import math

import numpy as np
import pytest

from dem_core import BoxSleeper, PlaneWall, Simulation
from dem_core.packing import cubic_lattice, random_nonoverlapping


def _box_walls(sim, lo, hi, mat, top=True):
    walls = [((lo[0], 0, 0), (1, 0, 0)), ((hi[0], 0, 0), (-1, 0, 0)),
             ((0, lo[1], 0), (0, 1, 0)), ((0, hi[1], 0), (0, -1, 0)),
             ((0, 0, lo[2]), (0, 0, 1))]
    if top:
        walls.append(((0, 0, hi[2]), (0, 0, -1)))
    for p, n in walls:
        sim.add_wall(PlaneWall(p, n, mat))


def test_undamped_frictionless_gas_conserves_energy_and_momentum():
    lo, hi = np.zeros(3), np.full(3, 0.04)
    r = 0.002
    pos = random_nonoverlapping(lo, hi, np.full(60, r), seed=3)
    rng = np.random.default_rng(4)
    vel = rng.normal(0, 0.5, (60, 3))
    sim = Simulation(lo - 0.01, hi + 0.01, gravity=(0, 0, 0), seed=1)
    m = sim.add_material("a", 2500.0)
    sim.set_contact(m, m, kn=5e4, ks=5e4, mu=0.0)
    sim.add_spheres(pos, r, m, velocities=vel)
    p0 = (sim.masses[:, None] * sim.velocities).sum(axis=0)
    e0 = sim.kinetic_energy() + sim.strain_energy()
    dt = 0.05 * sim.critical_timestep()
    sim.run(time=0.03, dt=dt)     # no walls: free gas, many collisions early on
    ncoll = sim.n_rebuilds
    p1 = (sim.masses[:, None] * sim.velocities).sum(axis=0)
    assert np.allclose(p1, p0, rtol=0, atol=1e-13 * np.abs(sim.masses[:, None] * vel).sum())
    e1 = sim.kinetic_energy() + sim.strain_energy()
    assert e1 == pytest.approx(e0, rel=2e-3)
    assert ncoll > 3
    # velocities changed: collisions did happen
    assert np.max(np.abs(sim.velocities - vel)) > 0.1


def test_bouncing_in_box_with_gravity_conserves_energy():
    lo, hi = np.zeros(3), np.full(3, 0.03)
    r = 0.002
    pos = random_nonoverlapping(lo, hi, np.full(30, r), seed=5)
    sim = Simulation(lo, hi, gravity=(0, 0, -9.81))
    m = sim.add_material("a", 2500.0)
    w = sim.add_material("w", 7800.0)
    sim.set_contact(m, m, kn=5e4, mu=0.0)
    sim.set_contact(m, w, kn=5e4, mu=0.0)
    sim.add_spheres(pos, r, m, velocities=np.random.default_rng(1).normal(0, 0.3, (30, 3)))
    _box_walls(sim, lo, hi, w)
    sim.energy.reset()
    sim.run(time=0.05, dt=0.05 * sim.critical_timestep())
    c = sim.energy.components()
    total = c["kinetic"] + c["gravitational"] + c["strain"]
    scale = sim.kinetic_energy()
    assert abs(total) < 2e-3 * scale
    assert c["dissipated"] == 0.0 and c["boundary_work"] == 0.0


def settled_packing(n=120, r=0.002, threads=None, mu=0.5, seed=2, fill_height=13.0, mu_r=0.1, beta_s=0.0):
    """A small packing in a box, poured from random positions (local
    damping on while settling; not yet settled)."""
    L = 2 * r * 6
    lo = np.zeros(3)
    hi = np.array([L, L, 2 * r * 12])
    radii = r * (1 + 0.1 * np.random.default_rng(seed).uniform(-1, 1, n))
    # loose (solid fraction ~0.35) so that the pour is short
    pts = random_nonoverlapping(lo, (L, L, fill_height * r), radii, seed=seed)
    sim = Simulation(lo - r, hi + r, gravity=(0, 0, -9.81), local_damping=0.7, threads=threads)
    m = sim.add_material("sand", 2650.0)
    w = sim.add_material("steel", 7800.0)
    # rolling resistance stops the spheres that would otherwise roll for ever
    # on the floor or in shallow pockets (zero unbalanced force while rolling)
    sim.set_contact(m, m, kn=2e5, ks=1.5e5, mu=mu, beta_n=0.3, beta_s=beta_s, mu_r=mu_r)
    sim.set_contact(m, w, kn=2e5, ks=1.5e5, mu=mu, beta_n=0.3, beta_s=beta_s, mu_r=mu_r)
    sim.add_spheres(pts, radii, m)
    _box_walls(sim, lo, hi, w, top=False)
    return sim, m, w, L


def test_switching_local_damping_off_leaves_no_force_behind():
    """Local damping acts through its own force arrays.  A sphere and a
    clump pressed into a frictional floor with damping on, then released
    with it off: in free flight they fall at exactly g and spin at a
    constant rate.  Before the damping force was cleared when switched
    off, the damped step's last force went on pushing them for good (a
    sand grain of a loaded bed reached 280 m/s)."""
    from dem_core import clump_template

    r = 0.003
    sim = Simulation((-0.05, -0.05, -0.01), (0.05, 0.05, 0.2), gravity=(0, 0, -9.81), local_damping=0.7)
    m = sim.add_material("grain", 2650.0)
    w = sim.add_material("floor", 2650.0)
    sim.set_contact(m, m, kn=1e5)
    sim.set_contact(m, w, kn=1e5, ks=1e5, mu=0.5, beta_n=0.05)
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), w))
    # each falls onto the floor with a sideways slide, so at contact it has
    # force, torque and velocity in every direction
    sim.add_spheres([[-0.02, 0.0, r + 1e-3]], r, m, velocities=[[0.3, -0.2, -0.6]])
    tmpl = clump_template([[-r, 0, 0], [r, 0, 0]], [r, r])
    sim.add_clumps(tmpl, [[0.02, 0.0, r + 1e-3]], material=m, velocities=[[-0.3, 0.2, -0.6]])
    dt = 0.1 * sim.critical_timestep()

    def touching():
        i = sim.contacts(include_walls=True)["i"]
        return {int(k == 0) for k in i}        # 1: the sphere, 0: a clump member

    while touching() != {0, 1} and sim.time < 0.01:
        sim.run(steps=10, dt=dt)
    assert touching() == {0, 1}
    sim.run(steps=20, dt=dt)                   # well into the contacts, damped
    sim.local_damping = 0.0
    for _ in range(2000):                      # until both have left the floor
        sim.run(steps=10, dt=dt)
        if len(sim.contacts(include_walls=True)["i"]) == 0:
            break
    assert len(sim.contacts(include_walls=True)["i"]) == 0, "they never took off"
    v0, w0 = sim.velocities[0].copy(), sim.angular_velocities[0].copy()
    cv0, cL0 = sim.clump_velocities[0].copy(), sim.clump_angular_momenta[0].copy()
    n = 50
    sim.run(steps=n, dt=dt)
    g = np.array([0.0, 0.0, -9.81])
    assert sim.velocities[0] - v0 == pytest.approx(g * n * dt, abs=1e-9)
    assert sim.angular_velocities[0] == pytest.approx(w0, abs=1e-9)
    assert sim.clump_velocities[0] - cv0 == pytest.approx(g * n * dt, abs=1e-9)
    # a free rigid body keeps its lab-frame angular momentum
    assert np.linalg.norm(cL0) > 0 and np.linalg.norm(w0) > 0
    assert sim.clump_angular_momenta[0] == pytest.approx(cL0, rel=1e-9, abs=1e-15)
