"""Passages and sharing ratios against the synthetic generator's truth.

The generator (an FE track with dynamics, noise, DAQ effects) and the
analysis are independent implementations; the truth is the generator's
support-reaction share of each sleeper under an isolated static axle,
normalised over the same sleepers as Eq. 2.
"""
import numpy as np
import pytest

import data_schema
from loadshare.passages import finder as P
from loadshare.sharing.campaign_sharing import ShareConfig, compute_sharing
from synth_campaigns import campaign

SECTIONS = ["clean", "sandy"]


@pytest.fixture(scope="module", params=SECTIONS)
def analysed(request):
    nc, truth, _ = campaign(request.param)
    tree = data_schema.open_campaign(nc)
    ps = P.get_passages(tree)
    res = compute_sharing(tree, ShareConfig(n_boot=200), passages=ps)
    yield request.param, tree, ps, res, truth
    tree.close()


def test_passages_direction_speed_axle_times(analysed):
    _, tree, ps, _, truth = analysed
    assert len(ps) == len(truth["passages"])
    for p, tp in zip(ps, truth["passages"]):
        assert p.direction == tp["direction"]
        assert p.speed_mps == pytest.approx(tp["speed_mps"], rel=2e-3)
        assert p.consist == tp["consist"]
        true_t = np.column_stack([tp["axle_times_s"][lab] for lab in p.sleepers])
        assert np.max(np.abs(true_t - p.axle_time_s)) < 3e-3  # 3 ms = 4 cm at 45 km/h


def test_empty_wagons_are_told_from_loaded(analysed):
    _, _, ps, res, truth = analysed
    for loads, tp in zip(res.influence.loads_N, truth["passages"]):
        true = np.asarray(tp["axle_load_kN"]) * 1e3
        assert np.max(np.abs(loads - true) / true.max()) < 0.06


def test_single_axle_ratios_within_1pp_of_truth(analysed):
    section, _, _, res, truth = analysed
    true = np.asarray(truth["single_axle"]["mean_eq2_pct"])
    err = np.abs(np.asarray(res.single["ratio_pct"]) - true)
    assert err.max() < 1.0, (section, err)
    lo, hi = np.asarray(res.single["ci95_pct"]).T
    assert np.all(lo <= np.asarray(res.single["ratio_pct"])) and np.all(hi >= np.asarray(res.single["ratio_pct"]))


def test_dual_axle_ratios_within_1p5pp_of_truth(analysed):
    section, _, _, res, truth = analysed
    true = np.asarray(truth["dual_axle"]["ratios_pct"])
    est = np.asarray(res.dual["ratio_pct"])
    assert est.sum() == pytest.approx(200.0)
    assert np.abs(est - true).max() < 1.5, (section, est - true)


def test_paper_procedure_is_reported_and_biased_by_the_neighbour_axle(analysed):
    # the paper samples one instant, so the bogie's other axle adds to Sleeper 1
    section, _, _, res, truth = analysed
    paper = np.asarray(res.single["paper"]["ratio_pct"])
    assert paper.sum() == pytest.approx(100.0)
    assert paper[2] > np.asarray(truth["single_axle"]["mean_eq2_pct"])[2]


def test_sandy_concentrates_load_on_the_sleeper_under_the_wheel():
    out = {}
    for s in SECTIONS:
        nc, _, _ = campaign(s)
        with data_schema.open_campaign(nc) as tree:
            out[s] = compute_sharing(tree, ShareConfig(n_boot=100))
    assert out["sandy"].single["ratio_pct"][2] > out["clean"].single["ratio_pct"][2] + 5
    assert out["sandy"].single["reduced_sleepers"] == ["2'", "1", "2"]


def test_passages_found_without_crew_list():
    nc, truth, _ = campaign("sandy", n_passages=3, seed=5, write_passages=False)
    with data_schema.open_campaign(nc) as tree:
        ps = P.find_passages(tree)
    assert [p.consist for p in ps] == [tp["consist"] for tp in truth["passages"]]
    assert [p.direction for p in ps] == [tp["direction"] for tp in truth["passages"]]
    for p, tp in zip(ps, truth["passages"]):
        assert p.speed_mps == pytest.approx(tp["speed_mps"], rel=3e-3)
