"""Contact sub-models: the registry, the default mixing rule, and the linear
law against its trajectories from before the split into sub-models."""
import math

import numpy as np
import pytest

from dem_core import DemInputError, Simulation
from dem_core.contact import contact_stiffness
from dem_core.laws import NHIST, registry
from dem_core.laws.base import KINDS, NCOEF, NORMAL, Coefficient, SubModel
from dem_core.materials import ContactLaw, restitution_from_damping

import dem_linear_reference


# --- registry ---------------------------------------------------------------

def test_registry_declarations():
    offsets, total = registry.history_layout()
    assert total == NHIST == sum(max(m.history for m in registry.SUBMODELS[k].values())
                                 for k in KINDS)
    for kind in KINDS:
        models = registry.SUBMODELS[kind].values()
        assert len({m.name for m in models}) == len(models)
        assert all(len(m.coefficients) <= NCOEF for m in models)
        assert all(c.unit for m in models for c in m.coefficients)
    assert "linear" in registry.LAWS
    row = ContactLaw(modulus=1e8, stiffness_ratio=4 / 3, mu=0.65, beta_n=0.2, mu_r=0.1).row()
    d = registry.describe(row)
    assert d["normal"] == {"model": "linear_modulus", "modulus": 1e8}
    assert d["tangential"] == {"model": "linear_ratio", "stiffness_ratio": 4 / 3, "mu": 0.65}
    assert d["rolling"] == {"model": "elastic_plastic", "mu_r": 0.1, "stiffness_factor": 1.0}
    kernel = registry.SUBMODELS[NORMAL][0].kernels
    with pytest.raises(ValueError, match="at most"):
        SubModel(NORMAL, "wide", 9, tuple(Coefficient(f"c{i}", "-", "") for i in range(NCOEF + 1)),
                 0, kernel)
    with pytest.raises(ValueError, match="takes"):
        SubModel(NORMAL, "odd", 9, (), 0, {"force": kernel["energy"], "energy": kernel["energy"]})


# --- mixing rule ------------------------------------------------------------

def _two_materials():
    sim = Simulation((-1, -1, -1), (1, 1, 1), gravity=(0, 0, 0))
    return sim, sim.add_material("a", 2500.0), sim.add_material("b", 2700.0)


def test_default_mixing_of_linear_laws():
    sim, a, b = _two_materials()
    sim.set_contact(a, a, kn=2e5, ks=1e5, mu=0.4, beta_n=0.2, beta_s=0.1, mu_r=0.1)
    sim.set_contact(b, b, kn=6e5, ks=3e5, mu=0.9, beta_n=0.4)
    law = sim.contact_law(a, b)
    assert law["set_by"] == "mixing"
    assert law["normal"]["kn"] == pytest.approx(3e5)            # 1/k = 1/(2 k_aa) + 1/(2 k_bb)
    assert law["tangential"]["ks"] == pytest.approx(1.5e5)
    assert law["tangential"]["mu"] == pytest.approx(0.6)        # sqrt(0.4 x 0.9)
    e = restitution_from_damping(law["damping"]["beta_n"])
    assert e == pytest.approx(math.sqrt(restitution_from_damping(0.2) * restitution_from_damping(0.4)))
    assert law["rolling"]["model"] == "none"                    # b has none
    # an explicit pair stays explicit when a like pair changes later
    sim.set_contact(a, b, kn=1e5, mu=0.1)
    sim.set_contact(a, a, kn=4e5)
    assert sim.contact_law(a, b)["normal"]["kn"] == 1e5
    assert sim.contact_law(a, b)["set_by"] == "user"


def test_mixed_modulus_law_is_series_springs():
    """With stiffness from moduli (Eqs. 13-14) the mixed law's k_n and k_s
    are the series values of the like-pair springs at the same radii."""
    sim, a, b = _two_materials()
    sim.set_contact(a, a, modulus=1e8, stiffness_ratio=4 / 3)
    sim.set_contact(b, b, modulus=3e8, stiffness_ratio=2.0)
    ra, rb = np.array([1e-3, 2e-3]), np.array([3e-3, 0.0])
    k_ab = contact_stiffness(sim.table, a.id, b.id, ra, rb, 0.01)
    k_aa = contact_stiffness(sim.table, a.id, a.id, ra, rb, 0.01)
    k_bb = contact_stiffness(sim.table, b.id, b.id, ra, rb, 0.01)
    for q in (0, 1):
        assert np.allclose(k_ab[q], 2 * k_aa[q] * k_bb[q] / (k_aa[q] + k_bb[q]), rtol=1e-12)


def test_no_default_between_different_sub_models():
    sim, a, b = _two_materials()
    sim.set_contact(a, a, kn=1e5)
    sim.set_contact(b, b, modulus=1e8)
    sim.add_spheres([[0, 0, 0], [0.5, 0, 0]], 0.01, a)
    sim.add_spheres([[0.2, 0, 0]], 0.01, b)
    with pytest.raises(DemInputError, match="normal sub-models differ"):
        sim.run(steps=1, dt=1e-6)
    sim.set_contact(a, b, kn=1e5)
    sim.run(steps=1, dt=1e-6)


def test_bad_law_input():
    sim, a, b = _two_materials()
    with pytest.raises(DemInputError, match="unknown contact law"):
        sim.set_contact(a, a, model="jkr", kn=1.0)
    with pytest.raises(DemInputError):
        sim.set_contact(a, a, ContactLaw(kn=1e5), mu=0.3)


def test_state_with_another_history_layout_is_refused():
    sim, a, b = _two_materials()
    sim.set_contact(a, a, kn=1e5)
    sim.add_spheres([[0, 0, 0]], 0.01, a)
    state = sim.state_arrays()
    state["neighbor_hist"] = np.zeros((0, NHIST - 1))
    with pytest.raises(DemInputError, match="history slots"):
        sim.load_state_arrays(state)


# --- linear law: same trajectories as before the split ----------------------

def test_linear_law_reproduces_reference_run():
    ref = np.load(dem_linear_reference.FIXTURE)
    now = dem_linear_reference.reference_run()
    assert int(now["n_contacts"]) == int(ref["n_contacts"]) > 50
    # a net force is the small remainder of contact forces up to ~2000x
    # larger, so its round-off (another numba, LLVM or CPU) scales with those
    lever = {"forces": 1.0, "torques": float(now["radius"])}
    for key in ref.files:
        scale = np.max(np.abs(ref[key]), initial=0.0) or 1.0
        if key in lever:
            scale = max(scale, float(now["contact_force_max"]) * lever[key])
        assert np.allclose(now[key], ref[key], rtol=1e-9, atol=1e-9 * scale), key
