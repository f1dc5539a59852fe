"""Command-line conventions: '-' is standard output and carries only the data,
progress only on a terminal, no command is a usage error, every option explained."""
import argparse
import json
import subprocess
import sys

import numpy as np
import pytest

import data_schema
from campaign_builders import make_campaign
from loadshare.commands.cli import build_parser, main
from synth_campaigns import campaign


@pytest.fixture(scope="module")
def clean_nc():
    return campaign("clean")[0]


def test_share_json_dash_is_stdout_only_json_and_no_carriage_returns(clean_nc, tmp_path):
    r = subprocess.run([sys.executable, "-m", "loadshare", "share", str(clean_nc), "--json", "-",
                        "--n-boot", "20"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)  # the whole of stdout is one JSON document
    assert sum(js["single"]["ratio_pct"]) == pytest.approx(100.0)
    assert "single axle" in r.stderr  # the summary went to stderr
    assert not (tmp_path / "-").exists()
    # stderr is a pipe here, not a terminal: no carriage-return redraws
    assert "\r" not in r.stderr and "\r" not in r.stdout


def test_two_outputs_on_stdout_is_one_line_exit_2(capsys):
    # refused before the campaign is even opened
    assert main(["report", "no-such.nc", "-o", "-", "--pdf", "-"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "standard output" in err[0] and "--output, --pdf" in err[0]


def test_dem_progress_bar_only_on_a_terminal(capsys, monkeypatch):
    from dem_core import PlaneWall, Simulation

    from loadshare.commands._output import StepProgress, progress_enabled

    sim = Simulation((0, 0, 0), (0.05, 0.05, 0.05), seed=1)
    m = sim.add_material("a", 2500.0)
    sim.set_contact(m, m, kn=5e4, ks=5e4, mu=0.3)
    sim.add_spheres(np.array([[0.025, 0.025, 0.01]]), 0.005, m)
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), m))
    sim.run(steps=300, progress=True, chunk=50)
    sim.run_to_equilibrium(max_steps=400, check_every=100, progress=True)
    assert capsys.readouterr().err == ""  # stderr is captured, not a terminal
    assert not progress_enabled()
    calls = []
    sim.run(steps=120, progress=lambda done, total, info: calls.append((done, total)), chunk=50)
    assert calls == [(50, 120), (100, 120), (120, 120)]
    bar = StepProgress()
    sim.run(steps=100, progress=bar, chunk=50)
    bar.close()
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert progress_enabled()


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    cap = capsys.readouterr()
    assert "usage: loadshare" in cap.err and "COMMAND" in cap.err and cap.out == ""
    assert main(["dem"]) == 2
    assert "SUBCOMMAND" in capsys.readouterr().err


def test_ingest_to_stdout_and_info_json(tmp_path, capsys):
    folder = make_campaign(tmp_path)
    nc = tmp_path / "piped.nc"
    with open(nc, "wb") as f:
        r = subprocess.run([sys.executable, "-m", "loadshare", "ingest", str(folder), "-o", "-"],
                           stdout=f, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "passages" in r.stderr and not (tmp_path / "-").exists()
    with data_schema.open_campaign(nc) as tree:
        assert data_schema.validate(tree) == []
    assert main(["info", str(nc), "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert set(js) == {"campaign", "streams", "channels", "findings", "passages", "vehicles", "provenance"}
    assert js["campaign"]["campaign_id"] == "T-001"
    assert js["streams"]["rate_2000hz"]["sample_rate_hz"] == 2000.0
    assert js["channels"]["SDC1"]["quantity"] == "displacement"
    assert {"gaps", "other"} <= set(js["findings"])
    assert js["passages"][0]["passage"] == "P1" and js["passages"][0]["consist"] == "DF4+C70E*2"
    assert js["provenance"] and all(len(p["sha256"]) == 64 for p in js["provenance"])
    out = tmp_path / "info.json"
    assert main(["info", str(nc), "--json", str(out)]) == 0
    assert json.loads(out.read_text()) == js


def _options(parser, name="loadshare"):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub, p in a.choices.items():
                yield from _options(p, f"{name} {sub}")
        elif not isinstance(a, argparse._HelpAction):
            yield name, "/".join(a.option_strings) or a.dest, a.help


def test_every_option_says_what_it_does():
    opts = list(_options(build_parser()))
    assert len(opts) > 60
    terse = [(cmd, opt, h) for cmd, opt, h in opts if not h or h == argparse.SUPPRESS or len(h.split()) < 3]
    assert terse == []
