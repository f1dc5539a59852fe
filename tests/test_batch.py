"""``loadshare batch``: campaigns as tasks on a dask cluster, one table, one index, reruns that skip."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from synth_campaigns import campaign

from loadshare.batch.tasks import BatchSettings, fingerprint, is_done
from loadshare.commands.cli import main


@pytest.fixture(scope="module")
def cluster():
    import logging

    from distributed import LocalCluster

    # worker processes, as the command's own cluster: HDF5 (under netCDF4) is not
    # thread-safe, and threaded workers in the test process left its state corrupted
    # for the tests after them
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
                      dashboard_address=None) as c:
        yield c


@pytest.mark.slow
def test_batch_table_index_failure_and_rerun(tmp_path, cluster, capsys):
    nc, _, folder = campaign("sandy", n_passages=3, seed=5, write_passages=False)
    site_a = tmp_path / "site-a.nc"
    shutil.copy(nc, site_a)  # ingested, passages found
    site_b = tmp_path / "site-b"
    shutil.copytree(folder, site_b)  # the same logs, raw: ingested by the batch
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "campaign.toml").write_text("[campaign\nid = 1\n")
    out = tmp_path / "results"
    argv = ["batch", str(site_a), str(site_b), str(broken), "-o", str(out), "--scheduler",
            cluster.scheduler_address, "--n-boot", "40", "--loop-rate", "50"]

    assert main(argv) == 1  # one campaign failed, the others are done
    err = capsys.readouterr().err
    assert "on 2 worker(s)" in err and "[3/3]" in err

    res = {n: json.loads((out / n / "result.json").read_text()) for n in ("site-a", "site-b", "broken")}
    assert res["site-a"]["status"] == res["site-b"]["status"] == "done"
    assert res["broken"]["status"] == "failed"
    assert "campaign.toml" in res["broken"]["error"] and "\n" not in res["broken"]["error"]
    assert (out / "site-b" / "campaign.nc").is_file() and not (out / "site-a" / "campaign.nc").exists()

    index = (out / "index.html").read_text()
    assert 'href="site-a/report.html"' in index and 'href="site-b/report.html"' in index
    assert "broken" in index and "malformed TOML" in index
    for n in ("site-a", "site-b"):
        assert "Sleeper load sharing" in (out / n / "report.html").read_text()

    # the table holds what each campaign's own share and loop JSON say
    df = pd.read_csv(out / "table.csv", dtype={"sleeper": str}, keep_default_na=False, na_values=[""])
    assert set(df["campaign"]) == {"site-a", "site-b"}
    share = json.loads((out / "site-a" / "share.json").read_text())
    loop = json.loads((out / "site-a" / "loop.json").read_text())
    for key in ("single", "dual"):
        rows = df[(df["campaign"] == "site-a") & (df["quantity"] == f"{key}_ratio_pct")]
        assert list(rows["sleeper"]) == share[key]["sleepers"]
        np.testing.assert_allclose(rows["value"], share[key]["ratio_pct"], rtol=1e-12)
        np.testing.assert_allclose(rows[["ci95_low", "ci95_high"]].to_numpy(), share[key]["ci95_pct"], rtol=1e-12)
        assert np.isclose(rows["value"].sum(), 100.0 if key == "single" else 200.0)
    whole = df[(df["campaign"] == "site-a") & df["sleeper"].isna()].set_index("quantity")["value"]
    assert whole["rmse_before_mm"] == pytest.approx(loop["rmse_before_mm"], rel=1e-12)
    assert whole["rmse_after_mm"] == pytest.approx(loop["rmse_after_mm"], rel=1e-12)
    assert (df["quantity"] == "accepted_effect").sum() == 0  # no declared effect, none accepted
    # the raw folder through the batch's ingest gives the ratios of the file ingested before
    a = df[df["campaign"] == "site-a"].reset_index(drop=True)
    b = df[df["campaign"] == "site-b"].reset_index(drop=True)
    np.testing.assert_allclose(a["value"], b["value"], rtol=1e-9)
    ds = xr.open_dataset(out / "table.nc")
    assert ds.sizes["row"] == len(df)
    np.testing.assert_allclose(ds["value"].values, df["value"].to_numpy(), rtol=1e-12)
    ds.close()

    # rerun: done campaigns with unchanged inputs are skipped, the failure is tried again
    stamp = (out / "site-a" / "share.json").stat().st_mtime_ns
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("skipped (done, inputs unchanged)") == 2 and "broken: failed" in err
    assert (out / "site-a" / "share.json").stat().st_mtime_ns == stamp
    assert len(pd.read_csv(out / "table.csv")) == len(df)


def test_fingerprint_follows_the_inputs_and_settings(tmp_path):
    folder = tmp_path / "c"
    (folder / "data").mkdir(parents=True)
    (folder / "campaign.toml").write_text("x = 1\n")
    (folder / "data" / "a.csv").write_text("t,v\n0,1\n")
    st = BatchSettings(n_boot=10)
    fp = fingerprint(folder, st)
    assert fingerprint(folder, st) == fp
    assert fingerprint(folder, BatchSettings(n_boot=11)) != fp
    (folder / "data" / "a.csv").write_text("t,v\n0,2\n")
    assert fingerprint(folder, st) != fp
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text(json.dumps({"status": "done", "fingerprint": fp}))
    assert is_done(out, fp) and not is_done(out, fingerprint(folder, st))
    (out / "result.json").write_text(json.dumps({"status": "failed", "fingerprint": fp}))
    assert not is_done(out, fp)


def test_a_campaign_file_is_fingerprinted_by_its_provenance(tmp_path):
    nc, _, folder = campaign("sandy", n_passages=3, seed=5, write_passages=False)
    from loadshare.batch.tasks import input_digests

    prov = dict(input_digests(nc))
    raw = dict(input_digests(folder))
    assert prov and all(raw[path] == sha for path, sha in prov.items())


def test_bad_worker_count_is_one_line_error(tmp_path, capsys):
    assert main(["batch", str(tmp_path), "-o", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err
