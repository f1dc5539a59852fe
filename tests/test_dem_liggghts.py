"""dem_core's scenario as a LIGGGHTS deck: the mapping, the refusals, and
the same small sphere bed settled and loaded in both engines."""
import json
import math

import numpy as np
import pytest

import dem_core as dc
from dem_core import liggghts as lig
from dem_core.packing import random_nonoverlapping, slab_porosity

LO, HI = (0.0, 0.0, 0.0), (0.06, 0.06, 0.16)
KN, KS, BETA = 2e5, 1.5e5, 0.3


def _bed(positions, radii, *, local_damping=0.0):
    sim = dc.Simulation(LO, HI, gravity=(0.0, 0.0, -9.81), seed=1, local_damping=local_damping)
    grain = sim.add_material("grain", 2650.0)
    steel = sim.add_material("steel", 7800.0)
    sim.set_contact(grain, grain, kn=KN, ks=KS, mu=0.5, beta_n=BETA, beta_s=0.2)
    sim.set_contact(grain, steel, kn=2 * KN, ks=2 * KS, mu=0.3, beta_n=BETA, beta_s=0.2)
    for axis in range(3):
        for val, sign in ((LO[axis], 1.0), (HI[axis], -1.0)):
            p, n = np.zeros(3), np.zeros(3)
            p[axis], n[axis] = val, sign
            sim.add_wall(dc.PlaneWall(p, n, material=steel))
    sim.add_spheres(positions, radii, material=grain)
    return sim, grain, steel


def _loose(n=300, seed=3):
    rng = np.random.default_rng(seed)
    radii = np.where(rng.random(n) < 0.5, 0.004, 0.0048)
    return random_nonoverlapping(LO, HI, radii, seed=seed), radii


def test_deck_maps_laws_per_type_pair(tmp_path):
    pos, radii = _loose(40)
    sim, grain, steel = _bed(pos, radii)
    lig.write_deck(sim, tmp_path, time_s=1e-3, dt=1e-5)
    meta = json.loads((tmp_path / lig.META).read_text())
    assert [t["radius_m"] for t in meta["types"]] == [0.004, 0.0048]
    deck = (tmp_path / lig.DECK).read_text()
    data = (tmp_path / lig.DATA).read_text()
    assert "40 atoms" in data and "3 atom types" in data
    # gamma_n = 2 beta sqrt(kn / m_c) for two small grains (m_c = m / 2)
    m = 2650.0 * 4.0 / 3.0 * math.pi * 0.004 ** 3
    line = next(s for s in deck.splitlines() if " gamman " in s)
    g11 = float(line.split()[7])
    assert g11 == pytest.approx(2 * BETA * math.sqrt(KN / (m / 2)), rel=1e-12)
    # against the steel wall (type 3) m_c is the grain's mass, kn the wall law's
    kn_line = next(s for s in deck.splitlines() if " kn " in s).split()[7:]
    assert float(kn_line[2]) == pytest.approx(2 * KN)
    assert deck.count("wall/gran") == 6 and "zplane 0" in deck


def test_deck_refuses_what_it_cannot_map(tmp_path):
    pos, radii = _loose(20)
    sim, grain, steel = _bed(pos, radii, local_damping=0.7)
    with pytest.raises(dc.DemInputError, match="local damping"):
        lig.write_deck(sim, tmp_path, time_s=1e-3)
    sim, grain, steel = _bed(pos, radii)
    sim.add_wall(dc.PlaneWall((0, 0, 0.1), (0.0, 0.6, 0.8), material=steel))
    with pytest.raises(dc.DemInputError, match="not axis-aligned"):
        lig.write_deck(sim, tmp_path, time_s=1e-3)
    sim, grain, steel = _bed(pos, radii)
    sim.set_contact(grain, grain, model="hertz_mindlin", effective_modulus=1e9,
                    effective_shear_modulus=4e8)
    with pytest.raises(dc.DemInputError, match="'hertz' between 'grain' and 'grain'"):
        lig.write_deck(sim, tmp_path, time_s=1e-3)
    with pytest.raises(dc.DemInputError, match="deck.json"):
        lig.read_run(tmp_path / "nothing")


def test_slab_porosity_of_a_simple_cubic_lattice():
    r = 0.005
    pos = dc.packing.cubic_lattice((0, 0, 0), (0.1, 0.1, 0.1), r)
    # a whole number of lattice layers: the simple cubic porosity 1 - pi/6
    phi = slab_porosity(pos, np.full(len(pos), r), (0, 0, 0), (0.1, 0.1, 0.1), 0.02, 0.08)
    assert phi == pytest.approx(1 - math.pi / 6, abs=1e-12)


needs_liggghts = pytest.mark.skipif(lig.find_liggghts() is None,
                                    reason="LIGGGHTS (Debian package liggghts) not installed")


@needs_liggghts
@pytest.mark.slow
def test_same_bed_in_both_engines(tmp_path):
    pos, radii = _loose()
    settle_s = 0.45
    # settling: the same loose state, the same laws, dynamics only (no local damping)
    ours, grain, steel = _bed(pos, radii)
    dt = 0.3 * ours.critical_timestep()
    lig.write_deck(ours, tmp_path / "settle", time_s=settle_s, dt=dt)
    ours.run(time=settle_s, dt=dt)
    lig.run_deck(tmp_path / "settle")
    theirs = lig.read_run(tmp_path / "settle")["frames"][-1]
    assert theirs["positions"].shape == (len(radii), 3)

    def phi(x):
        top = np.sort(x[:, 2])[-10:].mean()
        return slab_porosity(x, radii, LO, HI, 0.01, top - 0.01)

    phi_ours, phi_theirs = phi(ours.positions), phi(theirs["positions"])
    print(f"settled porosity: dem_core {phi_ours:.4f}, LIGGGHTS {phi_theirs:.4f}")
    assert 0.3 < phi_ours < 0.5
    assert abs(phi_ours - phi_theirs) < 0.01

    # loading: dem_core's settled bed under a force-driven plate, in both engines
    x = ours.positions
    bed, grain, steel = _bed(x, radii)
    top = float(np.max(x[:, 2] + radii))
    hz = 0.004
    plate = bed.add_sleeper(dc.BoxSleeper((0.03, 0.03, top + hz + 1e-5), (0.0299, 0.0299, hz), steel,
                                          mass=0.05, force=[[0.0, 0.0], [0.02, -20.0], [0.04, -20.0],
                                                            [0.06, -5.0]]))
    load_s = 0.06
    lig.write_deck(bed, tmp_path / "load", time_s=load_s, dt=dt, sample_steps=20, chunk_steps=20)
    z0 = plate.center[2]
    rec = [(bed.time, 0.0)]
    bed.add_fix(lambda s: rec.append((s.time, plate.position[2] - z0)), every=20)
    bed.run(time=load_s, dt=dt)
    lig.run_deck(tmp_path / "load")
    s = lig.read_run(tmp_path / "load")["sleeper"]
    rec = np.array(rec)
    d_ours = np.interp(s["time_s"], rec[:, 0], rec[:, 1])
    peak = np.max(np.abs(d_ours))
    err = np.max(np.abs(s["displacement_m"] - d_ours)) / peak
    print(f"plate displacement: peak {1e3 * peak:.3f} mm, largest difference {100 * err:.2f} % of it")
    assert peak > 1e-5
    assert err < 0.05
