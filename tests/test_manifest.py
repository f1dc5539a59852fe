"""campaign.toml, sensors.csv and passages.csv parsing: units, defaults, keys kept."""
import json
import math

import pytest

from campaign_builders import TOML, make_campaign
from loadshare.errors import InputError
from loadshare.ingest.manifest import G0, UNITS, read_manifest


def test_reads_everything_declared(tmp_path):
    m = read_manifest(make_campaign(tmp_path))
    assert m.campaign["id"] == "T-001"
    assert m.start_time == "2021-06-14T10:22:03Z"
    assert m.track["sleeper_spacing_m"] == 0.6
    assert m.track["gauge_m"] == 1.435  # the documented default
    assert set(m.vehicles) == {"DF4", "C70E"}
    assert m.vehicles["DF4"].axle_load_N == pytest.approx(225.6e3)  # kN -> N at the boundary
    assert [s.channel for s in m.sensors] == ["SDL1", "SDC1", "SDR1", "ACC4", "LOAD4"]
    assert [p.name for p in m.files] == ["acc.csv", "disp.csv"]
    # unknown keys are metadata, not errors
    assert m.raw["campaign"]["crew_lead"] == "kept as metadata"
    json.dumps(m.raw)


def test_unit_factors_are_si():
    assert UNITS["mm"] == ("displacement", 1e-3)
    assert UNITS["um"] == ("displacement", 1e-6)
    assert UNITS["g"] == ("acceleration", 9.80665) and G0 == 9.80665
    assert UNITS["kN"] == ("rail_seat_load", 1e3)


def test_sensor_calibration_fields(tmp_path):
    m = read_manifest(make_campaign(tmp_path))
    sdc = m.sensor("SDC1")
    assert (sdc.gain, sdc.offset, sdc.si_factor) == (2.0, 0.1, 1e-3)
    acc = m.sensor("ACC4")
    assert acc.depth_m == 0.2 and acc.si_factor == 9.80665
    assert math.isnan(m.sensor("SDL1").depth_m)


def test_crew_passages(tmp_path):
    m = read_manifest(make_campaign(tmp_path))
    p1, p2 = m.passages
    assert p1.vehicles == ("DF4", "C70E", "C70E") and p1.direction == 1 and p1.speed_kmh == 60
    assert p2.direction == -1 and math.isnan(p2.speed_kmh)


def test_toml_datetime_and_daq_files(tmp_path):
    toml = TOML.replace('start_time = "2021-06-14T10:22:03Z"', "start_time = 2021-06-14T10:22:03Z")
    toml += '\n[daq]\nfiles = ["data/disp.csv"]\n'
    folder = make_campaign(tmp_path, toml=toml,
                           sensors=["SDL1,displacement,mm,1,0,-0.75,L,,1,0"])
    m = read_manifest(folder)
    assert m.start_time == "2021-06-14T10:22:03Z"
    assert [p.name for p in m.files] == ["disp.csv"]


def test_bad_side_names_line(tmp_path):
    folder = make_campaign(tmp_path, sensors=["SDL1,displacement,mm,1,0,-0.75,X,,1,0"])
    with pytest.raises(InputError) as e:
        read_manifest(folder)
    assert e.value.line == 2 and e.value.channel == "SDL1" and "side" in e.value.message
