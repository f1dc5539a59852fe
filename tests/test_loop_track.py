"""The loop's condensed track model: equilibrium, the Winkler limit, agreement
with the discretely supported rail of ``loadshare.models`` and the exactness
of the Woodbury solution for a non-linear support."""
import numpy as np
import pytest

from loadshare.loop.track import CondensedBeam, track_bending_stiffness

EI = track_bending_stiffness("CHN60N")


def test_two_rails_of_chn60n():
    assert EI == pytest.approx(2 * 2.06e11 * 3.217e-5)


def test_reactions_balance_every_load_position():
    xs = np.arange(-20, 21) * 0.6
    beam = CondensedBeam(xs, EI)
    k = np.full(xs.size, 7e7)
    for x in (0.0, 0.13, 0.3, -1.1):
        w, R = beam.static_response(k, [x], [1.0e5])
        assert R.sum() == pytest.approx(1.0e5, rel=1e-9)


def test_winkler_limit_of_a_closely_supported_rail():
    # supports every 0.1 m approach a continuous foundation of modulus k/a:
    # w(0) = P beta / (2 k_f), beta = (k_f / 4 EI)^(1/4)
    a = 0.1
    xs = np.arange(-120, 121) * a
    k = 1.2e7
    beam = CondensedBeam(xs, EI, elements_per_bay=2, grid_per_bay=4)
    w, _ = beam.static_response(np.full(xs.size, k), [0.0], [1.0e5])
    kf = k / a
    beta = (kf / (4 * EI)) ** 0.25
    assert w[120] == pytest.approx(1.0e5 * beta / (2 * kf), rel=0.01)


def test_influence_lines_match_the_discrete_rail_model():
    discrete = pytest.importorskip("loadshare.models.discrete")
    xs = np.arange(-15, 16) * 0.6
    k = np.full(xs.size, 5e7)
    k[14] = 2e7
    beam = CondensedBeam(xs, EI)
    x_load = np.array([0.0, 0.21, -0.9, 1.37])
    A = beam.load_matrix(x_load[:, None], np.ones(1))
    mine = np.asarray(A @ beam.influence(k))
    # the other model ends the rail free at the last support; compare away from the ends
    rail = discrete.DiscreteRail(xs, EI, support=k)
    theirs = rail.influence_displacement(x_load)
    mid = slice(8, 23)
    assert np.allclose(mine[:, mid], theirs[:, mid], rtol=2e-3, atol=1e-3 * np.abs(theirs).max())


def test_woodbury_gap_solution_equals_a_direct_solve():
    """Eq. 3 of the track module against a brute-force solve of the full
    system with the gap law (active set iteration on the whole track)."""
    from loadshare.loop.data import LoopData, paper_channels, layout_passage
    from loadshare.loop.effects import VoidedSleeper
    from loadshare.loop.model import LoopModel

    ch = paper_channels()
    p = layout_passage("p", np.linspace(0, 1, 50), [0.0], [2e5], 1, 3.0, 0.5, len(ch))
    data = LoopData(ch, [p], [str(k) for k in range(1, 8)], -0.6 * np.arange(7), 0.6, EI, 50.0)
    m = LoopModel(data)
    g = 0.4e-3
    k0 = 6e7
    theta = np.array([np.log(k0), np.log(1e12), 0.0, g])
    W, _ = m.sleeper_response(theta, [VoidedSleeper("3")], [p], rail=True)
    v = m.inst_model_idx[2]
    A = m.beam.load_matrix(p.x_axle, p.load_N)
    f = np.asarray(A @ m.beam.T_grid)  # condensed nodal loads per sample
    for t in (10, 25, 30, 40):
        active = True
        for _ in range(20):
            kk = np.full(m.n_model_sleepers, k0)
            rhs = f[t].copy()
            if not active:
                kk[v] = 0.0
            else:
                rhs[v] += k0 * g  # spring k (w - g): constant part moves to the load side
            w = np.linalg.solve(m.S0 + np.diag(kk), rhs)
            new = w[v] > g
            if new == active:
                break
            active = new
        assert np.allclose(W[0][t], w[m.inst_model_idx], rtol=1e-8, atol=1e-12)


def test_bad_sleeper_grid_is_refused():
    with pytest.raises(ValueError):
        CondensedBeam([0.0, 0.6], EI)
    with pytest.raises(ValueError):
        CondensedBeam([0.0, 0.6, 0.3], EI)
