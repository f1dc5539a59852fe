"""Angle of repose (Section 4.2.1): Eq. 4, the surface fit, and a small pour."""
import json
import math

import numpy as np
import pytest

from loadshare.dem.sand_calibration import (PourConfig, angle_eq4_deg, calibrate, heap_height,
                                            interpolate_to, measure_heap, run_pour, sand_stiffness,
                                            slope_angle_deg)
from loadshare.errors import InputError


def _cone(height, radius, grain_r=1e-3, spacing=1e-3):
    """Grains whose tops lie on a cone of ``height`` over a disc of ``radius``:
    a hand-built heap of known angle atan(height / radius)."""
    pts = []
    for x in np.arange(-radius, radius + 1e-12, spacing):
        for y in np.arange(-radius, radius + 1e-12, spacing):
            rho = math.hypot(x, y)
            if rho <= radius:
                top = height * (1 - rho / radius)
                pts.append((x, y, max(top - grain_r, 0.5 * grain_r)))
    x = np.array(pts)
    return x, np.full(len(x), grain_r)


def test_eq4_matches_table3():
    # Table 3, H3: the five heights of 27, 26, 25, 26, 26 mm on D = 80 mm give 33.0 deg
    h = np.array([27.0, 26.0, 25.0, 26.0, 26.0]) * 1e-3
    assert angle_eq4_deg(h, 0.080) == pytest.approx(33.0, abs=0.05)
    # H2 column: 33.6 deg.  (H1's heights give 32.8 deg, where Table 3 prints 32.6.)
    h2 = np.array([29.0, 26.0, 26.0, 26.0, 26.0]) * 1e-3
    assert angle_eq4_deg(h2, 0.080) == pytest.approx(33.6, abs=0.05)


def test_eq4_and_slope_on_a_hand_built_cone():
    R, h = 0.040, 0.026                       # arctan(26/40) = 33.02 deg
    x, r = _cone(h, R)
    cfg = PourConfig(disc_diameter_m=2 * R)
    m = measure_heap(x, r, cfg)
    assert m["heap_height_m"] == pytest.approx(h, abs=1e-3)
    assert m["angle_eq4_deg"] == pytest.approx(math.degrees(math.atan(h / R)), abs=1.0)
    assert slope_angle_deg(x, r, R, 4e-3) == pytest.approx(33.02, abs=0.5)
    assert not m["reached_outlet"]
    # grains below the disc (run off) do not count
    x2 = np.vstack([x, [[0.0, 0.0, -0.01]]])
    assert heap_height(x2, np.append(r, 1e-3), R, 4e-3) == pytest.approx(m["heap_height_m"])


def test_eq13_stiffness_is_tables_value():
    kn, ks = sand_stiffness(PourConfig())
    assert kn == pytest.approx(2.0e5, rel=0.03) and ks == pytest.approx(1.5e5, rel=0.03)
    assert kn / ks == pytest.approx(4.0 / 3.0)


def test_interpolation_to_the_lab_angle():
    assert interpolate_to([0.0, 0.1, 0.2], [9.0, 23.0, 31.0], 27.0) == pytest.approx(0.15)
    assert interpolate_to([0.0, 0.1], [9.0, 23.0], 33.0) is None


def test_bad_config_is_one_line_error():
    with pytest.raises(InputError, match="outlet"):
        PourConfig(outlet_diameter_m=0.005)


# a small rig: 150 grains of 2-4 mm (a larger smallest grain allows a 3x longer
# time step) through a 14 mm outlet onto a 30 mm disc; about 8 s of CPU
# (measured: 33 deg with mu_r = 0.3, 14 deg without)
SMALL = dict(n_particles=150, d_min_m=2e-3, d_max_m=4e-3, disc_diameter_m=0.030,
             outlet_diameter_m=0.014, funnel_top_diameter_m=0.034, funnel_height_m=0.025,
             drop_height_m=0.020, settle_s=0.06, settle_max_s=0.2, rest_speed_m_s=0.03)


@pytest.fixture(scope="module")
def small_pours():
    rough = run_pour(PourConfig(mu=0.65, mu_r=0.3, **SMALL))
    smooth = run_pour(PourConfig(mu=0.65, mu_r=0.0, **SMALL))
    return rough, smooth


def test_small_pour_stands_with_rolling_resistance(small_pours):
    rough, smooth = small_pours
    # a heap: between a physical lower bound and the steepest slope spheres
    # stand at (a repose angle of sphere packings stays below ~45 deg)
    assert 15.0 < rough.angle_eq4_deg < 50.0
    assert rough.n_on_disc > 20
    # free rolling spheres run off: fewer grains stay, a lower heap
    assert smooth.n_on_disc < rough.n_on_disc
    assert smooth.angle_eq4_deg < rough.angle_eq4_deg - 5.0
    assert rough.max_speed_m_s < 0.5


def test_calibrate_reports_sweep_and_errors(monkeypatch):
    # the loop's logic on a stand-in pour whose angle is a known function
    import loadshare.dem.sand_calibration as sc

    def fake(cfg, progress=None):
        a = 9.0 + 10.0 * (cfg.mu - 0.4) + 110.0 * cfg.mu_r
        h = 0.04 * math.tan(math.radians(a))
        return sc.PourResult(cfg, np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), h, a, a, 100, False,
                             0.1, 10, 1.0, 0.0)

    monkeypatch.setattr(sc, "run_pour", fake)
    res = calibrate(PourConfig(), frictions=[0.4, 0.55, 0.7], rolling=[0.1, 0.2, 0.3])
    assert res["lab_angle_deg"] == 33.0
    assert [r["mu"] for r in res["sweep"][:3]] == [0.4, 0.55, 0.7]
    cal = res["calibrated"]
    assert cal["mu"] == 0.7
    assert cal["mu_r"] == pytest.approx((33.0 - 12.0) / 110.0, rel=1e-6)
    assert res["error_deg"]["sliding_friction_only"] == pytest.approx(12.0 - 33.0)
    assert abs(res["error_deg"]["with_rolling_resistance"]) < 1e-9
    assert cal["within_tolerance"]
    json.dumps(res)


def test_calibrate_refines_a_missed_confirmation_and_averages_seeds(monkeypatch):
    # a curved angle(mu_r) makes the straight-line interpolation miss by
    # 0.75 deg; the confirming point joins the curve and the next value is
    # inside 0.5 deg.  Seeds scatter the angle by +-0.3 deg, which the mean
    # of two repeats cancels.
    import loadshare.dem.sand_calibration as sc

    def fake(cfg, progress=None):
        a = 9.0 + 10.0 * (cfg.mu - 0.4) + 400.0 * cfg.mu_r ** 2 + 0.3 * (-1) ** cfg.seed
        h = 0.04 * math.tan(math.radians(a))
        return sc.PourResult(cfg, np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), h, a, a, 100, False,
                             0.1, 10, 1.0, 0.0)

    monkeypatch.setattr(sc, "run_pour", fake)
    res = calibrate(PourConfig(seed=2), frictions=[0.4, 0.55, 0.7], rolling=[0.1, 0.2, 0.3],
                    repeats=2, refine=2)
    cal = res["calibrated"]
    assert len(cal["checks"]) == 2
    first, second = cal["checks"]
    assert first["mu_r"] == pytest.approx(0.2 + 0.1 * (33.0 - 28.0) / 20.0, abs=0.01)
    assert abs(first["angle_eq4_deg"] - 33.0) > 0.5
    assert abs(second["angle_eq4_deg"] - 33.0) <= 0.5
    assert cal["mu_r"] == second["mu_r"] and cal["within_tolerance"]
    assert cal["repeats"] == 2 and cal["angle_eq4_std_deg"] == pytest.approx(0.6 / math.sqrt(2))
    assert [r["seed"] for r in res["sweep"] if r["stage"].startswith("check")] == [2, 3, 2, 3]
    # no refinement asked: the first confirmation stands, outside the tolerance
    once = calibrate(PourConfig(seed=2), frictions=[0.4, 0.55, 0.7], rolling=[0.1, 0.2, 0.3],
                     repeats=2, refine=0)
    assert len(once["calibrated"]["checks"]) == 1 and not once["calibrated"]["within_tolerance"]


def test_bracketed_root_interpolates_extrapolates_and_limits():
    from loadshare.dem.sand_calibration import bracketed_root

    # the closest points either side of 33 (not the first crossing of a noisy curve)
    pts = [(0.0, 7.5), (0.1, 27.8), (0.12, 34.0), (0.132, 33.7), (0.2, 46.2)]
    assert bracketed_root(pts, 33.0) == pytest.approx(0.1 + 0.032 * (33.0 - 27.8) / (33.7 - 27.8))
    # not bracketed: a secant through the two nearest, 0.1 -> 27.8 and 0.15 -> 31.3
    assert bracketed_root([(0.0, 7.5), (0.1, 27.8), (0.15, 31.3)], 33.0) == pytest.approx(
        0.15 + 0.05 * 1.7 / 3.5)
    # a far target is held within twice the tried span, never below the lower bound
    assert bracketed_root([(0.1, 20.0), (0.15, 20.5)], 33.0) == pytest.approx(0.2)
    assert bracketed_root([(0.1, 40.0), (0.15, 45.0)], 0.0) == pytest.approx(0.05)
    assert bracketed_root([(0.3, 40.0), (0.35, 45.0)], 0.0, lower=0.28) == 0.28
    # two seeds at one value are one point: the run that poured 31.3 and 42.6 deg at 0.15
    assert bracketed_root([(0.0, 7.5), (0.1, 27.8), (0.15, 31.3), (0.15, 42.6)], 33.0) == pytest.approx(
        0.1 + 0.05 * (33.0 - 27.8) / (36.95 - 27.8))
    assert bracketed_root([(0.1, 20.0)], 33.0) is None
    assert bracketed_root([(0.1, 20.0), (0.2, 20.0)], 33.0) is None


def test_calibrate_steps_beyond_a_sweep_that_does_not_bracket_the_angle(monkeypatch):
    # rolling 0.1 and 0.15 give 16 and 21 deg: the secant goes on from them (held within twice
    # the tried span), and the confirmations walk in until one is inside 0.5 deg
    import loadshare.dem.sand_calibration as sc

    def fake(cfg, progress=None):
        a = 9.0 + 10.0 * (cfg.mu - 0.4) + 400.0 * cfg.mu_r ** 2
        return sc.PourResult(cfg, np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), 0.01, a, a, 100, False,
                             0.1, 10, 1.0, 0.0)

    monkeypatch.setattr(sc, "run_pour", fake)
    res = calibrate(PourConfig(), frictions=[0.4, 0.55, 0.7], rolling=[0.1, 0.15], refine=2)
    checks = res["calibrated"]["checks"]
    assert checks[0]["mu_r"] == pytest.approx(0.27)  # secant through 0.1 and 0.15, inside 0 + 2 x 0.15
    assert [abs(c["angle_eq4_deg"] - 33.0) <= 0.5 for c in checks] == [False] * (len(checks) - 1) + [True]
    assert res["calibrated"]["within_tolerance"]
    assert res["calibrated"]["angle_eq4_deg"] == pytest.approx(33.0, abs=0.5)
