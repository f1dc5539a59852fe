"""Ingest round trips: values in SI, layout, streams, merging, quality, CLI."""
import hashlib
import warnings

import numpy as np
import pytest

import data_schema
from campaign_builders import cli_main, make_campaign, raw_signal, si_signal, write_csv_log, write_tdms_log
from loadshare.consist import axle_layout
from loadshare.errors import DataQualityWarning
from loadshare.ingest import ingest_campaign
from loadshare.manifest import read_manifest


def _ingest(folder, out, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ingest_campaign(folder, out, **kw)
    return data_schema.open_campaign(out), [str(x.message) for x in w if issubclass(x.category, DataQualityWarning)]


@pytest.mark.parametrize("fmt", ["csv", "tdms", "mixed"])
def test_values_are_calibrated_si(tmp_path, fmt):
    folder = make_campaign(tmp_path, fmt=fmt)
    tree, warned = _ingest(folder, tmp_path / "c.nc")
    assert warned == []
    assert data_schema.validate(tree) == []
    for ch in ("SDL1", "SDC1", "SDR1", "ACC4", "LOAD4"):
        da = data_schema.signal(tree, ch)
        t = da["time"].values
        expected = si_signal(ch, t)
        np.testing.assert_allclose(da.values, expected, rtol=2e-6, atol=1e-7 * np.abs(expected).max())
        assert da.dtype == np.float32 and t.dtype == np.float64
    # physical checks of the conversions: 1.5 mm amplitude, 0.3 g, 50 +- 20 kN
    assert np.nanmax(data_schema.signal(tree, "SDL1").values) == pytest.approx(1.5e-3, rel=1e-3)
    assert np.nanmax(data_schema.signal(tree, "SDR1").values) == pytest.approx(1.5e-3, rel=1e-3)
    assert np.nanmax(data_schema.signal(tree, "ACC4").values) == pytest.approx(0.3 * 9.80665, rel=1e-3)
    assert np.nanmax(data_schema.signal(tree, "LOAD4").values) == pytest.approx(70e3, rel=1e-3)
    sig = tree["signals"]
    assert {n: float(g.attrs["sample_rate_hz"]) for n, g in sig.children.items()} == \
        {"rate_2000hz": 2000.0, "rate_5000hz": 5000.0}
    assert sig["rate_2000hz"].ds.sizes["time"] == 2000
    acc = sig["rate_5000hz"].ds["ACC4"]
    assert acc.attrs["units"] == "m s-2" and acc.attrs["quantity"] == "acceleration"
    assert acc.attrs["depth_m"] == pytest.approx(0.2) and "sleeper 4" in acc.attrs["long_name"]
    assert sig["rate_5000hz"].ds["time"].attrs["units"] == "seconds since 2021-06-14T10:22:03Z"
    assert sig["rate_5000hz"].ds["time"].attrs["standard_name"] == "time"


def test_metadata_provenance_and_untouched_inputs(tmp_path):
    folder = make_campaign(tmp_path)
    before = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*") if p.is_file()}
    tree, _ = _ingest(folder, tmp_path / "c.nc")
    a = tree.attrs
    assert a["Conventions"] == "CF-1.10" and a["campaign_id"] == "T-001" and a["section"] == "sandy"
    assert a["track_sleeper_spacing_m"] == 0.6 and a["track_gauge_m"] == 1.435
    assert '"crew_lead": "kept as metadata"' in a["manifest_json"]
    prov = tree["provenance"].ds
    got = {str(p): str(h) for p, h in zip(prov["path"].values, prov["sha256"].values)}
    assert got == {p.relative_to(folder).as_posix(): h for p, h in before.items()}
    after = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*") if p.is_file()}
    assert after == before
    sf = data_schema.sensors_frame(tree)
    assert list(sf.index) == ["SDL1", "SDC1", "SDR1", "ACC4", "LOAD4"]
    assert sf.loc["SDC1", "gain"] == 2.0 and sf.loc["SDR1", "raw_unit"] == "um"
    assert (sf["status"] == "ok").all() and (sf["missing_fraction"] == 0).all()
    veh = data_schema.vehicles(tree)
    assert veh["C70E"]["axle_positions_m"] == (0.0, 1.83, 9.21, 11.04)
    assert veh["DF4"]["axle_load_N"] == pytest.approx(225.6e3)


def test_crew_passages_with_axle_layout(tmp_path):
    folder = make_campaign(tmp_path)
    tree, _ = _ingest(folder, tmp_path / "c.nc")
    pf = data_schema.passages_frame(tree)
    assert list(pf.index) == ["P1", "P2"]
    assert list(pf["direction"]) == [1, -1] and list(pf["source"]) == ["crew", "crew"]
    assert pf.loc["P1", "speed_kmh_crew"] == 60 and np.isnan(pf.loc["P2", "speed_kmh_crew"])
    m = read_manifest(folder)
    lay = axle_layout(["DF4", "C70E", "C70E"], m.vehicles)
    off = tree["passages"].ds["axle_offset_m"].values[0]
    np.testing.assert_allclose(off[: lay.n_axles], lay.relative_to_first_axle())
    assert np.isnan(off[lay.n_axles:]).all() and lay.n_axles == 14
    assert list(tree["passages"].ds["sleeper_label"].values) == ["1", "4"]


def test_small_blocks_and_chunks_give_the_same_file(tmp_path):
    folder = make_campaign(tmp_path)
    a, _ = _ingest(folder, tmp_path / "a.nc")
    b, _ = _ingest(folder, tmp_path / "b.nc", block_bytes=1000, chunk_samples=333, compress=1)
    for ch in ("SDL1", "ACC4"):
        np.testing.assert_array_equal(data_schema.signal(a, ch).values, data_schema.signal(b, ch).values)
        np.testing.assert_array_equal(data_schema.signal(a, ch)["time"].values,
                                      data_schema.signal(b, ch)["time"].values)


def test_files_of_a_stream_concatenate_with_gap_and_merge_overlap(tmp_path):
    folder = make_campaign(tmp_path)
    chans = ("SDL1", "SDC1", "SDR1")
    # a later file after a 0.5 s gap, and one that overlaps disp.csv and agrees
    t2 = 1.5 + np.arange(600) / 2000.0
    write_csv_log(folder / "data" / "disp_b.csv", t2, {c: raw_signal(c, t2) for c in chans})
    t3 = 0.8 + np.arange(800) / 2000.0  # 0.8 .. 1.1995 s: 400 samples shared
    cols = {c: raw_signal(c, t3) for c in chans}
    write_csv_log(folder / "data" / "disp_a2.csv", t3, cols, missing={"SDL1": slice(500, 520)})
    # and holes in disp.csv that the overlapping file fills
    t1 = np.arange(2000) / 2000.0
    write_csv_log(folder / "data" / "disp.csv", t1, {c: raw_signal(c, t1) for c in chans},
                  missing={"SDL1": slice(1700, 1710)})
    tree, _ = _ingest(folder, tmp_path / "c.nc")
    da = data_schema.signal(tree, "SDL1")
    t = da["time"].values
    assert t.size == 2000 + 400 + 600  # no duplicates
    assert np.all(np.diff(t) > 0)
    expected_t = np.concatenate([t1, t3[400:], t2])
    np.testing.assert_allclose(t, expected_t, atol=1e-9)
    hole = np.zeros(t.size, dtype=bool)
    hole[2000 + 100: 2000 + 120] = True  # disp_a2's own hole, beyond disp.csv: stays missing
    assert np.array_equal(np.isnan(da.values), hole)
    np.testing.assert_allclose(da.values[~hole], si_signal("SDL1", expected_t)[~hole], rtol=2e-6, atol=1e-9)
    assert np.isfinite(da.values[1700:1710]).all()  # filled from the overlapping file
    q = tree["quality"].ds
    kinds = list(q["kind"].values)
    assert "file_gap" in kinds
    i = kinds.index("file_gap")
    assert q["t_start_s"].values[i] == pytest.approx(1.1995) and q["t_end_s"].values[i] == pytest.approx(1.5)
    files = tree["signals/rate_2000hz"].attrs["files"].split(",")
    assert files == ["data/disp.csv", "data/disp_a2.csv", "data/disp_b.csv"]


def test_dead_gap_and_ignored_channels_are_kept_and_warned(tmp_path):
    folder = make_campaign(tmp_path, sensors=[
        "SDL1,displacement,mm,1,0,-0.75,L,,1,0",
        "SDC1,displacement,mm,1,0,0,C,,1,0",
        "SDR1,displacement,mm,1,0,0.75,R,,1,0",
        "ACC4,acceleration,g,4,-1.8,0,C,0.2,1,0",
        "LOAD4,rail_seat_load,kN,4,-1.8,-0.75,L,,1,0",
    ])
    t = np.arange(2000) / 2000.0
    write_csv_log(folder / "data" / "disp.csv", t,
                  {"SDL1": raw_signal("SDL1", t), "SDC1": np.full(t.size, 0.25), "SDR1": np.full(t.size, np.nan),
                   "SPARE": t}, missing={"SDL1": slice(600, 1000)}, fmt="{:.6f}")
    tree, warned = _ingest(folder, tmp_path / "c.nc", gap_s=0.1)
    assert any("SPARE" in w and "ignored" in w for w in warned)
    assert any("SDC1" in w and "dead" in w and "constant" in w for w in warned)
    assert any("SDR1" in w and "dead" in w and "missing" in w for w in warned)
    assert any("SDL1" in w and "gap" in w for w in warned)
    sf = data_schema.sensors_frame(tree)
    assert sf.loc["SDC1", "status"] == "dead" and sf.loc["SDR1", "status"] == "dead"
    assert sf.loc["SDL1", "status"] == "ok"
    assert sf.loc["SDL1", "missing_fraction"] == pytest.approx(400 / 2000)
    assert sf.loc["SDR1", "missing_fraction"] == 1.0
    # missing samples stay missing: never interpolated
    assert np.isnan(data_schema.signal(tree, "SDL1").values[600:1000]).all()
    assert "SPARE" not in tree["signals/rate_2000hz"].ds
    q = tree["quality"].ds
    rows = [(str(c), str(k)) for c, k in zip(q["channel"].values, q["kind"].values)]
    assert ("SDL1", "gap") in rows and ("SDC1", "dead") in rows and ("SPARE", "ignored_channel") in rows
    i = rows.index(("SDL1", "gap"))
    assert q["t_start_s"].values[i] == pytest.approx(0.3) and q["t_end_s"].values[i] == pytest.approx(0.4995)
    assert data_schema.validate(tree) == []
    from loadshare.commands.info import summary
    text = summary(tree)
    assert "long gaps (1)" in text and "0.300 .. 0.499 s" in text and "400 missing samples" in text
    assert " dead " in text and "20.00%" in text


def test_tdms_with_offset_start_and_two_groups(tmp_path):
    folder = make_campaign(tmp_path, fmt="tdms")
    (folder / "data" / "acc.tdms").unlink()
    ta = 0.25 + np.arange(2500) / 5000.0
    write_tdms_log(folder / "data" / "acc.tdms", {
        "module1": {"ACC4": (raw_signal("ACC4", ta), 0.25, 1 / 5000)},
        "module2": {"LOAD4": (raw_signal("LOAD4", ta), 0.25, 1 / 5000)},
    })
    tree, _ = _ingest(folder, tmp_path / "c.nc")
    da = data_schema.signal(tree, "LOAD4")
    assert float(da["time"][0]) == pytest.approx(0.25) and da.size == 2500
    np.testing.assert_allclose(da.values, si_signal("LOAD4", ta), rtol=2e-6)


def test_open_chunked_streams_lazily(tmp_path):
    folder = make_campaign(tmp_path)
    ingest_campaign(folder, tmp_path / "c.nc", chunk_samples=512)
    tree = data_schema.open_campaign(tmp_path / "c.nc", chunks={"time": 512})
    da = data_schema.signal(tree, "LOAD4")
    assert da.chunks is not None and max(da.chunks[0]) == 512
    full = data_schema.open_campaign(tmp_path / "c.nc")
    assert float(da.sum().compute()) == pytest.approx(float(data_schema.signal(full, "LOAD4").sum()), rel=1e-6)


def test_cli_ingest_and_info(tmp_path, capsys):
    folder = make_campaign(tmp_path)
    out = tmp_path / "c.nc"
    assert cli_main(["ingest", str(folder), "-o", str(out), "--progress"]) == 0
    err = capsys.readouterr().err
    assert "MB" in err and "100 %" in err
    assert cli_main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    for needle in ("T-001", "rate_2000hz", "2000 Hz", "data/disp.csv", "SDC1", "displacement", "m s-2",
                   "P1", "DF4+C70E*2", "sha256", "long gaps (0)", "0.600 m"):
        assert needle in text, needle


def test_gap_runs_across_blocks_match_a_brute_force_count():
    from loadshare.ingest import _Stats
    rng = np.random.default_rng(0)
    for _ in range(100):
        n = int(rng.integers(1, 300))
        x = rng.random(n).astype(np.float32)
        x[rng.random(n) < rng.random() * 0.9] = np.nan
        g = int(rng.integers(1, 6))
        st, a = _Stats(g), 0
        while a < n:
            b = min(n, a + int(rng.integers(1, 40)))
            st.add(x[a:b], a)
            a = b
        if st.open is not None:
            st._close(st.open, n)
        runs, i = [], 0
        while i < n:
            j = i
            while j < n and np.isnan(x[j]):
                j += 1
            if j - i >= g:
                runs.append((i, j))
            i = max(j, i + 1)
        assert st.runs == runs
        assert st.n_nan == int(np.isnan(x).sum())
