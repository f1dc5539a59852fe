"""The compiled CSV number parser: bit for bit pyarrow's values, a fallback
for everything it does not accept, and the same blocks, lines and errors
through the reader whichever path parses a row."""
import hashlib

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pytest

from campaign_builders import write_csv_log
from loadshare.errors import InputError
from loadshare.ingest.missing_runs import MAX_RUNS, block_summary
from loadshare.ingest.readers import csv_log, csv_numbers, read_log
from loadshare.ingest.readers.base import scaled

GAIN = (1.0, 9.80665, 1e-3)
OFFSET = (0.0, 0.0, -12.5)


def _pyarrow(text: bytes, ncols):
    names = [f"c{k}" for k in range(ncols)]
    tab = pacsv.read_csv(pa.py_buffer(text),
                         read_options=pacsv.ReadOptions(column_names=names),
                         convert_options=pacsv.ConvertOptions(column_types={n: pa.float64() for n in names},
                                                              null_values=csv_log.NULLS,
                                                              strings_can_be_null=True))
    t = tab.column(0).to_numpy()
    vals = [scaled(tab.column(k + 1).chunks, t.size, GAIN[k], OFFSET[k]) for k in range(ncols - 1)]
    return t, vals


def _compiled(text: bytes, ncols, cap=None):
    arr = np.frombuffer(text, dtype=np.uint8)
    cap = cap or text.count(b"\n") + 1
    t = np.empty(cap)
    v = np.empty((ncols - 1, cap), dtype=np.float32)
    status, rows, pos = csv_numbers.parse_rows(arr, 0, ord(","), ncols, np.arange(ncols),
                                               np.array(GAIN[:ncols - 1]), np.array(OFFSET[:ncols - 1]), t, v)
    return status, rows, pos, t[:rows], v[:, :rows]


def _random_cells(rng, n):
    """Numbers the way loggers and printf write them, and missing cells."""
    out = []
    for _ in range(n):
        kind = rng.integers(8)
        x = float(rng.standard_normal() * 10.0 ** rng.integers(-6, 7))
        if kind == 0:
            out.append(f"{x:.{rng.integers(0, 10)}f}")
        elif kind == 1:
            out.append(f"{x:.{rng.integers(0, 12)}e}")
        elif kind == 2:
            out.append(f"{x:.{rng.integers(1, 16)}E}")
        elif kind == 3:
            out.append(repr(x))                      # up to 17 significant digits
        elif kind == 4:
            out.append(str(int(x * 1000)))
        elif kind == 5:
            out.append(["", "NaN", "nan"][rng.integers(3)])
        elif kind == 6:
            out.append(f"{x:.4f}".rstrip("0"))      # "1." forms: left to pyarrow
        else:
            out.append(f"{x:g}")
    return out


def test_values_are_bit_for_bit_those_of_pyarrow():
    rng = np.random.default_rng(3)
    ncols = 4
    rows = [",".join(_random_cells(rng, ncols)) for _ in range(20000)]
    # row by row, so that a row the kernel does not take is compared on its own
    taken = 0
    for r in rows:
        text = (r + "\n").encode()
        status, n, pos, t, v = _compiled(text, ncols)
        if status == csv_numbers.FALLBACK:
            assert n == 0 and pos == 0
            continue
        taken += 1
        tp, vp = _pyarrow(text, ncols)  # what the kernel takes, pyarrow takes too
        assert status == csv_numbers.OK and n == 1
        np.testing.assert_array_equal(t, tp)  # NaN == NaN here, and -0.0 vs 0.0 checked below
        assert np.signbit(t[0]) == np.signbit(tp[0]) or np.isnan(t[0])
        for k in range(ncols - 1):
            np.testing.assert_array_equal(v[k], vp[k])
    assert taken > 5000  # most printf forms take the fast path


def test_every_accepted_form_in_one_block():
    text = (b"0,1.5,-2.25e-3,NaN\n0.0005,-0,,nan\n0.001,7,1E+2,0.000123\n"
            b"0.0015,9007199254740991,1.0e22,-1e-22\r\n")
    status, n, pos, t, v = _compiled(text, 4)
    assert status == csv_numbers.OK and n == 4 and pos == len(text)
    tp, vp = _pyarrow(text, 4)
    np.testing.assert_array_equal(t, tp)
    for k in range(3):
        np.testing.assert_array_equal(v[k], vp[k])


@pytest.mark.parametrize("row", [
    b"1, 2,3,4",          # a space
    b"1,\"2\",3,4",       # quotes
    b"1,+2,3,4",          # explicit plus
    b"1,2.,3,4",          # no digit after the point
    b"1,.5,3,4",          # no digit before it
    b"1,inf,3,4",
    b"1,NAN,3,4",          # a null spelling pyarrow knows and the kernel leaves to it
    b"1,1234567890123456789,3,4",   # 19 digits
    b"1,9007199254740993,3,4",      # above 2**53: not exact in float64
    b"1,1e23,3,4",        # beyond the exactly representable powers of ten
    b"1,1e00001,3,4",     # five exponent digits
    b"1,2,3",             # a short row
    b"1,2,3,4,5",         # a long one
    b"# comment",
    b"",                  # a blank line
    b"1,2\r,3,4",         # a carriage return inside a row
    b",,,",               # a spreadsheet's empty row: no time
    b",1,2,3",            # values but no time
    b"   ",               # white space only
])
def test_rows_it_does_not_take_fall_back_at_their_start(row):
    head = b"0,1,2,3\n"
    text = head + row + b"\n" + b"0.1,1,2,3\n"
    status, n, pos, *_ = _compiled(text, 4)
    assert status == csv_numbers.FALLBACK
    assert n == 1 and pos == len(head)


def test_a_block_without_a_final_line_end_is_left_to_pyarrow():
    status, n, pos, *_ = _compiled(b"0,1,2,3\n0.1,1,2,3", 4)
    assert status == csv_numbers.FALLBACK and n == 0 and pos == 0


def test_full_arrays_stop_at_a_row_boundary():
    text = b"".join(b"%d,1,2,3\n" % i for i in range(10))
    status, n, pos, t, _ = _compiled(text, 4, cap=4)
    assert status == csv_numbers.FULL and n == 4 and text[:pos].count(b"\n") == 4
    np.testing.assert_array_equal(t, [0, 1, 2, 3])


def _blocks(part, scale):
    blocks = list(part.blocks(scale=scale))
    t = np.concatenate([b.time for b in blocks])
    vals = {c: np.concatenate([b.values[c] for b in blocks]) for c in part.channels}
    return t, vals, blocks


def test_reader_gives_the_same_data_through_both_paths(tmp_path, monkeypatch):
    """Two halves per block (the split threshold lowered), a comment in the
    middle of the file: the compiled path and pyarrow give equal values, and
    the line numbers of every block are right."""
    monkeypatch.setattr(csv_log, "SPLIT_BYTES", 256)
    n = 6000
    t = np.arange(n) / 2000.0
    rng = np.random.default_rng(1)
    cols = {"A": np.round(rng.standard_normal(n), 5), "B": np.round(100 * rng.standard_normal(n), 3)}
    p = write_csv_log(tmp_path / "x.csv", t, cols, mid_comment_at=4321, missing={"B": slice(10, 30)},
                      fmt="{:.5f}")
    scale = {"A": (2.0, 0.0), "B": (1e-3, 0.25)}
    log = read_log(p, block_bytes=8192)
    ft, fv, fblocks = _blocks(log.parts[0], scale)
    ref = {c: (a * raw.astype(np.float64) + b).astype(np.float32) for c, (a, b) in scale.items()
           for raw in [_blocks(read_log(p, block_bytes=8192).parts[0], None)[1][c]]}
    np.testing.assert_array_equal(ft, np.round(t, 6))
    for c in cols:
        np.testing.assert_array_equal(fv[c], ref[c])
    lines = p.read_text().splitlines()
    for b in fblocks:
        for r in (0, len(b.time) - 1):
            cell = lines[b.line_of(r) - 1].split(",")[0]
            assert float(cell) == b.time[r]


def test_lines_longer_than_a_read_block(tmp_path):
    t = np.arange(200) / 1000.0
    cols = {f"C{k}": np.round(np.sin(t + k), 6) for k in range(8)}
    p = write_csv_log(tmp_path / "x.csv", t, cols)
    log = read_log(p, block_bytes=24)  # every row spans several reads
    tt, vals, _ = _blocks(log.parts[0], {c: (1.0, 0.0) for c in cols})
    np.testing.assert_array_equal(tt, np.round(t, 6))
    for c in cols:
        np.testing.assert_array_equal(vals[c], cols[c].astype(np.float32))
    assert log.sha256 == hashlib.sha256(p.read_bytes()).hexdigest()


def test_an_error_in_the_second_half_names_its_line(tmp_path, monkeypatch):
    monkeypatch.setattr(csv_log, "SPLIT_BYTES", 256)
    t = np.arange(4000) / 1000.0
    p = write_csv_log(tmp_path / "x.csv", t, {"A": np.sin(t)})
    lines = p.read_text().splitlines()
    bad = 3000  # index in the file's lines (0-based), well inside a later half
    lines[bad] = lines[bad].split(",")[0] + ",12x4"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as err:
        list(read_log(p, block_bytes=16384).parts[0].blocks(scale={"A": (1.0, 0.0)}))
    assert f"x.csv:{bad + 1}," in str(err.value) and "12x4" in str(err.value)


def test_block_summary_matches_numpy_and_reports_too_many_runs():
    rng = np.random.default_rng(5)
    x = rng.random(5000).astype(np.float32)
    x[rng.random(5000) < 0.3] = np.nan
    runs = np.empty((MAX_RUNS, 2), dtype=np.int64)
    k, lo, hi, nr = block_summary(x, 1, runs)
    assert k == np.isnan(x).sum() and lo == np.nanmin(x) and hi == np.nanmax(x)
    assert nr == -1  # far more than MAX_RUNS runs of length >= 1
    k, lo, hi, nr = block_summary(x, 4, runs)
    isn = np.concatenate([[False], np.isnan(x), [False]])
    edges = np.flatnonzero(np.diff(isn.astype(int)))
    starts, ends = edges[::2], edges[1::2]
    keep = (ends - starts >= 4) | (starts == 0) | (ends == x.size)
    np.testing.assert_array_equal(runs[:nr], np.stack([starts[keep], ends[keep]], axis=1))
    k, lo, hi, nr = block_summary(np.full(4, np.nan, dtype=np.float32), 10, runs)
    assert (k, nr) == (4, 1) and lo == np.inf and hi == -np.inf
    assert tuple(runs[0]) == (0, 4)


def test_gap_statistics_with_many_runs_per_block_fall_back_correctly():
    from loadshare.ingest.campaign_writer import _Stats
    x = np.ones(4 * MAX_RUNS, dtype=np.float32)
    x[1::4] = np.nan
    x[2::4] = np.nan  # 2-sample runs, more than MAX_RUNS of them
    st = _Stats(2)
    st.add(x, 0)
    assert st.n_nan == 2 * MAX_RUNS and len(st.runs) == MAX_RUNS
    assert st.runs[0] == (1, 3) and st.runs[-1] == (4 * MAX_RUNS - 3, 4 * MAX_RUNS - 1)
