"""Synthetic campaigns shared by the analysis tests, made once per test session.

Each is generated in the field format, ingested, and its passages found, so
the tests exercise the whole chain from raw logs.
"""
from __future__ import annotations

import functools
import json
import shutil
import tempfile
from pathlib import Path

_ROOT = Path(tempfile.mkdtemp(prefix="loadshare-test-campaigns-"))


@functools.lru_cache(maxsize=None)
def campaign(section: str, n_passages: int = 5, seed: int = 11, write_passages: bool = True,
             fmt: str = "csv", effects: tuple = ()):
    """(path of the ingested netCDF, truth dict) of a synthetic campaign."""
    from loadshare.ingest.campaign_writer import ingest_campaign
    from loadshare.passages.finder import annotate
    from loadshare.synth import SynthConfig, generate, write_campaign

    name = f"{section}-{n_passages}-{seed}-{int(write_passages)}-{fmt}-{abs(hash(effects)) % 10**8}"
    folder = _ROOT / name
    cfg = SynthConfig.preset(section, n_passages=n_passages, seed=seed, fmt=fmt,
                             write_passages=write_passages, effects=[dict(e) for e in effects])
    write_campaign(generate(cfg), folder)
    nc = _ROOT / f"{name}.nc"
    ingest_campaign(folder, nc, progress=False)
    annotate(nc)
    truth = json.loads(Path(f"{folder}.truth.json").read_text())
    return nc, truth, folder


def cleanup():
    shutil.rmtree(_ROOT, ignore_errors=True)
