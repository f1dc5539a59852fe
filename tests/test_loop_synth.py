"""The loop on synthetic campaigns whose effects are not declared.

Campaigns are small (3-4 passages, a locomotive and one or two loaded
wagons) and every one goes the way of field data: written in the field
format, ingested, its passages (axle times, loads) found from the logs, then
the loop.  No true load or axle time reaches the loop.  Tolerances are
stated per test.  These runs take about 20-60 s each on a busy two-core
machine.
"""
import numpy as np
import pytest

from loadshare.ingest.campaign_file import opened_campaign
from loadshare.loop import run_loop

synth = pytest.importorskip("loadshare.synth.generate")
from loadshare.synth.config import SynthConfig  # noqa: E402

pytestmark = pytest.mark.slow


def campaign(section, effects, seed, n_passages=4, n_wagons=2):
    cfg = SynthConfig.preset(section, n_passages=n_passages, n_wagons=n_wagons, seed=seed, effects=effects)
    return synth.generate(cfg)


def loop(res, folder):
    """synth -> field-format folder -> ingest and passages from the data -> loop."""
    from loadshare.synth.writer import write_campaign

    write_campaign(res, folder / "camp")
    with opened_campaign(folder / "camp") as tree:
        r = run_loop(tree)
    return r, r.to_json()


@pytest.mark.parametrize("section,seed", [
    ("clean", 21),
    ("sandy", 22)])
def test_controls_accept_nothing(section, seed, tmp_path):
    r, j = loop(campaign(section, [], seed), tmp_path)
    assert j["accepted"] == []
    # no place stands out: at most a statement about the whole record
    assert all(u["where"] == {} for u in j["unexplained"])
    assert j["rmse_after_mm"] < 3 * j["noise_floor_mm"]


def test_voided_sleeper_and_its_true_load(tmp_path):
    res = campaign("clean", [{"effect": "voided_sleeper", "sleeper": "3", "gap_mm": 0.5}], 23)
    r, j = loop(res, tmp_path)
    assert [(a["effect"], a["where"]) for a in j["accepted"]] == [("voided_sleeper", {"sleeper": "3", "side": "both"})]
    assert j["accepted"][0]["params"]["gap_mm"] == pytest.approx(0.5, rel=0.05)
    # through the field path (estimated axle times and loads) some 2.3 x the
    # noise floor is left: the dynamic wheel load is not in the model
    assert j["rmse_after_mm"] < 3.0 * j["noise_floor_mm"]
    assert j["rmse_before_mm"] > 5 * j["rmse_after_mm"]
    # corrected ratios (reactions) approach the truth; the displacements overstate sleeper 3
    true = np.array(res.truth["single_axle"]["by_sleeper"]["3"]["eq2_pct"])
    sh = j["sharing"]["single_axle"]["by_sleeper"]["3"]
    assert np.max(np.abs(np.array(sh["corrected_pct"]) - true)) < 1.0
    assert abs(sh["displacement_pct"][2] - true[2]) > 3.0


@pytest.mark.parametrize("effect,where,key,value,tol", [
    ({"effect": "time_offset", "module": "modB", "offset_ms": 4.0}, {"stream": "modB"}, "offset_ms", 4.0, 0.2),
    ({"effect": "channel_gain", "channel": "CDC3", "factor": 1.1}, {"channel": "CDC3"}, "gain", 1.1, 0.01),
    # one soft sleeper, not the per-sleeper profile that holds it (S2 at 0.53, the others within
    # 0.4 % of 1): the profile's six other factors do not carry their weight
    ({"effect": "support_stiffness", "sleeper": "2", "factor": 0.5}, {"sleeper": "2"},
     "ballast_stiffness_ratio", 0.5, 0.04),
    ({"effect": "lateral_imbalance", "fraction": 0.6}, {}, "imbalance_fraction", 0.2, 0.01),
])
def test_one_effect_at_a_time(effect, where, key, value, tol, tmp_path):
    res = campaign("clean", [effect], 24, n_passages=3, n_wagons=1)
    r, j = loop(res, tmp_path)
    if "stream" in where:
        # ingest names the streams by rate; the generator's module is the one holding these channels
        mod = {c.name for c in res.channels if c.module == where["stream"]}
        where = {"stream": next(c.stream for c in r.data.channels if c.name in mod)}
    assert [(a["effect"], a["where"]) for a in j["accepted"]] == [(effect["effect"], where)]
    assert j["accepted"][0]["params"][key] == pytest.approx(value, abs=tol)
    clocks = j["clocks"]
    assert clocks["reference"]["channels"] == ["CPL4", "CPR4"]
    # the accelerometers log on a clock of their own (modC), which no effect moved
    assert len(clocks["accelerometers"]) == 2
    for a in clocks["accelerometers"]:
        assert a["range_ms"][0] <= 0.0 <= a["range_ms"][1] and not a["significant"], a
    if effect["effect"] == "time_offset":
        # referred to the rail-seat load clock (the loads log in modA): modB's files run 4 ms late,
        # modA's agree with it, within the range the unknown support damping leaves
        for f in clocks["files"]:
            expect = 4.0 if "modB" in f["file"] else 0.0
            lo, hi = f["range_ms"]
            assert lo <= expect <= hi and hi - lo < 3.0, f
            assert f["significant"] == (expect != 0.0), f
        lo, hi = j["accepted"][0]["against_rail_seat_load_clock"]["range_ms"]
        assert lo <= 4.0 <= hi
    else:
        assert not any(f["significant"] for f in clocks["files"])
    # the field path (estimated axle times and loads) leaves about 3 x the noise floor
    assert j["rmse_after_mm"] < 4.0 * j["noise_floor_mm"]


def test_an_accelerometer_clock_is_referred_to_the_rail_seat_load(tmp_path):
    """The accelerometers' module logs 6 ms late.  No displacement log moved,
    so the loop accepts nothing; the clocks refer each accelerometer to the
    rail-seat load clock through the sleeper's modelled acceleration, with
    its chain's high-pass (0.35 Hz in the generator) fitted, not assumed."""
    res = campaign("clean", [{"effect": "time_offset", "module": "modC", "offset_ms": 6.0}], 24,
                   n_passages=3, n_wagons=1)
    r, j = loop(res, tmp_path)
    assert j["accepted"] == []
    acc = j["clocks"]["accelerometers"]
    assert {a["channel"] for a in acc} == {"CBA4L", "CBA4R"}
    for a in acc:
        lo, hi = a["range_ms"]
        assert lo <= 6.0 <= hi and a["significant"], a
        assert abs(a["offset_ms"] - 6.0) < 2.5, a
        assert 0.0 < a["high_pass_hz"] <= 1.0


def test_a_pair_of_effects(tmp_path):
    res = campaign("sandy", [{"effect": "voided_sleeper", "sleeper": "5", "gap_mm": 0.3},
                             {"effect": "transducer_drift", "channel": "SDL2", "rate_mm_per_h": 2.0}], 25)
    r, j = loop(res, tmp_path)
    found = {a["effect"]: a for a in j["accepted"]}
    assert set(found) == {"voided_sleeper", "transducer_drift"}
    assert found["voided_sleeper"]["where"] == {"sleeper": "5", "side": "both"}
    assert found["voided_sleeper"]["params"]["gap_mm"] == pytest.approx(0.3, rel=0.08)
    assert found["transducer_drift"]["where"] == {"channel": "SDL2"}
    assert found["transducer_drift"]["params"]["drift_mm_per_h"] == pytest.approx(2.0, rel=0.05)


def test_one_sided_void_is_named_on_its_side(tmp_path):
    """A form the old library lacked: the gap under the left half only."""
    res = campaign("clean", [{"effect": "voided_sleeper", "sleeper": "4", "gap_mm": 0.3, "side": "L"}], 28,
                   n_passages=3, n_wagons=1)
    r, j = loop(res, tmp_path)
    assert [(a["effect"], a["where"]) for a in j["accepted"]][:1] == [("voided_sleeper", {"sleeper": "4", "side": "L"})]
    assert len(j["accepted"]) <= 2
    assert j["rmse_after_mm"] < 0.3 * j["rmse_before_mm"]


def test_a_stiffness_wave_beyond_the_instrumented_sleepers(tmp_path):
    """A sinusoidal ballast stiffness runs on past both ends of the instrumented
    zone: the wave takes it, with its wavelength, amplitude and phase, and the
    unmeasured sleepers' support with it (the per-sleeper profile with one
    neighbour beyond each end left 4.1 x the noise floor on the six-passage
    campaign of benchmarks/loop_table.py, the wave 1.5 x)."""
    res = campaign("clean", [{"effect": "support_stiffness", "profile": "sinusoidal", "amplitude": 0.35,
                              "wavelength_m": 3.0, "phase_deg": 30.0}], 9, n_passages=3, n_wagons=1)
    r, j = loop(res, tmp_path)
    assert [(a["effect"], a["where"]) for a in j["accepted"]] == [("support_stiffness", {"profile": "wave"})]
    p = j["accepted"][0]["params"]
    assert p["wavelength_m"] == pytest.approx(3.0, rel=0.02)
    assert p["amplitude"] == pytest.approx(0.35, abs=0.03)
    assert p["phase_rad_at_x0"] == pytest.approx(np.deg2rad(30.0), abs=0.1)
    errs = [np.max(np.abs(np.array(sh["corrected_pct"])
                          - np.array(res.truth["single_axle"]["by_sleeper"][lab]["eq2_pct"])))
            for lab, sh in j["sharing"]["single_axle"]["by_sleeper"].items()]
    # measured 0.03 pp and 1.65 x (the per-sleeper profile: up to 4.5 pp and 6 x)
    assert max(errs) < 0.5
    assert j["rmse_after_effects_mm"] < 2.5 * j["noise_floor_mm"]


def test_a_stiffness_gradient_is_one_effect(tmp_path):
    """A ballast stiffness rising steadily along the track (6 % per metre) is
    the gradient, one parameter, and nothing else."""
    res = campaign("sandy", [{"effect": "support_stiffness", "profile": "linear", "gradient_per_m": -0.06}], 27,
                   n_passages=3, n_wagons=1)
    r, j = loop(res, tmp_path)
    assert [(a["effect"], a["where"]) for a in j["accepted"]] == [("support_stiffness", {})]
    assert j["accepted"][0]["params"]["ballast_gradient_per_m"] == pytest.approx(-0.06, abs=0.005)
    assert j["rmse_after_effects_mm"] < 1.5 * j["noise_floor_mm"]


def test_a_stiffness_step_is_placed_between_its_sleepers(tmp_path):
    """The ballast 1.5 times stiffer from sleeper 3 on (a transition, here
    planted sleeper by sleeper and not as the library's smooth step): the
    step lies between sleepers 2 and 3 with the ratio of the two sides."""
    res = campaign("clean", [{"effect": "support_stiffness", "factors": {str(k): 1.5 for k in range(3, 21)}}], 28,
                   n_passages=3, n_wagons=1)
    r, j = loop(res, tmp_path)
    assert [(a["effect"], a["where"]) for a in j["accepted"]] == [("support_stiffness", {"profile": "step"})]
    p = j["accepted"][0]["params"]
    # sleepers are numbered towards -x: sleepers 1-2 lie beyond the step
    assert -1.2 < p["x_step_m"] < -0.6
    assert p["ballast_ratio_beyond_step"] == pytest.approx(1 / 1.5, rel=0.05)
    assert j["rmse_after_effects_mm"] < 2.0 * j["noise_floor_mm"]


def test_wheel_flat_is_located_not_explained(tmp_path):
    # axle 7 of the train is the second axle of the first wagon
    r, j = loop(campaign("clean", [{"effect": "wheel_flat", "axle": 7}], 26), tmp_path)
    assert j["accepted"] == []
    axles = [u["where"] for u in j["unexplained"] if "axle" in u["where"]]
    assert axles == [{"vehicle": 1, "vehicle_type": "C70E", "axle": 1}]
    # the accelerometers and rail-seat loads point to the same axle
    flat = [u for u in j["unexplained"] if "axle" in u["where"]][0]
    assert flat["impacts"]["share_of_impact_energy"] > 0.8
    assert "explains the data" not in j["verdict"]


def test_whole_way_through_the_field_format(tmp_path):
    """synth -> field-format folder -> ``loadshare loop FOLDER --json --report``
    (ingest, passage detection with estimated axle times and loads, loop)."""
    import json

    from loadshare.commands.cli import main
    from loadshare.synth.writer import write_campaign

    res = campaign("clean", [{"effect": "voided_sleeper", "sleeper": "4", "gap_mm": 0.5}], 27, n_passages=3,
                   n_wagons=1)
    write_campaign(res, tmp_path / "camp")
    out, page = tmp_path / "loop.json", tmp_path / "loop.html"
    assert main(["loop", str(tmp_path / "camp"), "--json", str(out), "--report", str(page)]) == 0
    j = json.loads(out.read_text())
    assert [(a["effect"], a["where"]) for a in j["accepted"]] == [("voided_sleeper", {"sleeper": "4", "side": "both"})]
    assert j["accepted"][0]["params"]["gap_mm"] == pytest.approx(0.5, rel=0.1)
    assert j["rmse_after_mm"] < 0.2 * j["rmse_before_mm"]
    assert "data:image/png;base64," in page.read_text()


def test_loads_are_refined_again_after_a_void_is_accepted(tmp_path):
    """The axle loads are estimated on the track without the void; with the
    void accepted they are refined again until they settle.  Refined once,
    they left 2-3.5 um RMS on every sleeper, nearly as much at sleeper 1 as beside
    the void, which a per-sleeper stiffness profile of ratios 0.99-1.004
    then took (10 passages of this campaign)."""
    res = campaign("clean", [{"effect": "voided_sleeper", "sleeper": "4", "gap_mm": 0.5}], 5, n_passages=6)
    r, j = loop(res, tmp_path)
    assert [(a["effect"], a["where"]) for a in j["accepted"]] == [("voided_sleeper", {"sleeper": "4", "side": "both"})]
    assert j["accepted"][0]["params"]["gap_mm"] == pytest.approx(0.5, rel=0.02)
    assert j["rmse_after_effects_mm"] < 1.7 * j["noise_floor_mm"]


def test_a_drift_that_rises_and_falls_back_is_a_smooth_drift(tmp_path):
    """A transducer following a temperature cycle (the generator's ``cycle``
    drift: a sine of one hour, six passages over 26 min, so it rises and
    comes back) is neither straight nor settling.  The loop names it where
    it is, as the smooth (Legendre) drift, with the range it spans over the
    campaign.  (Over four passages the same drift is not told by the
    cross-validation: holding out the first and the last passage asks a
    polynomial to extrapolate.)"""
    from loadshare.synth.effects import drift_signal

    rate = 0.5 / 3600.0  # mm/s
    res = campaign("clean", [{"effect": "transducer_drift", "channel": "CDC3", "rate_mm_per_h": 0.5,
                              "kind": "cycle", "period_s": 3600.0}], 26, n_passages=6)
    r, j = loop(res, tmp_path)
    assert [(a["effect"], a["where"]) for a in j["accepted"]] == [
        ("transducer_drift", {"channel": "CDC3", "form": "legendre3"})]
    t = np.linspace(r.model.t_first, r.model.t_last, 400)
    d = drift_signal(t, rate, "cycle", None, period_s=3600.0)
    assert j["accepted"][0]["params"]["range_mm"] == pytest.approx(np.ptp(d), rel=0.15)
    assert j["rmse_after_mm"] < 2.0 * j["noise_floor_mm"]
