"""Contact snapshots of a tiny loaded bed, and ``loadshare dem report`` over two runs."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from loadshare.dem.sphere_slice import BallastBedConfig, simulate_ballast_bed

WHEELS = (0.025, 0.055)


def _two_wheels(t, peak=8e3, width=0.008):
    return peak * sum(np.exp(-((t - w) / width) ** 2) for w in WHEELS)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    import numba

    from dem_core.output import ContactSnapshots, write_dataset

    root = tmp_path_factory.mktemp("dem-runs")
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        cfg = BallastBedConfig(box_x_m=0.14, box_y_m=0.14, bed_depth_m=0.10,
                               grain_diameter_m=0.03, accelerometer_depth_m=0.04,
                               max_duration_s=0.08, settle_max_s=1.0, sample_rate_hz=5000)
        t = np.linspace(0.0, 0.08, 161)
        p = _two_wheels(t)
        snaps = ContactSnapshots({"peak": float(t[np.argmax(p)])}, every=5)
        ds = simulate_ballast_bed(t, p, cfg, snapshots=snaps)
    finally:
        numba.set_num_threads(threads)
    # one bed under two labels: the report's pairing and ratios, not a sand effect
    out = {}
    for label in ("clean", "sandy"):
        ds.attrs["bed"] = label
        folder = root / label
        folder.mkdir()
        write_dataset(ds, folder / "dem_result.nc")
        snaps.save(folder / "dem_contacts.nc")
        out[label] = (folder, snaps)
    return out


def test_contact_snapshots_round_trip(runs):
    from dem_core.output import read_contact_snapshots, snapshot_contacts

    folder, snaps = runs["clean"]
    ds = read_contact_snapshots(folder / "dem_contacts.nc")
    assert [str(s) for s in ds["snapshot"].values] == ["initial", "peak", "end"]
    assert ds["time"].values[0] == 0.0
    assert ds["time"].values[1] == pytest.approx(WHEELS[0], abs=1e-3)   # the first of two equal peaks
    for name, frame in snaps.frames.items():
        c = snapshot_contacts(ds, name)
        assert np.array_equal(c["i"], frame["i"]) and np.array_equal(c["j"], frame["j"])
        assert np.allclose(c["normal_force"], frame["normal_force"])
        assert np.allclose(c["position"], frame["position"])
    kinds = [str(k) for k in ds["boundary_kind"].values]
    assert kinds.count("BoxSleeper") == 1
    # the sleeper presses harder at the peak than at the load start
    b = -1 - kinds.index("BoxSleeper")
    push = {n: np.linalg.norm(snapshot_contacts(ds, n)["normal_force"][
        snapshot_contacts(ds, n)["j"] == b], axis=1).sum() for n in ("initial", "peak")}
    assert push["peak"] > 2 * push["initial"]


def test_report_of_two_runs(runs, tmp_path):
    from loadshare.commands.cli import main

    out = tmp_path / "report.html"
    js = tmp_path / "report.json"
    rc = main(["dem", "report", str(runs["clean"][0]), str(runs["sandy"][0]), "-o", str(out),
               "--json", str(js)])
    assert rc == 0
    text = out.read_text()
    assert "paper" in text and text.count("<img") >= 6
    res = json.loads(js.read_text())
    by = {r["label"]: r for r in res["runs"]}
    assert set(by) == {"clean", "sandy"}
    rows = {r["key"]: r for r in res["clean_vs_sandy"]}
    force = rows["max_contact_force"]
    assert force["clean"] == by["clean"]["under_sleeper"]["max_force_N"] > 0
    assert force["model_ratio"] == pytest.approx(1.0)
    assert force["difference"] == pytest.approx(force["model_ratio"] - force["paper_ratio"])
    for r in res["runs"]:
        assert 1 <= r["coordination"]["mean"] <= 12
        assert [s["stage"] for s in r["stages"]["stages"]] == [1, 2, 3, 4, 5, 6]
        pts = r["stages"]["points"]
        assert pts["C"] == pytest.approx(WHEELS[0], abs=1e-3)
        assert pts["E"] == pytest.approx(WHEELS[1], abs=1e-3)
    vtp = tmp_path / "report_paraview" / "clean_contact_forces_peak.vtp"
    head = vtp.read_text()[:2000]
    assert int(re.search(r'NumberOfLines="(\d+)"', head).group(1)) == by["clean"]["n_contacts"]
    for name in ('Name="fn"', 'Name="fs"', 'Name="normal_force"', 'Name="tangential_force"'):
        assert name in vtp.read_text()


def test_report_of_a_run_without_contacts(runs, tmp_path, capsys):
    import shutil

    from loadshare.commands.cli import main

    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(runs["clean"][0] / "dem_result.nc", bare)
    out = tmp_path / "r.html"
    assert main(["dem", "report", str(bare), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "dem_contacts.nc" in err and len(err.splitlines()) == 1
    assert not out.exists()
