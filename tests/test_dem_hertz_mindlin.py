"""Hertz-Mindlin (no slip): kernels against Hertz's and Mindlin's formulas,
impacts against Hertz's solution (duration, overlap, force law), Tsuji-type
damping against its restitution, and the mixing of Hertz laws."""
import math

import numpy as np
import pytest

from dem_core import DemInputError, PlaneWall, Simulation
from dem_core.contact import _contact
from dem_core.energy import _contact_energy
from dem_core.laws import HIST_SHEAR, NHIST
from dem_core.laws.hertz_mindlin import HertzMindlinLaw, effective_moduli
from dem_core.materials import restitution_from_damping

from test_dem_contacts import _contact_time_and_run

RHO = 2500.0
R = 0.005
E_STAR = 1e9
G_STAR = 0.4e9
# exact Hertz constant: t_c = 2 (delta_max / v) int_0^1 dx / sqrt(1 - x^(5/2))
HERTZ_TC = 2 * 0.4 * math.gamma(0.4) * math.sqrt(math.pi) / math.gamma(0.9)


def _mass(r=R):
    return RHO * 4.0 / 3.0 * math.pi * r ** 3


def _two_materials():
    sim = Simulation((-1, -1, -1), (1, 1, 1), gravity=(0, 0, 0))
    return sim, sim.add_material("a", 2500.0), sim.add_material("b", 2700.0)


def test_mixed_hertz_law_equals_hertz_effective_moduli():
    """Like-pair laws from Young's moduli and Poisson ratios mix into exactly
    Hertz's and Mindlin's effective moduli of the unlike pair."""
    sim, a, b = _two_materials()
    sim.set_contact(a, a, model="hertz_mindlin", youngs_modulus=70e9, poisson_ratio=0.22,
                    restitution=0.9, mu=0.3)
    sim.set_contact(b, b, model="hertz_mindlin", youngs_modulus=210e9, poisson_ratio=0.3,
                    restitution=0.6, mu=0.5)
    law = sim.contact_law(a, b)
    e_star, g_star = effective_moduli(70e9, 0.22, 210e9, 0.3)
    assert law["normal"] == {"model": "hertz", "effective_modulus": pytest.approx(e_star, rel=1e-12)}
    assert law["tangential"]["effective_shear_modulus"] == pytest.approx(g_star, rel=1e-12)
    assert law["damping"]["model"] == "tsuji"
    assert restitution_from_damping(law["damping"]["beta_n"]) == pytest.approx(math.sqrt(0.9 * 0.6))


def test_no_default_between_linear_and_hertz():
    sim, a, b = _two_materials()
    sim.set_contact(a, a, kn=1e5)
    sim.set_contact(b, b, model="hertz_mindlin", effective_modulus=1e9, effective_shear_modulus=4e8)
    sim.add_spheres([[0, 0, 0]], 0.01, a)
    sim.add_spheres([[0.2, 0, 0]], 0.01, b)
    with pytest.raises(DemInputError, match="normal sub-models differ"):
        sim.run(steps=1, dt=1e-6)


def test_bad_hertz_mindlin_input():
    with pytest.raises(DemInputError):
        HertzMindlinLaw(effective_modulus=1e9)
    with pytest.raises(DemInputError):
        HertzMindlinLaw(effective_modulus=1e9, effective_shear_modulus=1e9, youngs_modulus=1e9)
    with pytest.raises(DemInputError):
        HertzMindlinLaw(youngs_modulus=1e9, poisson_ratio=0.6)
    with pytest.raises(DemInputError):
        HertzMindlinLaw(effective_modulus=1e9, effective_shear_modulus=1e9, restitution=0.0)


# --- Hertz-Mindlin kernels --------------------------------------------------

def _hm_table(**kw):
    law = HertzMindlinLaw(effective_modulus=E_STAR, effective_shear_modulus=G_STAR, **kw)
    return law.row().reshape(1, 1, -1).copy()


def _one_contact(table, delta, vt=0.0, hist=None, dt=1e-6, reff=R):
    hist = np.zeros((1, NHIST)) if hist is None else hist
    eacc = np.zeros((1, 4))
    out = _contact(table, 0, 0, reff, 0.0, _mass(), delta, 0.0, 0.0, 1.0, vt, 0.0, 0.0,
                   0.0, 0.0, 0.0, reff, hist, 0, dt, eacc, 0)
    return out, hist


def test_hertz_mindlin_kernels():
    """F = 4/3 E* sqrt(R) delta^1.5 and its energy the integral of F; k_t =
    8 G* sqrt(R delta) on a tangential displacement kept as history (so the
    force follows k_t when the overlap changes), its energy k_t xi^2 / 2."""
    table = _hm_table()
    vt, dt = 1e-3, 1e-6
    for d in np.geomspace(1e-7, 1e-4, 7):
        out, hist = _one_contact(table, d, vt=vt, dt=dt)
        kt = 8 * G_STAR * math.sqrt(R * d)
        assert out[6] == pytest.approx(4 / 3 * E_STAR * math.sqrt(R) * d ** 1.5, rel=1e-13)
        assert out[2] == out[6]
        assert out[0] == pytest.approx(-kt * vt * dt, rel=1e-12)
        assert hist[0, HIST_SHEAR] == pytest.approx(-vt * dt, rel=1e-12)
        x = np.linspace(0, d, 2001)
        f = 4 / 3 * E_STAR * math.sqrt(R) * x ** 1.5
        work = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(x))
        assert _contact_energy(table, 0, 0, R, 0.0, R, out[6], hist, 0) == \
            pytest.approx(work + 0.5 * kt * (vt * dt) ** 2, rel=1e-6)
    d1, d2 = 1e-5, 4e-5
    out, hist = _one_contact(table, d1, vt=vt, dt=dt)
    out, hist = _one_contact(table, d2, hist=hist)
    assert out[0] == pytest.approx(-8 * G_STAR * math.sqrt(R * d1) * vt * dt * math.sqrt(d2 / d1),
                                   rel=1e-12)


# --- Hertz-Mindlin impacts --------------------------------------------------

def _hertz_sim(e=1.0, mu=0.3, wall=True, v0=0.5, vt=0.0):
    sim = Simulation((-0.05, -0.05, -0.05), (0.05, 0.05, 0.05), gravity=(0, 0, 0))
    m = sim.add_material("glass", RHO)
    kw = dict(model="hertz_mindlin", effective_modulus=E_STAR, effective_shear_modulus=G_STAR,
              restitution=e, mu=mu)
    sim.set_contact(m, m, **kw)
    if wall:
        w = sim.add_material("steel", 7800.0)
        sim.set_contact(m, w, **kw)
        sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), w))
        sim.add_spheres([[0, 0, R + 1e-6]], R, m, velocities=[[vt, 0, -v0]])
        return sim, _mass(), R, v0
    sim.add_spheres([[0, 0, -R - 1e-6], [0, 0, R + 1e-6]], R, m,
                    velocities=[[0, 0, v0], [0, 0, -v0]])
    return sim, _mass() / 2, R / 2, 2 * v0


def _hertz_tc(m, r, v):
    dmax = (15 * m * v ** 2 / (16 * E_STAR * math.sqrt(r))) ** 0.4
    return HERTZ_TC * dmax / v, dmax


@pytest.mark.parametrize("wall", [True, False])
def test_hertz_elastic_impact_duration_overlap_and_force_law(wall):
    sim, m, r, v = _hertz_sim(wall=wall)
    tc_theory, dmax = _hertz_tc(m, r, v)
    assert tc_theory == pytest.approx(2.87 * (m * m / (r * E_STAR ** 2 * v)) ** 0.2, rel=2e-3)
    dt = tc_theory / 1000
    overlaps, forces, t_on, t_off = [], [], None, None
    for _ in range(1200):
        sim.run(steps=1, dt=dt)
        c = sim.contacts(include_walls=True)
        if len(c["i"]):
            t_on = sim.time - 0.5 * dt if t_on is None else t_on
            overlaps.append(c["overlap"][0])
            forces.append(np.linalg.norm(c["normal_force"][0]))
        elif t_on is not None:
            t_off = sim.time - 0.5 * dt
            break
    assert t_off is not None
    assert t_off - t_on == pytest.approx(tc_theory, rel=3e-3)
    assert max(overlaps) == pytest.approx(dmax, rel=1e-5)
    overlaps, forces = np.array(overlaps), np.array(forces)
    assert np.allclose(forces / overlaps ** 1.5, 4 / 3 * E_STAR * math.sqrt(r), rtol=1e-9)
    vz = sim.velocities[:, 2]
    assert (vz[-1] - (vz[0] if not wall else 0.0)) == pytest.approx(v, rel=1e-5)   # e = 1


@pytest.mark.parametrize("e", [0.3, 0.8])
def test_hertz_damped_impact_restitution_independent_of_speed(e):
    """Tsuji-type damping: the restitution is the input e and does not depend
    on the impact speed; the energy balance closes (Hertz strain energy) to
    the dashpot bookkeeping's first-order error in dt, as for the linear law."""
    measured = []
    for v0 in (0.1, 1.0):
        sim, m, r, v = _hertz_sim(e=e, v0=v0)
        tc, _ = _hertz_tc(m, r, v)
        sim.energy.reset()
        ke0 = sim.kinetic_energy()
        sim.run(steps=int(1e-6 / v0 / (tc / 1000)) + 500, dt=tc / 1000)  # about mid-contact
        c = sim.energy.components()
        assert sim.strain_energy() > 0.01 * ke0
        assert abs(c["residual"]) < 2e-3 * ke0
        _contact_time_and_run(sim, tc / 1000, max_steps=5000)
        measured.append(sim.velocities[0, 2] / v0)
        c = sim.energy.components()
        assert abs(c["residual"]) < 2e-3 * ke0
        assert c["dashpot"] == pytest.approx(ke0 * (1 - measured[-1] ** 2), rel=2e-3)
    assert measured[0] == pytest.approx(e, rel=2e-3)
    assert measured[1] == pytest.approx(measured[0], rel=1e-3)


def test_hertz_mindlin_oblique_sliding_impact():
    """Gross sliding: the tangential impulse is mu times the normal one."""
    mu, theta = 0.1, math.radians(75.0)
    vt, vn = math.sin(theta), math.cos(theta)
    sim, m, r, v = _hertz_sim(mu=mu, v0=vn, vt=vt)
    tc, _ = _hertz_tc(m, r, vn)
    _contact_time_and_run(sim, tc / 1000, max_steps=5000)
    v, w = sim.velocities[0], sim.angular_velocities[0]
    assert v[2] == pytest.approx(vn, rel=1e-4)
    assert v[0] == pytest.approx(vt - mu * 2 * vn, rel=1e-4)
    assert w[1] * R == pytest.approx(2.5 * mu * 2 * vn, rel=1e-2)
