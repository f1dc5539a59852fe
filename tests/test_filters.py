"""The filters against their analytical gains (second-order sections)."""
import numpy as np
import pytest

from loadshare.sharing.influence import lowpass_zero_phase
from loadshare.synth.sensors import highpass_first_order

FS = 2000.0


def _gain(y, x, keep):
    return np.std(y[keep]) / np.std(x[keep])


@pytest.mark.parametrize("f", [0.5, 8.0, 40.0, 120.0])
def test_zero_phase_lowpass_gain_is_butterworth_squared(f):
    # forward and backward: |H|^2 = 1 / (1 + (tan(pi f/fs) / tan(pi fc/fs))^(2n)) after the bilinear map
    fc, n = 30.0, 4
    t = np.arange(40000) / FS
    x = np.sin(2 * np.pi * f * t)
    y = lowpass_zero_phase(x, FS, fc, order=n)
    ratio = np.tan(np.pi * f / FS) / np.tan(np.pi * fc / FS)
    keep = slice(4000, -4000)
    assert _gain(y, x, keep) == pytest.approx(1.0 / (1.0 + ratio ** (2 * n)), rel=2e-3, abs=1e-6)
    phase = np.arctan2(y[keep] @ np.cos(2 * np.pi * f * t[keep]), y[keep] @ x[keep])
    assert abs(phase) < 1e-3 or _gain(y, x, keep) < 1e-6  # zero phase where anything passes


def test_lowpass_at_a_low_cutoff_keeps_its_precision_and_gaps():
    # a 0.05 Hz cutoff at 2 kHz: the transfer-function form is off by the
    # signal's own size here, the second-order sections are not
    t = np.arange(80000) / FS
    x = 1.0 + 0.5 * np.sin(2 * np.pi * 0.002 * t)
    x[:100] = np.nan
    y = lowpass_zero_phase(x, FS, 0.05)
    assert np.isnan(y[:100]).all() and np.isfinite(y[100:]).all()
    mid = slice(x.size // 3, 2 * x.size // 3)
    np.testing.assert_allclose(y[mid], x[mid], atol=0.02)


def test_first_order_highpass_gain():
    fc = 0.3
    k = np.tan(np.pi * fc / FS)
    for f in (0.1, 0.3, 5.0):
        t = np.arange(int(40 * FS / f)) / FS
        x = np.sin(2 * np.pi * f * t)
        y = highpass_first_order(x, fc, FS)
        tt = np.tan(np.pi * f / FS)
        keep = slice(y.size // 2, None)  # past the start transient
        assert _gain(y, x, keep) == pytest.approx(tt / np.hypot(tt, k), rel=5e-3)
