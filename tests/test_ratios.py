"""Sharing-ratio mathematics (paper Section 3) against the paper's tables."""
import importlib.util
import pathlib

import numpy as np
import pytest

from loadshare.errors import InputError
from loadshare.sharing.ratios import (PAPER_RATIO_DIVISOR, RatioInputError, bootstrap_ci, combine_dual_axle,
                              difference_row, mirror_single_axle, ratio_string, reduce_main_sleepers,
                              round_half_up, select_sleepers, sharing_ratios, sleeper_positions)

_spec = importlib.util.spec_from_file_location(
    "paper_tables", pathlib.Path(__file__).parent / "fixtures" / "paper_tables.py")
T = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(T)


# ------------------------------------------------------------------ Eq. 2

def test_eq2_normalises_and_weights():
    D = np.array([0.1, 0.3, 0.6])
    assert np.allclose(sharing_ratios(D), [10, 30, 60])
    assert np.allclose(sharing_ratios(D, total=200.0), [20, 60, 120])
    # weights: beta_i = D_i / sum w_j D_j (a weight of 2 on the centre halves the others)
    assert np.allclose(sharing_ratios(D, weights=[1, 1, 2]), 100 * D / 1.6)
    # leading axes (passages) carried through
    B = sharing_ratios(np.vstack([D, 2 * D, [0, 0, 0]]))
    assert np.allclose(B[:2], [10, 30, 60]) and np.all(np.isnan(B[2]))


def test_paper_tables_are_eq2_ratios():
    for sec in ("clean", "sandy"):
        assert np.allclose(sharing_ratios(T.TABLE1[sec]), T.TABLE1[sec], atol=0.01)
        # Table 2 clean adds up to 199.91 % as printed (rounding of the paper), sandy to 200.00 %
        assert np.allclose(sharing_ratios(T.TABLE2[sec], total=200.0), T.TABLE2[sec], atol=0.02)
    assert sum(T.TABLE2["clean"]) == pytest.approx(199.91) and sum(T.TABLE2["sandy"]) == pytest.approx(200.0)


# ------------------------------------------------------------------ reduction

def test_table1_sandy_reduces_to_paper_string():
    r = reduce_main_sleepers(T.TABLE1_LABELS, T.TABLE1["sandy"])
    assert r.labels == T.TABLE1_REDUCED_SANDY["labels"]
    assert r.dropped == ["3'", "3"]
    assert r.rounded.tolist() == T.TABLE1_REDUCED_SANDY["percent"]
    assert r.string == T.TABLE1_REDUCED_SANDY["string"]
    assert np.isclose(r.percent.sum(), 100.0)


def test_table1_clean_keeps_five_sleepers():
    r = reduce_main_sleepers(T.TABLE1_LABELS, T.TABLE1["clean"])
    assert r.labels == T.TABLE1_LABELS and r.dropped == []
    assert r.rounded.tolist() == [9, 24, 34, 24, 9]


def test_table2_sandy_reduces_to_paper_percentages_and_string():
    r = reduce_main_sleepers(T.TABLE2_LABELS, T.TABLE2["sandy"])
    assert r.labels == T.TABLE2_REDUCED_SANDY["labels"]
    assert r.rounded.tolist() == T.TABLE2_REDUCED_SANDY["percent"]
    assert np.isclose(r.percent.sum(), 200.0)
    # every sleeper written; the paper's printed string lacks Sleeper 3's 2.7
    assert r.string == "2.6:4.7:2.5:2.7:4.9:2.6"
    terms = r.string.split(":")
    del terms[3]
    assert ":".join(terms) == T.TABLE2_REDUCED_SANDY["string_printed"]


def test_table2_clean_keeps_eight_sleepers():
    r = reduce_main_sleepers(T.TABLE2_LABELS, T.TABLE2["clean"])
    assert r.dropped == []


def test_ratio_string_divisors_and_rounding():
    assert PAPER_RATIO_DIVISOR == {"single": 20.0, "dual": 10.0}
    assert ratio_string([26, 48, 26], 20) == "1.3:2.4:1.3"
    assert ratio_string([25, 49], 10) == "2.5:4.9"
    # halves go away from zero (numpy would give 0.0 and 2.0)
    assert round_half_up([0.5, 2.5, -0.5, 0.25], 0).tolist() == [1.0, 3.0, -1.0, 0.0]
    assert round_half_up(0.25, 1) == 0.3
    with pytest.raises(ValueError):
        ratio_string([1, 2], 0)


def test_reduction_threshold_and_rows():
    rows = np.array([T.TABLE1["sandy"], T.TABLE1["clean"]])
    r = reduce_main_sleepers(T.TABLE1_LABELS, rows)  # mean share of 3', 3 is 5.49 % -> kept
    assert r.percent.shape == (2, 5) and r.string == ""
    r = reduce_main_sleepers(T.TABLE1_LABELS, T.TABLE1["clean"], threshold=10.0)
    assert r.labels == ["2'", "1", "2"]
    with pytest.raises(ValueError, match="no sleeper"):
        reduce_main_sleepers(T.TABLE1_LABELS, T.TABLE1["clean"], threshold=60.0)


# ------------------------------------------------------------------ differences

def test_difference_rows_match_paper_except_printing_slips():
    for name, tab, labels in (("table1", T.TABLE1, T.TABLE1_LABELS), ("table2", T.TABLE2, T.TABLE2_LABELS)):
        diff = np.round(np.subtract(tab["sandy"], tab["clean"]), 2)
        for lab, d, printed in zip(labels, diff, tab["difference_printed"]):
            expected = T.DIFFERENCE_SLIPS.get((name, lab), printed)
            assert d == pytest.approx(expected, abs=0.005), (name, lab)


# ------------------------------------------------------------------ mirroring

def test_single_axle_mirroring():
    labels = [str(k) for k in range(1, 8)]
    D = np.array([[3.0, 2.0, 1.0, 0.1, 0, 0, 0], [6.0, 4.0, 2.0, 0.2, 0, 0, 0]])
    lab, v = mirror_single_axle(labels, D)
    assert lab == ["3'", "2'", "1", "2", "3"]
    assert np.array_equal(v, [[1, 2, 3, 2, 1], [2, 4, 6, 4, 2]])
    assert np.allclose(sharing_ratios(v[0]), [1 / 9 * 100, 2 / 9 * 100, 3 / 9 * 100, 2 / 9 * 100, 1 / 9 * 100])
    assert np.allclose(sleeper_positions(lab, 0.6), [1.2, 0.6, 0, -0.6, -1.2])


def test_dual_axle_two_step_combination():
    labels = [str(k) for k in range(1, 8)]
    at_a = np.array([10, 11, 12, 13, 14, 15, 16.0])  # Wheel A above Sleeper 1
    at_b = np.array([20, 21, 22, 23, 24, 25, 26.0])  # Wheel B above Sleeper 4
    lab, v = combine_dual_axle(labels, at_a, at_b)
    assert lab == ["7'", "6'", "5'", "1", "2", "3", "4", "5", "6", "7"]
    assert v.tolist() == [16, 15, 14, 20, 21, 22, 23, 24, 25, 26]
    lab8, v8 = select_sleepers(lab, v, T.TABLE2_LABELS)
    assert lab8 == T.TABLE2_LABELS and v8.tolist() == [15, 14, 20, 21, 22, 23, 24, 25]
    # alternative reading: Sleepers 1, 2 from the Wheel A instant
    _, w = combine_dual_axle(labels, at_a, at_b, from_a=("1", "2"), from_b=("3", "4", "5", "6", "7"))
    assert w.tolist() == [16, 15, 14, 10, 11, 22, 23, 24, 25, 26]
    # positions: 5' one spacing in front of Wheel A (mirror about the bogie centre)
    assert np.allclose(sleeper_positions(lab8, 0.6, mirror_centre_m=-0.9), [1.2, 0.6, 0, -0.6, -1.2, -1.8, -2.4, -3.0])
    # passages stacked along a leading axis
    _, vv = combine_dual_axle(labels, np.vstack([at_a, at_a]), np.vstack([at_b, at_b]))
    assert vv.shape == (2, 10)


def test_labels_bad_input():
    with pytest.raises(ValueError, match="labels"):
        mirror_single_axle(["1", "2"], [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="not among"):
        mirror_single_axle(["1", "2", "4"], [1.0, 2.0, 3.0])
    with pytest.raises(RatioInputError, match="both"):
        combine_dual_axle(["1", "2"], [1, 2], [1, 2], from_a=("1",), from_b=("1", "2"), mirrored=())
    with pytest.raises(ValueError, match="shapes"):
        combine_dual_axle(["1", "2"], [1, 2], [1, 2, 3])
    with pytest.raises(ValueError, match="weights"):
        sharing_ratios([1, 2, 3], weights=[1, 1])
    with pytest.raises(ValueError, match="spacing"):
        sleeper_positions(["1"], -0.6)
    with pytest.raises(ValueError, match="duplicate"):
        select_sleepers(["1", "1"], [1, 2], ["1"])


# ------------------------------------------------------------------ bootstrap

def _passages(ratios, n, rng, cv=0.08):
    base = np.asarray(ratios) / 100.0
    return base * (1.0 + cv * rng.standard_normal((n, base.size)))


def test_bootstrap_deterministic_and_contains_truth():
    rng = np.random.default_rng(3)
    D = _passages(T.TABLE1["clean"], 10, rng)
    stat = lambda rows: sharing_ratios(np.mean(rows, axis=0))  # noqa: E731
    a = bootstrap_ci(D, stat, n_boot=400, seed=7)
    b = bootstrap_ci(D, stat, n_boot=400, seed=7)
    c = bootstrap_ci(D, stat, n_boot=400, seed=8)
    assert np.array_equal(a.low, b.low) and np.array_equal(a.high, b.high)
    assert not np.array_equal(a.low, c.low)
    assert a.replicates.shape == (400, 5)
    assert np.all(a.low <= a.estimate) and np.all(a.estimate <= a.high)
    assert np.all(a.low <= np.asarray(T.TABLE1["clean"]) + 0.5) and np.all(np.asarray(T.TABLE1["clean"]) - 0.5 <= a.high)
    # a list of arbitrary per-passage objects is resampled as a list
    lst = bootstrap_ci([(r,) for r in D], lambda L: np.mean([x[0][2] for x in L]), n_boot=50, seed=1)
    assert lst.low <= lst.estimate <= lst.high


def test_bootstrap_coverage_of_a_mean():
    rng = np.random.default_rng(11)
    hits, trials = 0, 60
    for _ in range(trials):
        x = rng.normal(5.0, 1.0, 25)
        r = bootstrap_ci(x, np.mean, n_boot=300, ci=90, seed=int(rng.integers(1 << 30)))
        hits += r.low <= 5.0 <= r.high
    assert 0.75 <= hits / trials <= 0.99  # nominal 90 %; percentile intervals run a little short at n = 25


def test_difference_row_propagates_two_bootstraps():
    rng = np.random.default_rng(5)
    stat = lambda rows: sharing_ratios(np.mean(rows, axis=0))  # noqa: E731
    clean = bootstrap_ci(_passages(T.TABLE1["clean"], 10, rng), stat, n_boot=500, seed=1)
    sandy = bootstrap_ci(_passages(T.TABLE1["sandy"], 10, rng), stat, n_boot=500, seed=2)
    d = difference_row(clean, sandy)
    assert np.allclose(d.estimate, sandy.estimate - clean.estimate)
    assert np.all(d.low <= d.estimate) and np.all(d.estimate <= d.high)
    # independent errors add in quadrature
    assert np.allclose(d.stderr, np.hypot(clean.stderr, sandy.stderr), rtol=0.2)
    truth = np.subtract(T.TABLE1["sandy"], T.TABLE1["clean"])
    assert np.all(d.low - 0.5 <= truth) and np.all(truth <= d.high + 0.5)
    other = bootstrap_ci(_passages(T.TABLE1["sandy"], 10, rng), stat, n_boot=100, seed=2)
    with pytest.raises(ValueError, match="shape"):
        difference_row(clean, other)


def test_bootstrap_bad_input():
    with pytest.raises(ValueError, match="at least 2"):
        bootstrap_ci([[1.0, 2.0]], np.mean)
    with pytest.raises(ValueError, match="confidence"):
        bootstrap_ci([1.0, 2.0, 3.0], np.mean, ci=120)
