"""The train finder's pieces against known answers: kinematics, axle detection, consist alignment.

Signatures here are built from the Winkler line, or from a Gaussian (a shape
the detector does not assume), with axle layouts from the consist grammar,
so the right answer is known exactly.
"""
import numpy as np
import pytest

from loadshare.passages.axles import Kinematics, detect_axles, fit_kinematics_to_axles, signature, winkler_line
from loadshare.ingest.consist import Vehicle, axle_layout, parse_consist
from loadshare.passages.consist_alignment import align, consist_text

VEH = {
    "DF4": Vehicle("DF4", (0.0, 1.8, 3.6, 11.9, 13.7, 15.5), 225.6e3, 2.5, 20.5),
    "C70E": Vehicle("C70E", (0.0, 1.83, 9.21, 11.04), 225.6e3, 1.468, 13.976),
    "X6": Vehicle("X6", (0.0, 1.75, 3.5, 12.0, 13.75, 15.5), 250e3, 1.5, 19.0),
}


def layout(text):
    return axle_layout(parse_consist(text, VEH), VEH)


def test_consist_text_compresses_runs():
    assert consist_text(["DF4", "DF4", "C70E", "X6", "X6", "DF4"]) == "DF4*2+C70E+X6*2+DF4"


@pytest.mark.parametrize("text", ["DF4*2+C70E*6", "DF4+C70E*3+X6*2", "DF4*3+C70E*2+X6+C70E*2+DF4",
                                  "DF4+X6*4", "C70E*5+DF4"])
def test_alignment_recovers_any_sequence_of_types(text):
    lay = layout(text)
    rng = np.random.default_rng(1)
    s = lay.relative_to_first_axle() * 1.015 + rng.normal(0, 0.03, lay.n_axles)  # 1.5 % speed error
    amp = np.where(rng.uniform(size=s.size) < 0.4, 0.26, 1.0)  # empty and loaded axles
    al = align(s, amp, VEH)
    assert consist_text(al.vehicles) == text
    assert al.n_missed == 0 and al.unexplained == []


def test_alignment_leaves_small_side_lobes_out_and_reports_big_leftovers():
    lay = layout("DF4+C70E*3")
    s = lay.relative_to_first_axle()
    xi = np.sort(np.concatenate([s, [s[3] + 0.9]]))
    amp = np.ones(xi.size)
    amp[np.searchsorted(xi, s[3] + 0.9)] = 0.05  # a deconvolution side lobe
    al = align(xi, amp, VEH)
    assert consist_text(al.vehicles) == "DF4+C70E*3" and len(al.unexplained) == 1
    # an axle that no vehicle type has: it is left over, never absorbed silently
    xi2 = np.sort(np.concatenate([s, [s[-1] + 6.0]]))
    al2 = align(xi2, np.ones(xi2.size), VEH)
    assert al2.unexplained or al2.n_missed or consist_text(al2.vehicles) != "DF4+C70E*3"


def test_kinematics_inverse_and_acceleration():
    kin = Kinematics((0.0, 12.0, 0.5 * 0.4), 10.0)  # 12 m/s at t = 10 s, 0.4 m/s^2
    t = np.linspace(5, 15, 11)
    assert np.allclose(kin.t_of(kin.x(t), 4.0, 16.0), t, atol=1e-6)
    assert kin.accel_mps2 == pytest.approx(0.4)
    assert kin.v(12.0) == pytest.approx(12.8)


def test_kinematics_degree_is_chosen_by_the_data():
    s = layout("DF4+C70E*6").relative_to_first_axle()
    v0, a = 12.0, -0.3
    t_brake = (v0 - np.sqrt(v0 ** 2 + 2 * a * s)) / -a  # X(t) = v0 t + a t^2 / 2 = s
    k2 = fit_kinematics_to_axles(t_brake, s, max_degree=3)
    assert len(k2.c) == 3 and k2.accel_mps2 == pytest.approx(a, rel=1e-3)
    t_const = s / v0
    k1 = fit_kinematics_to_axles(t_const, s, max_degree=3)
    assert len(k1.c) == 2 and k1.v(0.0) == pytest.approx(v0)


@pytest.mark.parametrize("shape", ["winkler", "gaussian"])
def test_detection_finds_empty_axles_between_loaded_ones(shape):
    lay = layout("DF4*2+C70E*4")
    s = lay.relative_to_first_axle() + 10.0
    A = np.ones(s.size)
    A[lay.vehicle_index >= 3] = 0.26  # the last two wagons are empty
    h = 0.1
    grid = np.arange(0, s[-1] + 10, h)
    z = grid[:, None] - s[None, :]
    g = winkler_line(z, 1.3) if shape == "winkler" else np.exp(-0.5 * (z / 0.7) ** 2)
    rng = np.random.default_rng(0)
    f = g @ A * 1e-3 + rng.normal(0, 3e-6, grid.size)
    cand = detect_axles(grid, f, 3e-6, h_m=h, min_spacing_m=1.8)
    d = np.abs(cand.xi_m[:, None] - s[None, :])
    near = d.argmin(axis=0)
    # every axle found near where it is (the template fit on the sensors refines it later)
    assert np.max(d.min(axis=0)) < (0.1 if shape == "winkler" else 0.3)
    extra = np.setdiff1d(np.arange(cand.xi_m.size), near)
    assert np.all(cand.amp[extra] < 0.15 * cand.amp.max())  # what else is found is small
    if shape == "winkler":
        assert extra.size == 0
    al = align(cand.xi_m, cand.amp, VEH)
    assert consist_text(al.vehicles) == "DF4*2+C70E*4" and al.n_missed == 0
    amp = cand.amp[near]
    empty = amp[lay.vehicle_index >= 3].mean() / amp[lay.vehicle_index < 2].mean()
    assert empty == pytest.approx(0.26, abs=0.06)


def test_signature_puts_every_sensor_on_one_track_coordinate():
    kin = Kinematics((0.0, 10.0), 0.0)
    t = np.linspace(-1, 3, 4001)
    dx = np.array([-0.6, 0.0, 0.6])
    # the same bump passes each sensor at its own time
    W = np.column_stack([np.exp(-0.5 * ((kin.x(t) - d - 5.0) / 0.5) ** 2) for d in dx])
    grid, f, _ = signature(t, W, dx, kin, h_m=0.05)
    assert grid[np.argmax(f)] == pytest.approx(5.0, abs=0.05)
    assert np.max(f) == pytest.approx(1.0, abs=0.01)


# --------------------------------------------------------------------------- through the field path


def _campaign(tmp_path, consists, **kw):
    import warnings

    import data_schema
    from loadshare.ingest.campaign_writer import ingest_campaign
    from loadshare.synth import SynthConfig, generate, write_campaign

    cfg = SynthConfig.preset("sandy", n_passages=len(consists), seed=7, consists=consists, track={"n_sleepers": 21},
                             write_passages=False, passage_interval_s=30.0, n_jobs=1, **kw)
    folder = tmp_path / "c"
    write_campaign(generate(cfg), folder)
    return folder, cfg


def test_found_from_files_braking_double_headed_mixed_train(tmp_path):
    """Files -> ingest -> passages from the data: two locomotives, both wagon types, empties, braking."""
    import json
    import warnings

    import data_schema
    from loadshare.ingest.campaign_writer import ingest_campaign
    from loadshare.passages.finder import find_passages

    folder, _ = _campaign(tmp_path, ["DF4*2+C70E*2+X6"], accel_fraction=1.0, brake_fraction=1.0,
                          load_mix=1.0)
    truth = json.loads((tmp_path / "c.truth.json").read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ingest_campaign(folder, tmp_path / "c.nc", progress=False)
    with data_schema.open_campaign(tmp_path / "c.nc") as tree:
        (p,) = find_passages(tree)
    tp = truth["passages"][0]
    assert p.consist == tp["consist"] == "DF4*2+C70E*2+X6" and p.status == "ok"
    assert p.direction == tp["direction"]
    T = np.column_stack([tp["axle_times_s"][lab] for lab in p.sleepers])
    assert np.max(np.abs(T - p.axle_time_s)) < 2e-3
    assert p.accel_mps2 == pytest.approx(tp["accel_mps2"], abs=0.05) and p.accel_mps2 < 0
    # wagons told loaded or empty from the data
    lay = p.layout
    est = [p.axle_load_N[lay.vehicle_index == v].mean() / lay.load_N[lay.vehicle_index == v][0] > 0.6
           for v in range(len(lay.vehicle))]
    assert est == [bool(v) for v in tp["vehicle_loaded"]]


def test_a_vehicle_the_manifest_lacks_is_flagged_not_misassigned(tmp_path):
    """A six-axle wagon in a campaign whose manifest declares only DF4 and C70E: the passage is
    flagged by name, warned about and never forced into the known types."""
    import re
    import warnings

    import data_schema
    from loadshare.errors import DataQualityWarning
    from loadshare.ingest.campaign_writer import ingest_campaign
    from loadshare.passages.finder import find_passages

    folder, _ = _campaign(tmp_path, ["DF4+X6*2+C70E", "DF4+C70E*3"])
    toml = (folder / "campaign.toml").read_text()
    toml = re.sub(r"(?ms)^\[vehicles\.X6\]\n.*?(?=^\[|\Z)", "", toml)
    (folder / "campaign.toml").write_text(toml)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ingest_campaign(folder, tmp_path / "c.nc", progress=False)
    with data_schema.open_campaign(tmp_path / "c.nc") as tree:
        with pytest.warns(DataQualityWarning, match=r"P01 \(.*s\).*do not explain"):
            ps = find_passages(tree)
    assert [p.status for p in ps] == ["unexplained", "ok"]
    assert ps[1].consist == "DF4+C70E*3"


def test_a_passage_left_out_before_any_hint_is_analysed_again_with_the_campaigns(tmp_path, monkeypatch):
    """The first passages are analysed before the campaign has shown its
    influence line; one the vehicles did not explain then is analysed again
    with the line of every passage they did explain, and the warning that it
    was left out of the ratios is not given when the second look explains it.
    (Here the first look is made to fail; on a campaign whose first five
    trains ring, the development set's continuous-log campaign without its
    crew's list, five of six passages stayed out of the ratios.)"""
    import warnings

    import data_schema
    from loadshare.errors import DataQualityWarning
    from loadshare.ingest.campaign_writer import ingest_campaign
    from loadshare.passages import finder

    folder, _ = _campaign(tmp_path, ["DF4+C70E*2", "DF4+C70E*3"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ingest_campaign(folder, tmp_path / "c.nc", progress=False)
    real = finder.analyse_window
    hints = []

    def first_look_fails(*a, **kw):
        p = real(*a, **kw)
        hints.append((kw.get("passage_id"), kw.get("beta_hint")))
        if kw.get("passage_id") == "P01" and kw.get("beta_hint") is None:
            p.status = "unexplained"
            msg = f"passage P01 ({p.t_start_s:.1f}-{p.t_end_s:.1f} s): the manifest's vehicles do not explain " \
                  "the axles found (made to fail); left out of the ratios"
            warnings.warn(msg, DataQualityWarning)
            p.notes.append(msg)
        return p

    monkeypatch.setattr(finder, "analyse_window", first_look_fails)
    with data_schema.open_campaign(tmp_path / "c.nc") as tree:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ps = finder.find_passages(tree)
    assert [p.status for p in ps] == ["ok", "ok"]
    assert [p.consist for p in ps] == ["DF4+C70E*2", "DF4+C70E*3"]
    assert not any("do not explain" in str(w.message) for w in caught)
    assert not any("do not explain" in n for n in ps[0].notes)
    # the second look at P01 used the line P02 showed
    assert hints[-1][0] == "P01" and hints[-1][1] == pytest.approx(ps[1].beta_per_m)
