"""Boundary geometry, the sleeper drives, rolling resistance and fixes."""
import math

import numpy as np
import pytest

from dem_core import (BoxSleeper, ConeWall, CylinderWall, DemInputError, DiscWall, PlaneWall,
                      RectWall, Simulation)
from dem_core.geometry import closest_point


def _cp(wall, x):
    return closest_point(wall.code, wall.params(), *np.asarray(x, float))


def test_closest_points_of_each_shape():
    m = None   # geometry only needs params(), not a material
    d, *n_cp = _cp(PlaneWall((0, 0, 1), (0, 0, 2), m), (3, 4, 1.5))
    assert d == pytest.approx(0.5) and np.allclose(n_cp[:3], (0, 0, 1))
    rect = RectWall((0, 0, 0), (0, 0, 1), (1, 0, 0), 1.0, 2.0, m)
    d, n0, n1, n2, c0, c1, c2 = _cp(rect, (3.0, 0.5, 4.0))   # beyond the edge x = 1
    assert d == pytest.approx(math.hypot(2.0, 4.0)) and (c0, c1, c2) == pytest.approx((1, 0.5, 0))
    disc = DiscWall((0, 0, 0), (0, 0, 1), 1.0, m)
    d, *_ = _cp(disc, (0.5, 0, -0.2))
    assert d == pytest.approx(0.2)
    cyl = CylinderWall((0, 0, 0), (0, 0, 1), 1.0, 0.0, 2.0, m)
    d, n0, n1, n2, *_ = _cp(cyl, (0.7, 0, 1.0))          # inside: normal points inwards
    assert d == pytest.approx(0.3) and (n0, n1, n2) == pytest.approx((-1, 0, 0))
    # funnel: radius 0 at h=0 to 1 at h=1 (45 degrees); point on the axis at h=1
    cone = ConeWall((0, 0, 0), (0, 0, 1), 0.0, 0.0, 1.0, 1.0, m)
    d, *_ = _cp(cone, (0, 0, 1.0))
    assert d == pytest.approx(math.sqrt(0.5))
    d, *_ = _cp(cone, (0.5, 0, 0.5 + 0.1 * math.sqrt(2)))
    assert d == pytest.approx(0.1)
    box = BoxSleeper((0, 0, 0), (1, 1, 1), m, velocity=(0, 0, 0))
    d, n0, n1, n2, *_ = _cp(box, (0, 0, 1.5))
    assert d == pytest.approx(0.5) and n2 == pytest.approx(1)
    d, n0, n1, n2, *_ = _cp(box, (0.9, 0, 0))           # inside: out through x = 1
    assert d == pytest.approx(-0.1) and n0 == 1


def test_bad_walls():
    sim = Simulation((0, 0, 0), (1, 1, 1))
    w = sim.add_material("w", 1000.0)
    with pytest.raises(DemInputError):
        sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 0), w))
    with pytest.raises(DemInputError):
        sim.add_wall(CylinderWall((0, 0, 0), (0, 0, 1), 1.0, 2.0, 1.0, w))
    with pytest.raises(DemInputError):
        BoxSleeper((0, 0, 0), (1, 1, 1), w)
    with pytest.raises(DemInputError):
        BoxSleeper((0, 0, 0), (1, 1, 1), w, force=[[0, 1], [0, 2]], mass=1.0)


def _one_sphere(r=0.002, **kw):
    sim = Simulation((-0.2, -0.05, -0.05), (0.2, 0.05, 0.05), **kw)
    m = sim.add_material("s", 2650.0)
    w = sim.add_material("w", 7800.0)
    return sim, m, w, r


def test_rolling_resistance_deceleration():
    """A sphere rolling on a plane against a full rolling moment
    mu_r R F_n decelerates at 5/7 mu_r g."""
    sim, m, w, r = _one_sphere(gravity=(0, 0, -9.81))
    sim.set_contact(m, w, kn=2e5, ks=1.5e5, mu=0.5, mu_r=0.1)
    sim.set_contact(m, m, kn=2e5)
    mass = 2650 * 4 / 3 * math.pi * r ** 3
    sim.add_spheres([[0, 0, r - mass * 9.81 / 2e5]], r, m, velocities=[[0.05, 0, 0]],
                    angular_velocities=[[0, 0.05 / r, 0]])
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), w))
    sim.run(steps=2000, dt=2e-6)
    v1 = sim.velocities[0, 0]
    sim.run(steps=5000, dt=2e-6)
    v2 = sim.velocities[0, 0]
    assert (v1 - v2) / 0.01 == pytest.approx(5 / 7 * 0.1 * 9.81, rel=1e-3)


def test_velocity_driven_sleeper_and_fixes():
    sim, m, w, r = _one_sphere(gravity=(0, 0, -9.81))
    sim.set_contact(m, w, kn=2e5, mu=0.5, beta_n=0.5)
    sim.set_contact(m, m, kn=2e5)
    sim.add_spheres([[0, 0, r]], r, m)
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), w))
    sl = sim.add_sleeper(BoxSleeper((0, 0, 2 * r + 0.011), (0.01, 0.01, 0.01), w,
                                    velocity=lambda t: (0.0, 0.0, -0.01)))
    seen = []
    sim.add_fix(lambda s: seen.append(s.step_count), every=250)
    sim.run(steps=1000, dt=1e-5)
    assert seen == [250, 500, 750, 1000]
    assert sl.displacement[2] == pytest.approx(-0.01 * 1000 * 1e-5, rel=1e-12)
    assert sl.velocity_now[2] == pytest.approx(-0.01)


def test_force_driven_sleeper_static_equilibrium():
    """Sleeper pressed onto one sphere on the floor: at rest the contact
    force equals the applied load plus the sleeper weight, and the sphere's
    overlaps match kn."""
    sim, m, w, r = _one_sphere(gravity=(0, 0, -9.81), local_damping=0.7)
    kn = 2e5
    sim.set_contact(m, w, kn=kn, mu=0.5, beta_n=0.5)
    sim.set_contact(m, m, kn=kn)
    sim.add_spheres([[0, 0, r]], r, m)
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), w))
    F, M = 3.0, 0.001   # light: the contact dashpots (m_c = sphere mass) damp it
    sl = sim.add_sleeper(BoxSleeper((0, 0, 2 * r + 0.01), (0.01, 0.01, 0.01), w, mass=M,
                                    force=lambda t: -F * np.ones_like(t)))
    sim.run(time=0.05, dt=2e-6)
    assert sl.contact_force[2] == pytest.approx(F + M * 9.81, rel=1e-3)
    mass = sim.masses[0]
    # sleeper bottom = sphere top; sphere bottom overlap carries F + M g + m g
    bottom = sl.position[2] - 0.01
    assert 2 * r - bottom == pytest.approx((2 * (F + M * 9.81) + mass * 9.81) / kn, rel=1e-3)
