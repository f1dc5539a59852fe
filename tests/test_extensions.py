"""A newcomer's reader, loop effect and sharing step: one file each
(``tests/extensions/``), registered in that file, used by name."""
import numpy as np
import pytest

import loadshare
from loadshare.ingest.readers import read_log, readers
from synth_campaigns import campaign


def test_a_reader_in_a_file_of_its_own(tmp_path):
    from extensions import npz_log

    assert readers()["npz"] is npz_log
    t = 0.5 + np.arange(10000) / 1000.0
    p = tmp_path / "log.npz"
    np.savez(p, time_s=t, SDC1=np.sin(t))
    log = read_log(p, block_rows=1000, block_bytes=1 << 20)  # each reader takes the options it declares
    assert log.format == "npz" and log.parts[0].dt == pytest.approx(1e-3)
    blocks = list(log.parts[0].blocks(scale={"SDC1": (2.0, 1.0)}))
    assert len(blocks) == 10
    got = np.concatenate([b.values["SDC1"] for b in blocks])
    assert np.allclose(got, 2 * np.sin(t) + 1, atol=1e-6)
    # format= overrides the sniffing: the archive read as CSV fails, as CSV
    with pytest.raises(loadshare.InputError):
        read_log(p, format="csv")
    with pytest.raises(loadshare.InputError, match="unknown reader option"):
        read_log(p, block_size=3)
    with pytest.raises(loadshare.InputError, match="unknown log format 'hdf'"):
        read_log(p, format="hdf")


@pytest.fixture
def with_stiff_pair():
    from loadshare.loop import effects

    saved = list(effects._REGISTRY)
    import extensions.stiff_pair as mod

    if not any(n == "stiff_pair" for n, _, _ in effects._REGISTRY):  # imported before: register again
        effects.register_effect(mod.StiffPair, scope="sleeper")
    yield mod.StiffPair
    effects._REGISTRY[:] = saved


def test_an_effect_in_a_file_of_its_own(with_stiff_pair):
    from loadshare.loop.data import LoopData, layout_passage, paper_channels
    from loadshare.loop.effects import candidate_library, effect_names
    from loadshare.loop.model import LoopModel
    from loadshare.loop.track import track_bending_stiffness

    assert "stiff_pair" in effect_names()
    ch = paper_channels()
    p = layout_passage("p", np.linspace(0, 1, 40), [0.0], [2e5], 1, 3.0, 0.5, len(ch))
    data = LoopData(ch, [p], [str(k) for k in range(1, 8)], -0.6 * np.arange(7), 0.6,
                    track_bending_stiffness("CHN60N"), 40.0)
    model = LoopModel(data)
    lib = candidate_library(model, ["stiff_pair"])
    assert [e.sleeper for e in lib] == list(model.data.sleeper_labels)
    f = lib[0].log_factor([np.log(2.0)], model)
    assert np.count_nonzero(f) == 2 and np.allclose(f[f != 0], np.log(2.0))


def test_a_sharing_step_in_a_file_of_its_own():
    import extensions.unfiltered  # noqa: F401  (registers the step)

    from loadshare.models import GaussianSharing

    camp = loadshare.open(campaign("clean")[0], in_memory=True)
    two = loadshare.find_passages(camp).passages[:2]
    light = dict(n_boot=30, passages=two, estimators=[GaussianSharing()], rail_seat=lambda tree, res: [])
    by_name = loadshare.share(camp, zero_filter="unfiltered", **light).to_dict()
    by_config = loadshare.share(camp, lowpass_hz=None, **light).to_dict()
    for key in ("single", "dual", "models"):
        assert by_name[key] == by_config[key]
