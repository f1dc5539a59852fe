"""Log readers: content-based dispatch, CSV blocks, TDMS parts, time checks."""
import hashlib

import numpy as np
import pytest

from campaign_builders import write_csv_log, write_tdms_log
from loadshare.errors import InputError
from loadshare.ingest.readers import read_log


def _all(part, **kw):
    blocks = list(part.blocks(**kw))
    t = np.concatenate([b.time for b in blocks])
    vals = {c: np.concatenate([b.values[c] for b in blocks]) for c in blocks[0].values}
    return t, vals, blocks


def test_csv_blocks_equal_the_file(tmp_path):
    t = np.arange(3000) / 1000.0
    a = np.round(np.sin(t), 6)
    b = np.round(np.cos(t), 6)
    p = write_csv_log(tmp_path / "x.csv", t, {"A": a, "B": b}, mid_comment_at=1234,
                      missing={"B": slice(100, 110)})
    log = read_log(p, block_bytes=4096)  # many blocks, a comment inside one of them
    part = log.parts[0]
    assert log.format == "csv" and part.channels == ["A", "B"]
    assert part.n == 3000 and part.dt == pytest.approx(1e-3) and part.t0 == 0.0
    tt, vals, blocks = _all(part)
    assert len(blocks) > 10
    np.testing.assert_array_equal(tt, np.round(t, 6))
    np.testing.assert_array_equal(vals["A"], a)
    assert np.isnan(vals["B"][100:110]).all() and np.isfinite(vals["B"][110:]).all()
    assert log.sha256 == hashlib.sha256(p.read_bytes()).hexdigest()


def test_csv_line_numbers_survive_comments(tmp_path):
    t = np.arange(50) / 100.0
    p = write_csv_log(tmp_path / "x.csv", t, {"A": t}, mid_comment_at=20)
    text = p.read_text().splitlines()
    # lines: 1 comment, 2 header, 3.. data; the comment and blank line sit before row 20
    bad = text.index("0.300000,0.300000")
    text[bad] = "0.300000,abc"
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(InputError) as e:
        list(read_log(p).parts[0].blocks())
    assert e.value.line == bad + 1 and e.value.channel == "A" and "'abc'" in e.value.message


def test_semicolon_and_selected_channels(tmp_path):
    t = np.arange(10) / 10.0
    p = write_csv_log(tmp_path / "y.csv", t, {"A": t, "B": 2 * t, "C": 3 * t}, delim=";")
    part = read_log(p).parts[0]
    _, vals, _ = _all(part, channels=["C"])
    assert list(vals) == ["C"]
    np.testing.assert_allclose(vals["C"], 3 * t, atol=1e-6)


def test_tdms_groups_with_two_rates_are_two_parts(tmp_path):
    fast = np.arange(1000.0)
    slow = np.arange(400.0)
    p = write_tdms_log(tmp_path / "z.tdms", {"fast": {"A": (fast, 0.5, 1e-3)},
                                             "slow": {"B": (slow, 0.0, 2.5e-3), "C": (-slow, 0.0, 2.5e-3)}})
    log = read_log(p, block_rows=128)
    parts = {tuple(pt.channels): pt for pt in log.parts}
    assert set(parts) == {("A",), ("B", "C")}
    a = parts[("A",)]
    assert (a.t0, a.dt, a.n) == (0.5, 1e-3, 1000)
    t, vals, blocks = _all(a)
    assert len(blocks) == 8
    np.testing.assert_allclose(t, 0.5 + np.arange(1000) * 1e-3)
    np.testing.assert_array_equal(vals["A"], fast)


def test_dispatch_is_on_content_not_name(tmp_path):
    t = np.arange(10) / 10.0
    p = write_csv_log(tmp_path / "log.dat", t, {"A": t})  # unknown suffix: content decides
    assert read_log(p).format == "csv"
    q = write_tdms_log(tmp_path / "log.bin", {"g": {"A": (t, 0, 0.1)}})
    assert read_log(q).format == "tdms"


@pytest.mark.parametrize("times, what", [
    ([0, 0.001, 0.002, 0.0015, 0.004], "not increasing"),
    ([0, 0.001, 0.002, 0.00305, 0.004, 0.005], "irregular"),
])
def test_time_must_be_uniform(tmp_path, times, what):
    p = write_csv_log(tmp_path / "t.csv", np.asarray(times), {"A": np.zeros(len(times))})
    with pytest.raises(InputError) as e:
        list(read_log(p).parts[0].blocks())
    assert what in e.value.message and e.value.line is not None


def test_jitter_below_one_percent_is_accepted(tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(2000) * 1e-3 + rng.uniform(-4e-6, 4e-6, 2000)  # steps within 0.8 % of 1 ms
    p = write_csv_log(tmp_path / "j.csv", t, {"A": np.zeros(2000)}, time_fmt="{:.7f}")
    tt, _, _ = _all(read_log(p).parts[0])
    assert tt.size == 2000


def test_calibration_keeps_small_differences_under_a_large_offset():
    import pyarrow as pa

    from loadshare.ingest.readers.base import scaled
    rng = np.random.default_rng(3)
    for _ in range(30):
        n = int(rng.integers(1, 80))
        v = 12345.0 + rng.random(n)
        m = rng.random(n) < 0.3
        o = int(rng.integers(0, n))
        part = pa.array(v, mask=m).slice(o)  # an offset slice with missing cells
        got = scaled([part], n - o, 1e-3, -12.345)
        expected = np.where(m[o:], np.nan, 1e-3 * v[o:] - 12.345).astype(np.float32)
        np.testing.assert_array_equal(got, expected)


def _no_final_eol(path, last=None):
    """Drop the final line end; ``last`` replaces the text of the last row first."""
    lines = path.read_text().splitlines()
    if last is not None:
        lines[-1] = last
    path.write_text("\n".join(lines))
    return path


def test_a_whole_last_row_without_line_end_is_read(tmp_path):
    t = np.arange(300) / 1000.0
    p = _no_final_eol(write_csv_log(tmp_path / "x.csv", t, {"A": np.round(np.sin(t), 6), "B": t}))
    for block_bytes in (1 << 20, 1000):  # the last row alone in its block, or with others
        part = read_log(p, block_bytes=block_bytes).parts[0]
        assert part.n == 300
        for scale in (None, {"A": (1.0, 0.0), "B": (1.0, 0.0)}):  # pyarrow and the compiled path
            tt, vals, _ = _all(part, scale=scale)
            np.testing.assert_array_equal(tt, np.round(t, 6))
            a = vals["A"]
            np.testing.assert_array_equal(a, np.round(np.sin(t), 6).astype(a.dtype))


def test_a_last_row_in_free_form_without_line_end_is_read(tmp_path):
    # a spreadsheet writes numbers as short as they are: a short last value is no cut
    t = np.arange(50) / 100.0
    p = tmp_path / "s.csv"
    rows = [f"{ti:g},{v:g}" for ti, v in zip(t, np.round(np.linspace(1, 2, 50) ** 2, 4))]
    p.write_text("time_s,A\r\n" + "\r\n".join(rows[:-1] + ["0.49,4"]))
    tt, vals, _ = _all(read_log(p).parts[0])
    assert tt.size == 50 and vals["A"][-1] == 4.0


@pytest.mark.parametrize("last, what", [
    ("0.299000,0.295520", "2 of the header's 3 fields"),
    ("0.299000,0.295520,0.299000,7", "4 fields where the header has 3"),
    ("0.301000,0.295520,0.299000", "is not one step (0.001 s) after the row above (0.298 s)"),
    ("0.299000,0.295520,0.29", "last value '0.29' is written shorter than the rows above (6 decimals)"),
    ("0.299000,0.295520,0.", "written shorter"),
    ("0.299000,0.295520,", "last value is empty"),
    ("0.299000,0.295520,0.2e", "'0.2e' is not a number"),
])
def test_a_cut_last_row_without_line_end_is_refused_saying_why(tmp_path, last, what):
    t = np.arange(300) / 1000.0
    p = _no_final_eol(write_csv_log(tmp_path / "x.csv", t, {"A": np.round(np.sin(t), 6), "B": t}), last)
    with pytest.raises(InputError) as e:
        log = read_log(p)
        list(log.parts[0].blocks())
    assert "truncated or corrupt: the last row has no line end" in e.value.message and what in e.value.message, \
        e.value.message


def test_blank_lines_are_skipped_with_the_files_line_numbers(tmp_path):
    t = np.arange(400) / 1000.0
    p = write_csv_log(tmp_path / "x.csv", t, {"A": t}, header_comments=())
    lines = p.read_text().splitlines()
    # lines: 1 header, 2.. data; blank, white-space and delimiter-only lines inside and at the end
    lines[100:100] = ["", "   ", ",", "\t,  "]
    lines += ["", " ", ",", ""]
    p.write_text("\n".join(lines) + "\n")
    for block_bytes in (1 << 20, 700):
        part = read_log(p, block_bytes=block_bytes).parts[0]
        assert part.n == 400
        for scale in (None, {"A": (1.0, 0.0)}):
            tt, _, blocks = _all(part, scale=scale)
            np.testing.assert_array_equal(tt, np.round(t, 6))
            for b in blocks:
                for r in range(len(b.time)):
                    assert float(lines[b.line_of(r) - 1].split(",")[0]) == b.time[r]


@pytest.mark.parametrize("row", [20, 350])  # among the first rows (the time base) or after them
def test_a_row_with_values_but_no_time_is_not_blank(tmp_path, row):
    t = np.arange(400) / 1000.0
    p = write_csv_log(tmp_path / "x.csv", t, {"A": t, "B": t}, header_comments=())
    lines = p.read_text().splitlines()
    lines[row] = ",0.5,"
    p.write_text("\n".join(lines) + "\n")
    for scale in (None, {"A": (1.0, 0.0), "B": (1.0, 0.0)}):
        with pytest.raises(InputError) as e:
            list(read_log(p).parts[0].blocks(scale=scale))
        assert e.value.line == row + 1 and "time_s is missing" in e.value.message
