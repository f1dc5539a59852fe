"""Ingest and share a campaign several times larger than the memory they are allowed.

A child process first ingests and shares a short campaign (every kernel
compiled, every library mapped, every buffer a block or a chunk fills
allocated once) and takes its peak address space as the baseline (the peak,
not what is mapped afterwards: how much the allocator hands back after the
short run varies by some 60 MiB with the process's history, e.g. numba
caches loaded or compiled); it then limits its address space
(``RLIMIT_AS``) to the baseline plus a margin many times smaller than the
long campaign, ingests and
shares the long one (the same trains, with four times the short one's quiet
continuous logging between them), checks that its peak resident memory
(``VmHWM``) exceeds the short one's by less than the margin, shows that the
limit bites (an array of the signals' size does not fit; the check allocates
with numpy because HDF5 is unusable after an allocation fails inside it), lifts the limit and
computes the ratios again the way a small campaign is read (the whole time
coordinate in memory): they must be equal.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

# bytes of address space above the baseline: the long campaign (four times the short one's
# quiet logging) peaks about 30 MiB higher in resident memory (measured: 447-454 -> 477-483
# MiB); its raw logs are about 11x this margin, its signals about 5x
MARGIN = 40 << 20

CHILD = textwrap.dedent('''
    import json, resource, sys
    from pathlib import Path

    import numpy as np

    import data_schema
    from loadshare.ingest.campaign_file import opened_campaign
    from loadshare.ingest.campaign_writer import ingest_campaign
    from loadshare.passages.finder import annotate
    from loadshare.sharing.campaign_sharing import ShareConfig, compute_sharing

    small, big, work, margin = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4])
    cfg = ShareConfig(n_boot=20)

    def status(key):
        for line in open("/proc/self/status"):
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024

    def vm_peak():
        return status("VmPeak")

    def ratios(res):
        return {"single": res["single"]["ratio_pct"], "single_ci": res["single"]["ci95_pct"],
                "dual": res["dual"].get("ratio_pct")}

    def ingest_share(folder, nc):
        ingest_campaign(folder, nc, progress=False)
        annotate(nc)
        with opened_campaign(nc) as tree:
            return ratios(compute_sharing(tree, cfg).to_json())

    ingest_share(small, work / "small.nc")
    base = vm_peak()
    peak_small = base
    hwm_small = status("VmHWM")
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (base + margin, hard))
    limited = ingest_share(big, work / "big.nc")
    hwm_big = status("VmHWM")
    # the signals' bytes, allocated by numpy: a failed allocation inside HDF5 leaves the
    # library unusable for the rest of the process (the next open segfaults)
    lazy = data_schema.open_campaign(work / "big.nc", time_index=False)
    whole = sum(int(v.nbytes) for s in data_schema.streams(lazy)
                for v in lazy["signals/" + s].to_dataset().data_vars.values())
    room = base + margin - status("VmSize")
    try:
        held = np.ones(whole // 8, dtype=np.float64)
        whole_fits = True
    except MemoryError:
        whole_fits = False
    del lazy
    resource.setrlimit(resource.RLIMIT_AS, (hard, hard))
    tree = data_schema.open_campaign(work / "big.nc")
    reference = ratios(compute_sharing(tree, cfg).to_json())
    print(json.dumps({"base": base, "limited": limited, "reference": reference, "whole_fits": whole_fits, "whole": whole,
                      "room": room, "peak_small": peak_small,
                      "hwm_small": hwm_small, "hwm_big": hwm_big, "nc_bytes": (work / "big.nc").stat().st_size}))
''')


def _campaign(folder: Path, interval_s: float):
    from loadshare.synth import SynthConfig, generate, write_campaign

    # continuous logging: the same three trains, with quiet track of interval_s between them
    cfg = SynthConfig.preset("clean", n_passages=3, seed=3, n_wagons=1, log_layout="continuous",
                             passage_interval_s=interval_s, fmt="tdms", acc_rate_hz=2000.0)
    write_campaign(generate(cfg), folder)
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS and /proc/self/status are Linux's")
def test_ingest_and_share_under_a_memory_limit(tmp_path):
    # streams of several read slices and chunks, as the long one: every buffer bounded by the
    # slice or the chunk is full in the baseline, so the margin is left for what grows with length
    _campaign(tmp_path / "short", 135.0)
    raw_bytes = _campaign(tmp_path / "long", 540.0)
    env = dict(os.environ, MALLOC_ARENA_MAX="1", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[1]), os.environ.get("PYTHONPATH", "")]))
    run = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path / "short"), str(tmp_path / "long"),
                          str(tmp_path), str(MARGIN)], capture_output=True, text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    mib = {k: out[k] >> 20 for k in ("base", "room", "whole", "hwm_small", "hwm_big")}
    print("MiB:", mib)
    # the signals whole are larger than the room the limit leaves, and do not fit in it
    assert out["whole"] > out["room"], mib
    assert not out["whole_fits"], ("the memory limit does not bite: the test proves nothing", mib)
    assert raw_bytes > 10 * MARGIN
    assert out["limited"] == out["reference"]
    assert out["nc_bytes"] > 6 * MARGIN  # float32 in the file, the loggers' doubles in the raw logs
    # resident memory too: the long campaign's peak is the short one's, within the margin
    assert out["hwm_big"] - out["hwm_small"] < MARGIN, mib
