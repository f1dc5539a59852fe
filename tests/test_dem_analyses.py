"""Section 4.3 analyses on packings, force lists and load histories with known answers."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from loadshare.dem import analyses as an
from loadshare.dem.load_stages import detect_stages, energy_at_points, energy_per_stage
from loadshare.errors import InputError


def _touching_pairs(pos, diameter, tol=1e-9):
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(np.abs(d - diameter) < tol, 1))
    return i, j


def _interior(pos, margin):
    lo, hi = pos.min(axis=0) + margin, pos.max(axis=0) - margin
    return np.all((pos >= lo) & (pos <= hi), axis=1)


def test_simple_cubic_lattice_has_six_neighbours():
    a = 0.01
    pos = a * np.array(list(itertools.product(range(5), repeat=3)), dtype=float)
    i, j = _touching_pairs(pos, a)
    z = an.coordination_numbers(i, j, len(pos))
    inner = _interior(pos, 0.5 * a)
    assert np.all(z[inner] == 6)
    assert z.min() == 3                     # a corner of the cube


def test_fcc_lattice_has_twelve_neighbours():
    a = 0.02                                # cubic cell, spheres touch at a / sqrt(2)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    cells = np.array(list(itertools.product(range(4), repeat=3)), dtype=float)
    pos = a * (cells[:, None, :] + basis[None, :, :]).reshape(-1, 3)
    i, j = _touching_pairs(pos, a / np.sqrt(2))
    z = an.coordination_numbers(i, j, len(pos))
    inner = _interior(pos, 0.75 * a)
    assert inner.sum() > 20 and np.all(z[inner] == 12)
    s = an.coordination_stats(z[inner])
    assert s["mean"] == 12 and s["variance"] == 0 and s["max"] == 12


def test_known_pair_list_with_clumps_and_walls():
    # spheres 0,1 are clump 0; 2,3 clump 1; 4 and 5 free spheres
    body = np.array([0, 0, 1, 1, -1, -1])
    i = np.array([0, 1, 0, 2, 4, 4, 0, 5])
    j = np.array([2, 3, 1, 4, 5, -1, -2, -1])
    # clump 0 touches clump 1 twice (0-2, 1-3); 0-1 lies inside clump 0
    z = an.coordination_numbers(i, j, 6, body)
    assert z.tolist() == [1, 2, 2, 1]        # clump0, clump1, sphere4, sphere5
    z = an.coordination_numbers(i, j, 6, body, distinct=False)
    assert z.tolist() == [2, 3, 2, 1]
    z = an.coordination_numbers(i, j, 6, body, include_boundaries=True)
    assert z.tolist() == [2, 2, 3, 2]
    s = an.coordination_stats([1, 2, 2, 1])
    assert s["mean"] == 1.5 and s["variance"] == 0.25 and s["count"].tolist() == [0, 2, 2]


def test_coordination_rejects_bad_index():
    with pytest.raises(InputError):
        an.coordination_numbers([0, 5], [1, 2], 3)


def test_pdf_integrates_to_one_and_matches_an_exponential():
    rng = np.random.default_rng(4)
    f0 = 120.0                               # N, mean force
    f = rng.exponential(f0, 200_000)
    pdf = an.force_pdf(f, bins=40, upper=6 * f0)
    width = np.diff(pdf["edges"])
    inside = np.mean(f <= 6 * f0)
    assert np.sum(pdf["density"] * width) == pytest.approx(1.0, abs=1e-12)
    # the histogram's own normalisation is over the range; the exponential
    # density there is exp(-f/f0)/f0 / P(f <= 6 f0)
    e = pdf["edges"]
    exact = (np.exp(-e[:-1] / f0) - np.exp(-e[1:] / f0)) / width / inside
    top = exact > exact[0] * 0.05
    assert np.allclose(pdf["density"][top], exact[top], rtol=0.05)
    assert pdf["mean"] == pytest.approx(f0, rel=0.01)


def test_force_components_and_max_under_sleeper():
    fn = np.array([[0, 0, 100.0], [0, 0, 300.0], [0, 0, 900.0]])
    fs = np.array([[30.0, 40, 0], [0, 0, 0], [0, 0, 0]])
    n, s = an.force_components(fn, fs)
    assert n.tolist() == [100, 300, 900] and s.tolist() == [50, 0, 0]
    point = np.array([[0.1, 0.1, 0.2], [0.1, 0.12, 0.05], [0.9, 0.1, 0.2]])   # last outside
    m = an.max_contact_force_under(point, fn, fs, centre=(0.1, 0.1, 0.4),
                                   half_extents=(0.1, 0.1, 0.1))
    assert m["max_force_N"] == pytest.approx(300.0) and m["n_contacts"] == 2 and m["index"] == 1
    m = an.max_contact_force_under(point, fn, fs, (0.1, 0.1, 0.4), (0.1, 0.1, 0.1), depth=0.2)
    assert m["index"] == 0 and m["max_force_N"] == pytest.approx(np.hypot(100, 50))


def test_section_geometry():
    c = an.section_centres(6, 0.2, 1.0)
    assert np.allclose(c, [0.5, 0.7, 0.9, 1.1, 1.3, 1.5])
    assert np.allclose(an.section_centres(3, 0.175, 0.0), [-0.175, 0.0, 0.175])
    y = np.array([0.5, 0.534, 0.536, 0.6, 0.66, 1.5])
    pts = np.stack([np.zeros_like(y), y, np.zeros_like(y)], axis=1)
    m = an.section_masks(pts, "y", c, 0.07)
    assert m[0].tolist() == [True, True, False, False, False, False]
    assert m[1].tolist() == [False] * 6
    assert m[5].tolist() == [False] * 5 + [True]
    # one particle down and outward at 45 degrees, one straight down
    ref = np.array([[0.2, 0.5, 0.1], [0.3, 0.51, 0.1]])
    disp = np.array([[1e-3, 0, -1e-3], [0, 0, -2e-3]])
    s = an.section_displacements(ref, disp, "y", [0.5], 0.07)[0]
    assert s["n"] == 2 and np.allclose(s["angle_deg"], [45.0, 0.0])
    assert s["max_amplitude"] == pytest.approx(2e-3) and np.allclose(s["h"], [0.2, 0.3])


def test_clump_displacement_is_its_centroid():
    body = np.array([0, 0, -1])
    p0 = np.array([[0, 0, 0], [0.02, 0, 0], [1, 1, 1]], dtype=float)
    p1 = p0 + np.array([[0, 0, -1e-3], [0, 0, -3e-3], [1e-3, 0, 0]])
    ref, d = an.particle_displacements(p0, p1, body)
    assert np.allclose(ref, [[0.01, 0, 0], [1, 1, 1]])
    assert np.allclose(d, [[0, 0, -2e-3], [1e-3, 0, 0]])


def _bogie(t, peaks=(0.1, 0.16), height=(60e3, 70e3), w=0.015, base=2e3):
    return base + sum(h * np.exp(-((t - p) / w) ** 2) for p, h in zip(peaks, height))


def test_six_stages_of_a_bogie():
    t = np.linspace(0.0, 0.3, 3001)
    p = _bogie(t)
    st = detect_stages(t, p)
    ta, tb, tc, td, te, tf, tg = st.time
    assert ta == 0.0
    assert tc == pytest.approx(0.1, abs=2e-4) and te == pytest.approx(0.16, abs=2e-4)
    assert td == pytest.approx(0.13, abs=3e-3)
    # B: the load 5 % of the way up to C; F: back down to that level; G: the end
    level = 2e3 + 0.05 * (p[st.index[2]] - 2e3)
    assert p[st.index[1]] <= level < p[st.index[1] + 1]
    assert p[st.index[5]] <= level < p[st.index[5] - 1]
    assert tb == pytest.approx(0.1 - 0.015 * np.sqrt(np.log(60 / 3)), abs=2e-3)
    assert tf == pytest.approx(0.16 + 0.015 * np.sqrt(np.log(70 / 3)), abs=2e-3)
    assert tg == 0.3
    assert np.all(np.diff(st.time) > 0)
    assert len(st.as_dict()["stages"]) == 6


def test_stages_need_two_wheels():
    t = np.linspace(0.0, 0.3, 301)
    with pytest.raises(InputError, match="two"):
        detect_stages(t, _bogie(t, peaks=(0.1,), height=(60e3,)))
    with pytest.raises(InputError):
        detect_stages(t, np.ones_like(t))


def test_energy_per_stage_sums_to_the_total():
    t = np.linspace(0.0, 0.3, 3001)
    st = detect_stages(t, _bogie(t))
    e = {"strain": 3.0 * np.sin(20 * t) ** 2, "friction": 5.0 * t ** 2}
    per = energy_per_stage(t, e, st)
    at = energy_at_points(t, e, st)
    for k in e:
        assert per[k].shape == (6,)
        assert np.sum(per[k]) == pytest.approx(at[k][-1] - at[k][0], abs=1e-12)
    assert np.all(per["friction"] >= 0)


def test_stages_of_a_longer_train_take_the_first_bogie():
    # three wheels on a plateau (influence lines wider than the axle spacing)
    t = np.linspace(0.0, 0.75, 3751)
    p = _bogie(t, peaks=(0.24, 0.39, 0.54), height=(40e3, 43e3, 41e3), w=0.065, base=0.0)
    st = detect_stages(t, p)
    assert st.time[2] == pytest.approx(0.24, abs=0.01) and st.time[4] == pytest.approx(0.39, abs=0.01)
    # F: the trough before the third wheel, which stage 6 then holds
    assert st.time[5] == pytest.approx(0.465, abs=0.01) and st.later_wheels == 1
