"""A settled packing: equilibrium by the unbalanced-force ratio, energy
balance under a loading plate, checkpoint round trip, thread independence."""
import numba
import numpy as np
import pytest

from dem_core import BoxSleeper, DemInputError

from test_dem_energy import settled_packing


@pytest.fixture(scope="module")
def settled():
    sim, m, w, L = settled_packing()
    ratio = sim.run_to_equilibrium(ratio=1e-4, max_steps=300_000, check_every=1000)
    assert ratio <= 1e-4
    return sim.state_arrays(), L


def _restore(state, **kw):
    sim, m, w, L = settled_packing(**kw)
    sim.load_state_arrays(state)
    return sim, m, w, L


def test_settled_packing_stays_put(settled):
    state, L = settled
    sim, *_ = _restore(state)
    x0 = sim.positions.copy()
    sim.run(steps=5000)
    disp = np.linalg.norm(sim.positions - x0, axis=1) / sim.radii
    print("displacement / R: median %.2e, 95%% %.2e, max %.2e"
          % (np.median(disp), np.quantile(disp, 0.95), disp.max()))
    assert np.median(disp) < 1e-4
    # a rattler (a sphere with no stable cage; random packings hold a few
    # per cent of them) may still topple: at most 2.5 % of the spheres move
    # by more than 1e-3 R, and none far
    assert np.count_nonzero(disp > 1e-3) <= max(1, int(0.025 * len(disp)))
    assert disp.max() < 0.5
    assert sim.unbalanced_force_ratio() < 1e-3
    # kinetic energy tiny against the weight x radius scale of the packing
    assert sim.kinetic_energy() < 1e-3 * np.sum(sim.masses * 9.81 * sim.radii)
    # a packing: most spheres carry load
    c = sim.contacts(include_walls=True)
    assert 2 * len(c["i"]) / sim.n_spheres > 3.0
    assert np.all(c["overlap"] > 0)


def test_energy_balance_closes_under_sleeper_load(settled):
    state, L = settled
    sim, m, w, _ = _restore(state)
    top = float(np.max(sim.positions[:, 2] + sim.radii))
    F, mass = 2.0, 0.01
    t0 = sim.time
    plate = BoxSleeper((L / 2, L / 2, top + 0.0021), (0.3 * L, 0.3 * L, 0.002), w, mass=mass,
                       force=[[t0, 0.0], [t0 + 0.003, -F], [t0 + 1.0, -F]])
    sim.add_sleeper(plate)
    sim.local_damping = 0.0            # only contact dashpots and friction dissipate
    sim.energy.reset()
    sim.run(time=0.012)
    c = sim.energy.components()
    assert c["boundary_work"] > 1e-6                # the plate did work on the packing
    assert c["strain"] > 0 and c["friction"] > 0 and c["dashpot"] > 0
    assert sim.energy.balance_error() < 0.01
    # the plate came down onto the packing: W = -F_contact . dx, pushed down
    assert plate.displacement[2] < -1e-4


def test_checkpoint_round_trip_continues_identically(settled):
    state, L = settled
    sim, *_ = _restore(state)
    sim.run(steps=300)
    mid = sim.state_arrays()
    sim.run(steps=700)
    a = sim.state_arrays()
    sim.load_state_arrays(mid)
    assert sim.step_count == mid["step_count"]
    sim.run(steps=700)
    b = sim.state_arrays()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    # and into a fresh simulation with the same set-up
    other, *_ = _restore(mid)
    other.run(steps=700)
    assert np.array_equal(other.positions, a["sphere_x"])
    with pytest.raises(DemInputError):
        other.load_state_arrays({"sphere_x": a["sphere_x"]})


def test_thread_count_does_not_change_result(settled):
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    state, L = settled
    out = []
    for threads in (1, 2):
        sim, *_ = _restore(state, threads=threads)
        # stir it: give every sphere a random kick so contacts change
        sim.velocities[:] += np.random.default_rng(0).normal(0, 0.02, sim.velocities.shape)
        sim.run(steps=300)
        out.append(sim.state_arrays())
    for k in out[0]:
        assert np.allclose(out[0][k], out[1][k], rtol=1e-12, atol=0, equal_nan=True), k
