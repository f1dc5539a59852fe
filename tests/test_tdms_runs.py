"""TDMS slices read from the channels' own bytes equal npTDMS's values, bit for bit."""
from __future__ import annotations

import numpy as np
from nptdms import ChannelObject, GroupObject, TdmsFile, TdmsWriter

from loadshare.ingest.readers import read_log, tdms_runs


def _segmented(path, rng):
    """Four segments of 0..37 samples each, channels of three dtypes; one
    channel is left out of a segment, one segment is written twice."""
    arrays = {"a": [], "b": [], "c": []}
    with TdmsWriter(path) as w:
        for k, n in enumerate([37, 0, 11, 25, 25]):
            objs = [GroupObject("g")]
            parts = {"a": rng.normal(size=n), "b": rng.integers(-2**31, 2**31 - 1, n).astype(np.int32),
                     "c": rng.normal(size=n).astype(np.float32)}
            for name, x in parts.items():
                if name == "b" and k == 3:
                    continue
                props = {"wf_increment": 1e-3, "wf_start_offset": 0.0}
                objs.append(ChannelObject("g", name, x, properties=props))
                arrays[name].append(x)
            w.write_segment(objs)
    return {k: np.concatenate(v) for k, v in arrays.items()}


def test_slices_across_segments_equal_nptdms(tmp_path):
    path = tmp_path / "seg.tdms"
    truth = _segmented(path, np.random.default_rng(5))
    with TdmsFile.open(path) as f, open(path, "rb") as fh:
        for name, x in truth.items():
            ch = f["g"][name]
            for step in (1, 7, 36, 37, 1000):
                rd = tdms_runs.sample_reader(f, ch, fh)
                assert rd is not None
                got = np.concatenate([rd.read(a, min(len(x), a + step)) for a in range(0, len(x), step)])
                want = np.asarray(ch[0:len(x)], dtype=np.float64)
                assert got.dtype == np.float64
                assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
                assert np.array_equal(got, x.astype(np.float64))


def test_blocks_of_a_log_equal_nptdms(tmp_path):
    path = tmp_path / "seg.tdms"
    truth = _segmented(path, np.random.default_rng(6))
    log = read_log(path, block_rows=16)
    parts = {tuple(p.channels): p for p in log.parts}
    part = parts[("a", "c")]
    got = {c: np.concatenate([b.values[c] for b in part.blocks(["a", "c"])]) for c in ("a", "c")}
    for c in ("a", "c"):
        assert np.array_equal(got[c], truth[c].astype(np.float64))


def test_scaled_channel_is_left_to_nptdms(tmp_path):
    path = tmp_path / "scaled.tdms"
    props = {"wf_increment": 1e-3, "NI_Number_Of_Scales": 1, "NI_Scale[0]_Scale_Type": "Linear",
             "NI_Scale[0]_Linear_Slope": 2.0, "NI_Scale[0]_Linear_Y_Intercept": 1.0, "NI_Scaling_Status": "unscaled"}
    with TdmsWriter(path) as w:
        w.write_segment([GroupObject("g"), ChannelObject("g", "s", np.arange(10.0), properties=props)])
    with TdmsFile.open(path) as f, open(path, "rb") as fh:
        assert tdms_runs.sample_reader(f, f["g"]["s"], fh) is None
    block = next(read_log(path).parts[0].blocks())
    assert np.array_equal(block.values["s"], 2.0 * np.arange(10.0) + 1.0)


def test_memory_of_a_block_follows_the_block_not_the_channel(tmp_path):
    """A log written as one segment: npTDMS's slicing would hold a whole
    channel in float64 (16 MB here) for each block of 2**16 rows (0.5 MB)."""
    import tracemalloc

    n = 1 << 21
    path = tmp_path / "one_segment.tdms"
    props = {"wf_increment": 1e-3}
    with TdmsWriter(path) as w:
        w.write_segment([GroupObject("g")] + [ChannelObject("g", c, np.full(n, k, dtype=np.float64), properties=props)
                                              for k, c in enumerate(["x", "y"])])
    part = read_log(path, block_rows=1 << 16).parts[0]
    tracemalloc.start()
    try:
        rows = sum(b.values["y"].size for b in part.blocks())
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert rows == n
    assert peak < 8 * (1 << 16) * 8  # a few blocks' worth, far below one channel (n * 8 bytes)
