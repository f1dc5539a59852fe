"""Contact law verification: impacts against closed-form answers of the
linear spring-dashpot-slider (paper Eqs. 8-12) and Chung & Ooi style
oblique impacts."""
import math

import numpy as np
import pytest

from dem_core import (ContactLaw, DemInputError, PlaneWall, Simulation, damping_from_restitution,
                      restitution_from_damping, stiffness_from_modulus)

RHO = 2500.0
R = 0.005
KN = 1.0e5


def _mass(r=R):
    return RHO * 4.0 / 3.0 * math.pi * r ** 3


def _pair_sim(beta, mu=0.3, ks=KN):
    sim = Simulation((-0.05, -0.05, -0.05), (0.05, 0.05, 0.05), gravity=(0, 0, 0))
    m = sim.add_material("glass", RHO)
    sim.set_contact(m, m, kn=KN, ks=ks, mu=mu, beta_n=beta, beta_s=0.0)
    return sim, m


def _contact_time_and_run(sim, dt, max_steps=5000):
    """Step one at a time until the contact has started and ended; returns
    the contact duration (s)."""
    t_on = t_off = None
    for _ in range(max_steps):
        sim.run(steps=1, dt=dt)
        n = len(sim.contacts(include_walls=True)["i"])
        if n and t_on is None:
            t_on = sim.time - 0.5 * dt
        if t_on is not None and n == 0:
            t_off = sim.time - 0.5 * dt
            break
    assert t_on is not None and t_off is not None
    return t_off - t_on


@pytest.mark.parametrize("beta", [0.0, 0.1, 0.3])
def test_normal_impact_two_spheres_restitution_and_duration(beta):
    sim, m = _pair_sim(beta)
    v0 = 0.5
    sim.add_spheres([[-R - 1e-4, 0, 0], [R + 1e-4, 0, 0]], R, m,
                    velocities=[[v0, 0, 0], [-v0, 0, 0]])
    mc = _mass() / 2
    wn = math.sqrt(KN / mc)
    tc_theory = math.pi / (wn * math.sqrt(1 - beta ** 2))
    dt = tc_theory / 400
    tc = _contact_time_and_run(sim, dt)
    e = (sim.velocities[1, 0] - sim.velocities[0, 0]) / (2 * v0)
    assert e == pytest.approx(restitution_from_damping(beta), rel=1e-2)
    assert tc == pytest.approx(tc_theory, rel=5e-3)
    # momentum of the pair conserved to round-off
    p = _mass() * sim.velocities.sum(axis=0)
    assert np.all(np.abs(p) < 1e-14)


@pytest.mark.parametrize("beta", [0.05, 0.4])
def test_normal_impact_sphere_on_wall(beta):
    sim, m = _pair_sim(beta)
    w = sim.add_material("steel", 7800.0)
    sim.set_contact(m, w, kn=KN, ks=KN, mu=0.3, beta_n=beta)
    sim.add_spheres([[0, 0, R + 1e-4]], R, m, velocities=[[0, 0, -1.0]])
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), w))
    wn = math.sqrt(KN / _mass())
    tc_theory = math.pi / (wn * math.sqrt(1 - beta ** 2))
    tc = _contact_time_and_run(sim, tc_theory / 400)
    # the dashpot sees half-step velocities: first-order error in dt
    assert sim.velocities[0, 2] / 1.0 == pytest.approx(restitution_from_damping(beta), rel=1e-2)
    assert tc == pytest.approx(tc_theory, rel=5e-3)


KN_OBLIQUE = 1.0e7   # stiff: overlaps stay ~0.1 % of R, close to the rigid theory


def _oblique(theta_deg, mu, ks, speed=1.0, kn=KN_OBLIQUE):
    sim = Simulation((-0.2, -0.2, -0.05), (0.2, 0.2, 0.05), gravity=(0, 0, 0))
    m = sim.add_material("glass", RHO)
    w = sim.add_material("wall", 7800.0)
    sim.set_contact(m, m, kn=kn, ks=ks, mu=mu)
    sim.set_contact(m, w, kn=kn, ks=ks, mu=mu)
    th = math.radians(theta_deg)
    vt, vn = speed * math.sin(th), speed * math.cos(th)
    sim.add_spheres([[0, 0, R + 1e-5]], R, m, velocities=[[vt, 0, -vn]])
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), w))
    tc = math.pi * math.sqrt(_mass() / kn)
    _contact_time_and_run(sim, tc / 500)
    return sim, vt, vn


@pytest.mark.parametrize("theta", [50.0, 75.0])
def test_oblique_impact_sliding_regime(theta):
    """Gross sliding (tan(theta) > 7/2 mu (1 + e)): tangential impulse =
    mu x normal impulse; rigid-body rebound velocity and spin follow."""
    mu = 0.1
    sim, vt, vn = _oblique(theta, mu, ks=KN_OBLIQUE)
    assert math.tan(math.radians(theta)) > 3.5 * mu * 2
    v, w = sim.velocities[0], sim.angular_velocities[0]
    assert v[2] == pytest.approx(vn, rel=2e-3)          # e = 1 (no dashpot)
    jn = 2 * vn                                          # per unit mass
    assert v[0] == pytest.approx(vt - mu * jn, rel=2e-3)
    # spin about y: I dw = arm J_t, the lever arm R - delta averaged over the
    # half-sine force pulse being R - pi/4 delta_max (linear spring)
    dmax = vn / math.sqrt(KN_OBLIQUE / _mass())
    arm = R - math.pi / 4 * dmax
    assert w[1] == pytest.approx(2.5 * mu * jn * arm / R ** 2, rel=2e-3)
    rebound = math.degrees(math.atan2(v[0], v[2]))
    assert rebound == pytest.approx(math.degrees(math.atan2(vt - mu * jn, vn)), abs=0.1)


def test_oblique_impact_sticking_regime():
    """Sticking throughout: with ks/kn = 2/7 the tangential oscillation of a
    sphere (effective mass 2m/7) has the normal frequency, the ratio
    F_s/F_n stays (2/7) tan(theta) <= mu, and the contact-point tangential
    velocity is exactly reversed: v_t' = 3/7 v_t, w' R = 10/7 v_t."""
    mu = 0.5
    theta = 45.0                       # (2/7) tan = 0.286 < mu
    sim, vt, vn = _oblique(theta, mu, ks=KN_OBLIQUE * 2.0 / 7.0)
    v, w = sim.velocities[0], sim.angular_velocities[0]
    assert v[0] == pytest.approx(3.0 / 7.0 * vt, rel=5e-3)
    assert w[1] * R == pytest.approx(10.0 / 7.0 * vt, rel=5e-3)
    assert v[2] == pytest.approx(vn, rel=2e-3)


def test_paper_stiffness_from_modulus():
    """Eqs. 13-14 with the paper's sand values give kn ~ 2.0e5, ks ~ 1.5e5 N/m."""
    kn, ks = stiffness_from_modulus(1e8, 1.25e-3, 1.25e-3, 4.0 / 3.0)
    assert kn == pytest.approx(math.pi * 1.25e-3 * 1e8 / 2)
    assert round(kn, -4) == 2.0e5 and round(ks, -4) == 1.5e5
    # and the simulation uses the same law when given a modulus
    sim = Simulation((-1, -1, -1), (1, 1, 1), gravity=(0, 0, 0))
    m = sim.add_material("sand", 2650.0)
    sim.set_contact(m, m, modulus=1e8, stiffness_ratio=4.0 / 3.0, mu=0.65)
    r = 1.25e-3
    sim.add_spheres([[0, 0, 0]], r, m)
    mass = 2650 * 4 / 3 * math.pi * r ** 3
    expect = min(math.sqrt(mass / (math.pi * r * 1e8)),             # wall-type law R_B = 0
                 math.sqrt(0.4 * mass / (math.pi * r * 1e8 / (4 / 3))))
    assert sim.critical_timestep() == pytest.approx(expect, rel=1e-12)


def test_damping_restitution_inverse():
    for e in (0.2, 0.5, 0.9, 1.0):
        assert restitution_from_damping(damping_from_restitution(e)) == pytest.approx(e)


def test_bad_contact_input():
    with pytest.raises(DemInputError):
        ContactLaw(kn=-1.0)
    with pytest.raises(DemInputError):
        ContactLaw(kn=1e5, beta_n=1.2)
    with pytest.raises(DemInputError):
        ContactLaw(kn=1e5, modulus=1e8)
    sim = Simulation((0, 0, 0), (1, 1, 1))
    a = sim.add_material("a", 1000.0)
    b = sim.add_material("b", 1000.0)
    sim.set_contact(a, a, kn=1e5)
    sim.add_spheres([[0.5, 0.5, 0.5]], 0.01, b)
    with pytest.raises(DemInputError, match="no contact law"):
        sim.run(steps=1, dt=1e-6)
    with pytest.raises(DemInputError):
        sim.add_spheres([[0.5, 0.5, 0.5]], -0.01, a)
    with pytest.raises(DemInputError):
        sim.add_material("c", -5.0)
    with pytest.raises(DemInputError):
        sim.run(time=1.0, steps=3)
