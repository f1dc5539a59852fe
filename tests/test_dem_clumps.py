"""Clumps: mass properties of overlapping sphere unions, torque-free
rotation, and a clump block on an incline (slides iff tan(theta) > mu)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from dem_core import DemInputError, PlaneWall, Simulation, clump_template, union_mass_properties
from dem_core.quaternion import matrix_from_quat


def _lens_union_reference(R, d):
    """Union of two equal spheres (radius R, centres +-d/2 on x) is a solid of
    revolution with cross-section radius^2 = R^2 - (|x| - d/2)^2."""
    ext = d / 2 + R
    rho2 = lambda x: max(R * R - (abs(x) - d / 2) ** 2, 0.0)
    pts = [-d / 2, 0.0, d / 2]
    vol = quad(lambda x: math.pi * rho2(x), -ext, ext, points=pts)[0]
    ixx = quad(lambda x: math.pi * rho2(x) ** 2 / 2, -ext, ext, points=pts)[0]
    iyy = quad(lambda x: math.pi * rho2(x) ** 2 / 4 + math.pi * rho2(x) * x * x,
               -ext, ext, points=pts)[0]
    return vol, ixx, iyy


def test_overlapping_pair_mass_properties():
    R, d = 0.01, 0.012
    vol, com, inertia, method = union_mass_properties([[-d / 2, 0, 0], [d / 2, 0, 0]], [R, R])
    assert method == "voxel"
    lens = math.pi * (4 * R + d) * (2 * R - d) ** 2 / 12
    assert vol == pytest.approx(2 * 4 / 3 * math.pi * R ** 3 - lens, rel=2e-3)
    ref_vol, ixx, iyy = _lens_union_reference(R, d)
    assert ref_vol == pytest.approx(2 * 4 / 3 * math.pi * R ** 3 - lens, rel=1e-10)
    assert np.allclose(com, 0.0, atol=1e-3 * R)
    assert inertia[0, 0] == pytest.approx(ixx, rel=3e-3)
    assert inertia[1, 1] == pytest.approx(iyy, rel=3e-3)
    assert inertia[2, 2] == pytest.approx(iyy, rel=3e-3)
    assert abs(inertia[0, 1]) < 1e-3 * ixx
    # the naive sum (overlap counted twice) is clearly different
    naive = 2 * 4 / 3 * math.pi * R ** 3
    assert abs(vol - naive) / naive > 0.1


def test_non_overlapping_exact():
    c = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    r = np.array([0.01, 0.02])
    vol, com, inertia, method = union_mass_properties(c, r)
    assert method == "exact"
    v = 4 / 3 * math.pi * r ** 3
    assert vol == pytest.approx(v.sum(), rel=1e-14)
    xc = v[1] * 0.05 / v.sum()
    assert com[0] == pytest.approx(xc, rel=1e-14)
    ixx = 0.4 * (v * r ** 2).sum()
    iyy = ixx + v[0] * xc ** 2 + v[1] * (0.05 - xc) ** 2
    assert inertia[0, 0] == pytest.approx(ixx, rel=1e-12)
    assert inertia[1, 1] == pytest.approx(iyy, rel=1e-12)
    t = clump_template(c, r)
    assert np.allclose(np.sort(t.principal_inertia), np.sort([ixx, iyy, iyy]), rtol=1e-12)


def test_template_bad_input():
    with pytest.raises(DemInputError):
        clump_template([[0, 0, 0]], [-1.0])
    with pytest.raises(DemInputError):
        clump_template([[0, 0]], [1.0])


def _asymmetric_template():
    return clump_template([[0, 0, 0], [0.012, 0, 0], [0, 0.008, 0.002], [0.003, 0.002, 0.009]],
                          [0.006, 0.004, 0.005, 0.003])


def test_free_asymmetric_clump_conserves_angular_momentum():
    t = _asymmetric_template()
    assert len(set(np.round(t.principal_inertia / t.principal_inertia.max(), 3))) == 3
    sim = Simulation((-1, -1, -1), (1, 1, 1), gravity=(0, 0, 0))
    m = sim.add_material("rock", 2600.0)
    sim.set_contact(m, m, kn=1e6, mu=0.5)
    w0 = np.array([3.0, -7.0, 11.0])
    sim.add_clumps(t, [[0, 0, 0]], material=m, angular_velocities=[w0])
    L0 = sim.clump_angular_momenta[0].copy()
    e0 = sim.kinetic_energy()
    dt, n = 2e-4, 5000
    # compare with Euler's equations integrated to high accuracy (body frame)
    I = t.principal_inertia * 2600.0
    q0 = sim.clump_orientations[0].copy()
    wb0 = matrix_from_quat(q0).T @ w0

    def euler(_, wb):
        return [(I[1] - I[2]) * wb[1] * wb[2] / I[0], (I[2] - I[0]) * wb[2] * wb[0] / I[1],
                (I[0] - I[1]) * wb[0] * wb[1] / I[2]]

    ref = solve_ivp(euler, (0, n * dt), wb0, method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
    ekin = []
    for _ in range(10):
        sim.run(steps=n // 10, dt=dt)
        ekin.append(sim.kinetic_energy())
    L = sim.clump_angular_momenta[0]
    assert np.allclose(L, L0, rtol=0, atol=1e-14 * np.linalg.norm(L0))
    assert np.linalg.norm(L) == pytest.approx(np.linalg.norm(L0), rel=1e-13)
    assert np.max(np.abs(np.array(ekin) / e0 - 1)) < 2e-4
    wb = matrix_from_quat(sim.clump_orientations[0]).T @ sim.clump_angular_velocities[0]
    assert np.allclose(wb, ref, rtol=0, atol=1e-2 * np.linalg.norm(w0))


def _block_on_incline(theta_deg, mu, t_end=0.05):
    """3x3 clump block resting on a plane; gravity tilted by theta."""
    r = 0.005
    c = [[(i - 1) * 2 * r, (j - 1) * 2 * r, 0.0] for i in range(3) for j in range(3)]
    tmpl = clump_template(c, [r] * 9)
    g = 9.81
    th = math.radians(theta_deg)
    sim = Simulation((-1, -1, -0.1), (1, 1, 0.1), gravity=(g * math.sin(th), 0, -g * math.cos(th)))
    m = sim.add_material("rock", 2600.0)
    w = sim.add_material("plane", 7800.0)
    kn = 1e6
    sim.set_contact(m, m, kn=kn, mu=mu)
    sim.set_contact(m, w, kn=kn, ks=kn, mu=mu, beta_n=0.7, beta_s=0.7)
    mass = tmpl.volume * 2600.0
    delta = mass * g * math.cos(th) / (9 * kn)  # static overlap of each ball
    sim.add_clumps(tmpl, [[0, 0, r - delta]], material=m)
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), w))
    x0 = sim.clump_positions[0, 0]
    dt = 0.2 * sim.critical_timestep()
    sim.run(time=t_end / 2, dt=dt)
    x1, v1 = sim.clump_positions[0, 0], sim.clump_velocities[0, 0]
    sim.run(time=t_end / 2, dt=dt)
    x2, v2 = sim.clump_positions[0, 0], sim.clump_velocities[0, 0]
    return x0, x1, x2, v1, v2, sim.time, g, th


@pytest.mark.parametrize("ratio", [0.9, 1.1])
def test_block_on_incline_slides_iff_tan_theta_exceeds_mu(ratio):
    mu = 0.4
    theta = math.degrees(math.atan(ratio * mu))
    x0, x1, x2, v1, v2, t, g, th = _block_on_incline(theta, mu)
    if ratio < 1:
        # sticks: only the elastic shear creep of the springs (micrometres)
        assert abs(x2 - x0) < 5e-6
        assert abs(v2) < 1e-4
    else:
        a = g * (math.sin(th) - mu * math.cos(th))
        assert (v2 - v1) / (t / 2) == pytest.approx(a, rel=0.02)
        assert x2 - x0 > 0.5 * 0.5 * a * t * t


def test_clump_collision_conserves_momenta_and_energy():
    """Two ballast-like clumps collide off-centre, frictional but undamped:
    linear and angular momentum (about the origin) are conserved to
    round-off; with mu = 0 and no dashpot the energy is conserved too."""
    from dem_core import ballast_stone_template
    t = ballast_stone_template(size=0.04, n_spheres=12, seed=3, resolution=60)
    for mu in (0.0, 0.5):
        sim = Simulation((-0.2, -0.2, -0.2), (0.2, 0.2, 0.2), gravity=(0, 0, 0))
        m = sim.add_material("rock", 2600.0)
        sim.set_contact(m, m, kn=1e6, ks=1e6, mu=mu)
        sim.add_clumps(t, [[-0.03, 0.004, 0.0], [0.03, -0.004, 0.002]], orientations="random",
                       material=m, velocities=[[1.0, 0, 0], [-1.0, 0, 0]],
                       angular_velocities=[[0, 0, 5.0], [3.0, 0, 0]])

        def momenta():
            M = sim.clump_masses[:, None]
            p = (M * sim.clump_velocities).sum(axis=0)
            L = (np.cross(sim.clump_positions, M * sim.clump_velocities)
                 + sim.clump_angular_momenta).sum(axis=0)
            return p, L
        p0, L0 = momenta()
        e0 = sim.kinetic_energy()
        sim.run(time=0.05, dt=0.1 * sim.critical_timestep())
        p1, L1 = momenta()
        assert sim.n_rebuilds > 1
        # they did collide: velocities changed
        assert np.linalg.norm(sim.clump_velocities[0] - [1.0, 0, 0]) > 0.1
        assert np.allclose(p1, p0, rtol=0, atol=1e-12)
        assert np.allclose(L1, L0, rtol=0, atol=1e-12)
        if mu == 0.0:
            assert sim.kinetic_energy() + sim.strain_energy() == pytest.approx(e0, rel=2e-3)
        else:
            c = sim.energy.components()
            assert abs(c["residual"]) < 1e-2 * e0
