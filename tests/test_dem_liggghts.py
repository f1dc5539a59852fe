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
    lig.write_deck(bed, tmp_path / "load", time_s=load_s, dt=dt, sample_steps=20, chunk_steps=20,
                   contact_steps=200)
    x0, v0 = bed.positions.copy(), bed.velocities.copy()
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
    _check_contact_dumps(lig.read_run(tmp_path / "load"), x0, v0, radii, plate)


def _check_contact_dumps(run, x0, v0, radii, plate):
    """The dumped contacts on dem_core's conventions: the first frame is the exported
    state, so its pairs and overlaps are the geometry's, its normal forces the linear
    law's, its energies the bed's; over the loading the sleeper's work less the change of
    what the bed stores (the dissipated part) never falls."""
    frames, meta = run["frames"], run["meta"]
    assert len(frames) >= 10 and all("contacts" in f for f in frames)
    f0 = frames[0]
    c = f0["contacts"]
    pairs = c["j"] >= 0
    i, j = c["i"][pairs], c["j"][pairs]
    d = np.linalg.norm(x0[i] - x0[j], axis=1)
    np.testing.assert_allclose(c["overlap"][pairs], radii[i] + radii[j] - d, rtol=1e-5, atol=1e-12)
    # every overlapping pair of the exported state is in the dump, once
    gap = radii[:, None] + radii[None, :] - np.linalg.norm(x0[:, None] - x0[None, :], axis=2)
    np.fill_diagonal(gap, -1.0)
    want = {(a, b) for a, b in zip(*np.nonzero(np.triu(gap > 0)))}
    assert {(min(a, b), max(a, b)) for a, b in zip(i, j)} == want
    # the normal force acts on i, away from j: k_n delta plus a dashpot small in a settled bed
    n = (x0[i] - x0[j]) / d[:, None]
    fn = np.sum(c["normal_force"][pairs] * n, axis=1)
    assert np.median(np.abs(fn - KN * c["overlap"][pairs]) / (KN * c["overlap"][pairs])) < 0.05
    e0 = lig.frame_energies(f0, meta)
    assert e0["strain"] == pytest.approx(0.5 * KN * np.sum(c["overlap"][pairs] ** 2)
                                         + 0.5 * 2 * KN * np.sum(c["overlap"][~pairs] ** 2), rel=1e-9)
    m = 2650.0 * 4.0 / 3.0 * np.pi * radii ** 3
    assert e0["kinetic"] == pytest.approx(0.5 * np.sum(m * np.sum(v0 ** 2, axis=1)), rel=1e-6)
    assert e0["gravitational"] == pytest.approx(9.81 * np.sum(m * x0[:, 2]), rel=1e-9)
    # the plate's contacts are the sleeper boundary's, on the plate's underside
    b = meta["sleeper"]["boundary"]
    late = frames[len(frames) // 2]["contacts"]
    on = late["j"] == -1 - b
    assert on.any() and np.all(late["normal_force"][on][:, 2] < 0)
    bottom = frames[len(frames) // 2]["sleeper_centre_m"][2] - plate.half_extents[2]
    np.testing.assert_allclose(late["point"][on][:, 2], bottom, atol=1e-9)
    # energy: W from the sleeper log against the stored terms of the frames
    s = run["sleeper"]
    power = -s["contact_force_N"] * s["vz_m_s"]
    work = np.r_[0.0, np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(s["time_s"]))]
    stored = np.array([[e["strain"], e["kinetic"], e["gravitational"]]
                       for e in (lig.frame_energies(f, meta) for f in frames)]).sum(axis=1)
    w_frames = np.interp([f["time_s"] for f in frames], s["time_s"], work)
    dissipated = w_frames - (stored - stored[0])
    print(f"sleeper work {w_frames[-1]:.3e} J, dissipated {dissipated[-1]:.3e} J")
    assert w_frames[-1] > 0
    # dashpots and friction only take energy: the dissipated part never falls
    assert np.all(np.diff(dissipated) > -0.02 * np.max(np.abs(w_frames)))
    assert dissipated[-1] > 0
