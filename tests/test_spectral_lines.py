"""Spectral lines of residuals: tones are found where they are, noise has none."""
import numpy as np
import pytest

from loadshare.loop.diagnostics import spectral_lines

FS = 1000.0


def test_two_tones_in_noise_are_found_at_their_frequencies():
    rng = np.random.default_rng(3)
    t = np.arange(20000) / FS
    series = [np.sin(2 * np.pi * 37.0 * t) + 0.5 * np.sin(2 * np.pi * 110.0 * t) + 0.1 * rng.standard_normal(t.size)
              for _ in range(2)]
    series[1][:500] = np.nan  # missing samples are dropped, not spread over the spectrum
    lines = spectral_lines(series, FS, n_lines=3)
    bin_hz = FS / 1024
    found = sorted(f for f, _ in lines)
    assert len(found) == 2
    assert found[0] == pytest.approx(37.0, abs=bin_hz) and found[1] == pytest.approx(110.0, abs=bin_hz)
    # the stronger tone first; the ratio to the median level is large for both
    assert lines[0][0] == pytest.approx(37.0, abs=bin_hz) and min(r for _, r in lines) > 20


def test_white_noise_and_short_series_have_no_line():
    rng = np.random.default_rng(4)
    assert spectral_lines([rng.standard_normal(8000)], FS) == []
    assert spectral_lines([np.ones(10)], FS) == []
