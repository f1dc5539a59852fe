"""share / compare / report on the command line: outputs, their contract, bad input."""
import json
import subprocess
import sys

import pytest

from loadshare.commands.cli import main
from synth_campaigns import campaign


@pytest.fixture(scope="module")
def clean_nc():
    return campaign("clean")[0]


def test_share_json_contract(clean_nc, tmp_path, capsys):
    out = tmp_path / "share.json"
    assert main(["share", str(clean_nc), "--json", str(out), "--n-boot", "100"]) == 0
    js = json.loads(out.read_text())
    for key in ("single", "dual"):
        b = js[key]
        for field in ("sleepers", "x_m", "ratio_pct", "ci95_pct", "reduced"):
            assert field in b, (key, field)
        assert len(b["ratio_pct"]) == len(b["sleepers"]) == len(b["ci95_pct"]) == len(b["x_m"])
        assert all(len(c) == 2 and c[0] <= c[1] for c in b["ci95_pct"])
    assert js["single"]["sleepers"] == ["3'", "2'", "1", "2", "3"]
    assert sum(js["single"]["ratio_pct"]) == pytest.approx(100.0)
    assert sum(js["dual"]["ratio_pct"]) == pytest.approx(200.0)
    assert js["n_passages"] == len(js["passages"]) > 0
    assert all("speed_kmh" in p for p in js["passages"])
    assert any("low-pass" in f for f in js["filtered"])
    assert js["models"]["eq1_single"]["sigma_m"] > 0
    assert "single axle" in capsys.readouterr().out


def test_report_html_is_self_contained(clean_nc, tmp_path):
    out = tmp_path / "r.html"
    pdf = tmp_path / "r.pdf"
    assert main(["report", str(clean_nc), "-o", str(out), "--pdf", str(pdf), "--n-boot", "100"]) == 0
    html = out.read_text()
    assert html.count("data:image/png;base64,") >= 4
    for needle in ("Passages", "Load sharing ratios", "Sleeper 1", "Provenance", "Data quality", "Track models"):
        assert needle in html
    assert "src='http" not in html and 'src="http' not in html
    assert pdf.read_bytes()[:4] == b"%PDF"


def test_report_accepts_a_raw_folder(tmp_path):
    _, _, folder = campaign("sandy", n_passages=3, seed=5, write_passages=False)
    out = tmp_path / "r.html"
    assert main(["report", str(folder), "-o", str(out), "--n-boot", "50"]) == 0
    assert "Sleeper load sharing" in out.read_text()


def test_compare_difference_rows(tmp_path):
    a = campaign("clean")[0]
    b = campaign("sandy")[0]
    out = tmp_path / "cmp.json"
    assert main(["compare", str(a), str(b), "--json", str(out), "--n-boot", "100"]) == 0
    d = json.loads(out.read_text())["difference"]["single"]
    assert d["sleepers"][2] == "1"
    lo, hi = d["ci95_pct"][2]
    assert lo > 5.0  # the sandy sleeper under the wheel carries clearly more
    assert lo <= d["difference_pct"][2] <= hi


@pytest.mark.parametrize("argv", [["share", "no-such-file.nc"], ["report", "no-such-folder"]])
def test_missing_input_is_one_line_exit_2(argv, tmp_path):
    r = subprocess.run([sys.executable, "-m", "loadshare", *argv], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "no such file" in r.stderr
    assert "Traceback" not in r.stderr


def test_not_a_netcdf_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.nc"
    bad.write_text("time_s,SDL1\n0,1\n")
    out = tmp_path / "o.json"
    r = subprocess.run([sys.executable, "-m", "loadshare", "share", str(bad), "--json", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "bad.nc" in r.stderr
    assert not out.exists()
