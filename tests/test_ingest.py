"""Ingest round trips: values in SI, layout, streams, merging, quality, CLI."""
import hashlib
import warnings

import numpy as np
import pytest

import data_schema
from campaign_builders import cli_main, make_campaign, raw_signal, si_signal, write_csv_log, write_tdms_log
from loadshare.ingest.consist import axle_layout
from loadshare.errors import DataQualityWarning
from loadshare.ingest.campaign_writer import ingest_campaign
from loadshare.ingest.manifest import read_manifest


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
    from loadshare.ingest.campaign_writer import _Stats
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


# --- files as spreadsheets and loggers write them -----------------------------------------------

SPELLINGS = {
    "crlf": dict(crlf=True),
    "byte-order mark": dict(bom=True),
    "trailing blank lines": dict(trailing=["", "", ""]),
    "trailing white space and empty rows": dict(trailing=["   ", "\t", ",,,", " ; ; "]),
    "blank lines inside": dict(blank_after={0: "", 500: "  ", 1200: "\n,,,\n"}),
    "no final line end": dict(final_eol=False),
    "crlf, no final line end": dict(crlf=True, final_eol=False),
    "spreadsheet export": dict(crlf=True, bom=True, blank_after={700: ""}, trailing=["", ",,,"], final_eol=False),
}


def _signals(tree):
    return {ch: (data_schema.signal(tree, ch)["time"].values, data_schema.signal(tree, ch).values)
            for ch in ("SDL1", "SDC1", "SDR1", "ACC4", "LOAD4")}


def _said(capsys):
    """What a command told on stderr beyond its "wrote FILE" note."""
    return [s for s in capsys.readouterr().err.splitlines() if not s.startswith("wrote ")]


@pytest.mark.parametrize("spelling", list(SPELLINGS))
def test_csv_as_spreadsheets_and_loggers_write_it(tmp_path, capsys, spelling):
    from campaign_builders import respell_csv
    ref_folder = make_campaign(tmp_path, name="ref")
    assert cli_main(["ingest", str(ref_folder), "-o", str(tmp_path / "ref.nc"), "--no-passages"]) == 0
    folder = make_campaign(tmp_path)
    for name in ("disp.csv", "acc.csv"):  # "," and ";" delimited
        respell_csv(folder / "data" / name, **SPELLINGS[spelling])
    capsys.readouterr()
    assert cli_main(["ingest", str(folder), "-o", str(tmp_path / "c.nc"), "--no-passages"]) == 0
    assert _said(capsys) == []  # no error, no warning
    ref, got = _signals(data_schema.open_campaign(tmp_path / "ref.nc")), _signals(data_schema.open_campaign(tmp_path / "c.nc"))
    for ch in ref:
        np.testing.assert_array_equal(got[ch][0], ref[ch][0])  # every row, the last one too
        np.testing.assert_array_equal(got[ch][1], ref[ch][1])
    prov = data_schema.open_campaign(tmp_path / "c.nc")["provenance"].ds
    sha = {str(p): str(h) for p, h in zip(prov["path"].values, prov["sha256"].values)}
    for name in ("disp.csv", "acc.csv"):  # the bytes as they are (no line end added to the hash)
        assert sha[f"data/{name}"] == hashlib.sha256((folder / "data" / name).read_bytes()).hexdigest()


@pytest.mark.parametrize("crlf", [False, True])
def test_line_numbers_after_blank_lines_are_the_files(tmp_path, capsys, crlf):
    from campaign_builders import respell_csv
    folder = make_campaign(tmp_path)
    path = folder / "data" / "disp.csv"
    where = respell_csv(path, crlf=crlf, blank_after={10: "", 11: "   \n", 900: ",,,"})
    eol = b"\r\n" if crlf else b"\n"
    lines = path.read_bytes().split(eol)
    bad = where[1500]  # data row 1500, after four blank lines
    lines[bad - 1] = lines[bad - 1].split(b",")[0] + b",0.1,x7,0"
    path.write_bytes(eol.join(lines))
    assert cli_main(["ingest", str(folder), "-o", str(tmp_path / "c.nc"), "--no-passages"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"disp.csv:{bad}, channel SDC1" in err[0] and "'x7'" in err[0], err
    assert bad == 1500 + 3 + 4  # comment, header, 1-based row; four inserted lines before it


def test_a_channel_missing_from_the_map_is_one_warning_for_all_files(tmp_path, capsys):
    folder = make_campaign(tmp_path)
    (folder / "data" / "disp.csv").unlink()
    chans = ("SDL1", "SDC1", "SDR1")
    for k in range(8):
        t = 2.0 * k + np.arange(400) / 2000.0
        cols = {c: raw_signal(c, t) for c in chans} | {"SPARE": np.zeros(t.size), "TEMP": np.ones(t.size)}
        write_csv_log(folder / "data" / f"pass{k + 1:02d}.csv", t, cols)
    out = tmp_path / "c.nc"
    assert cli_main(["ingest", str(folder), "-o", str(out), "--no-passages"]) == 0
    warned = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("loadshare: warning:")]
    spare = [w for w in warned if "SPARE" in w]
    assert len(spare) == 1 and len([w for w in warned if "TEMP" in w]) == 1, warned
    assert "not in sensors.csv" in spare[0] and "8 files: data/pass01.csv, data/pass02.csv, data/pass03.csv " \
                                                 "and 5 more" in spare[0]
    tree = data_schema.open_campaign(out)
    q = tree["quality"].ds
    rows = [(str(c), str(f)) for c, k, f in zip(q["channel"].values, q["kind"].values, q["file"].values)
            if k == "ignored_channel"]
    assert sorted(rows) == sorted((c, f"data/pass{k + 1:02d}.csv") for c in ("SPARE", "TEMP") for k in range(8))
    assert data_schema.validate(tree) == []
    assert cli_main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    ignored = [ln for ln in text.splitlines() if "ignored_channel" in ln]
    assert len(ignored) == 2 and all("8 files" in ln and "and 5 more" in ln for ln in ignored), ignored


# --- TDMS units against sensors.csv ---------------------------------------------------------------

def _tdms_campaign(tmp_path, units, n_files=1):
    folder = make_campaign(tmp_path, fmt="tdms")
    (folder / "data" / "disp.tdms").unlink()
    for k in range(n_files):
        t = 2.0 * k + np.arange(2000) / 2000.0
        write_tdms_log(folder / "data" / f"disp{k + 1}.tdms",
                       {"disp": {c: (raw_signal(c, t - 2.0 * k), 2.0 * k, 1 / 2000) for c in ("SDL1", "SDC1", "SDR1")}},
                       units=units)
    return folder


def _findings(tree, kind):
    q = tree["quality"].ds
    return [(str(c), str(f), str(d)) for c, k, f, d in
            zip(q["channel"].values, q["kind"].values, q["file"].values, q["detail"].values) if k == kind]


def test_tdms_units_that_agree_say_nothing(tmp_path, capsys):
    # SDR1: "µm" (micro sign) against "um"; SDC1: volts calibrated by its gain 2 and offset 0.1
    folder = _tdms_campaign(tmp_path, {"SDL1": "mm", "SDC1": "V", "SDR1": "µm"})
    assert cli_main(["ingest", str(folder), "-o", str(tmp_path / "c.nc"), "--no-passages", "--strict"]) == 0
    assert _said(capsys) == []
    tree = data_schema.open_campaign(tmp_path / "c.nc")
    assert _findings(tree, "unit_note") == [] and _findings(tree, "unit_mismatch") == []


def test_a_tdms_unit_that_converts_is_noted_and_values_follow_sensors_csv(tmp_path, capsys):
    folder = _tdms_campaign(tmp_path, {"SDL1": "mm", "SDC1": "mm", "SDR1": "m"}, n_files=3)
    assert cli_main(["ingest", str(folder), "-o", str(tmp_path / "c.nc"), "--no-passages", "--strict"]) == 0
    assert _said(capsys) == []  # noted, not warned
    tree = data_schema.open_campaign(tmp_path / "c.nc")
    notes = _findings(tree, "unit_note")
    assert [(c, f) for c, f, _ in notes] == [("SDR1", f"data/disp{k}.tdms") for k in (1, 2, 3)]
    assert "'m'" in notes[0][2] and "'um'" in notes[0][2] and "1e+06" in notes[0][2]
    # sensors.csv is authoritative: the raw numbers are micrometres, 1.5 mm amplitude
    assert np.nanmax(data_schema.signal(tree, "SDR1").values) == pytest.approx(1.5e-3, rel=1e-3)
    assert cli_main(["info", str(tmp_path / "c.nc")]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "unit_note" in ln]
    assert len(lines) == 1 and "SDR1" in lines[0] and "3 files: data/disp1.tdms" in lines[0]


@pytest.mark.parametrize("units, channel, both", [
    ({"SDL1": "g", "SDC1": "mm", "SDR1": "um"}, "SDL1", ("'g' (acceleration)", "'mm' (length)")),
    ({"SDL1": "V", "SDC1": "mm", "SDR1": "um"}, "SDL1", ("'V' (voltage)", "'mm' (length)")),
    ({"SDL1": "mm", "SDC1": "kN", "SDR1": "um"}, "SDC1", ("'kN' (force)", "'mm' (length)")),
])
def test_a_contradicting_tdms_unit_warns_and_strict_refuses(tmp_path, capsys, units, channel, both):
    folder = _tdms_campaign(tmp_path, units, n_files=2)
    out = tmp_path / "c.nc"
    assert cli_main(["ingest", str(folder), "-o", str(out), "--no-passages"]) == 0
    warned = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("loadshare: warning:")]
    assert len(warned) == 1, warned
    assert f"channel {channel}:" in warned[0] and all(b in warned[0] for b in both)
    assert "2 files: data/disp1.tdms, data/disp2.tdms" in warned[0]
    tree = data_schema.open_campaign(out)
    assert [(c, f) for c, f, _ in _findings(tree, "unit_mismatch")] == [(channel, "data/disp1.tdms"),
                                                                          (channel, "data/disp2.tdms")]
    assert data_schema.validate(tree) == []
    out.unlink()
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    assert cli_main(["ingest", str(folder), "-o", str(out), "--no-passages", "--strict"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("loadshare: error:")]
    assert len(err) == 1 and f"disp1.tdms, channel {channel}:" in err[0] and all(b in err[0] for b in both)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["camp"]
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before


def test_strict_is_a_documented_ingest_option():
    from loadshare.commands.cli import build_parser
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    opt = next(a for a in sub.choices["ingest"]._actions if "--strict" in a.option_strings)
    assert "unit_string" in opt.help and "sensors.csv" in opt.help


@pytest.mark.parametrize("log_unit, unit, quantity, gain, offset, kind, words", [
    ("mm", "mm", "displacement", 1.0, 0.0, None, ()),
    ("µm", "um", "displacement", 1.0, 0.0, None, ()),
    ("m/s^2", "m/s2", "acceleration", 1.0, 0.0, None, ()),
    ("m", "mm", "displacement", 1000.0, 0.0, "unit_note", ("converts", "gain 1000")),
    ("m", "mm", "displacement", 1.0, 0.0, "unit_note", ("1000 times", "taken in mm")),
    ("m/s2", "g", "acceleration", 1.0, 0.0, "unit_note", ("acceleration unit", "0.101972")),
    ("N", "kN", "rail_seat_load", 1e-3, 0.0, "unit_note", ("converts", "gain 0.001")),
    ("furlong", "mm", "displacement", 1.0, 0.0, "unit_note", ("not a unit loadshare knows",)),
    ("", "mm", "displacement", 1.0, 0.0, None, ()),
    ("V", "mm", "displacement", 2.5, 0.0, None, ()),
    ("mV", "kN", "rail_seat_load", 1.0, -3.0, None, ()),
    ("V", "mm", "displacement", 1.0, 0.0, "unit_mismatch", ("'V' (voltage)", "no gain or offset")),
    ("g", "mm", "displacement", 1.0, 0.0, "unit_mismatch", ("'g' (acceleration)", "'mm' (length)")),
    ("g", "mm", "displacement", 9806.65, 0.0, "unit_mismatch", ("contradicts",)),  # no gain makes g a length
    ("mm/s", "mm", "displacement", 1.0, 0.0, "unit_mismatch", ("(velocity)",)),
])
def test_log_unit_rules(log_unit, unit, quantity, gain, offset, kind, words):
    from loadshare.ingest import log_units
    from loadshare.ingest.manifest import UNITS, Sensor
    s = Sensor(channel="X", quantity=quantity, unit=unit, sleeper="1", x_m=0.0, y_m=0.0, side="C",
               depth_m=float("nan"), gain=gain, offset=offset, si_factor=UNITS[unit][1], line=2)
    got = log_units.compare(log_unit, s)
    if kind is None:
        assert got is None
    else:
        assert got[0] == kind and all(w in got[1] for w in words), got
