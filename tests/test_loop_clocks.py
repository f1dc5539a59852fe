"""The displacement clocks referred to the rail-seat load clock: the delay fit and the
restating of an accepted offset (the field-path case is in test_loop_synth.py)."""
import numpy as np
import pytest

from loadshare.loop.clocks import load_delay, referred_time_offset


def _pulse_train(t, times, width=0.08):
    return sum(np.exp(-0.5 * ((t - tj) / width) ** 2) for tj in times)


def test_load_delay_recovers_a_sub_sample_shift_with_zero_and_scale():
    t = np.arange(0.0, 4.0, 0.01)           # the loop's 100 Hz time base
    axles = [1.0, 1.15, 2.4, 2.55]
    m = 1e-3 * _pulse_train(t, axles)        # modelled displacement [m]
    rng = np.random.default_rng(3)
    q = 3.0e3 + 60e6 * 1e-3 * _pulse_train(t - 0.0037, axles) + rng.normal(0, 200.0, t.size)
    s, b, sigma = load_delay(t, q, m)
    assert s == pytest.approx(0.0037, abs=3 * sigma)
    assert sigma < 2e-4
    assert b == pytest.approx(60e6, rel=0.02)


def test_load_delay_refuses_what_is_no_view_of_the_displacement():
    t = np.arange(0.0, 4.0, 0.01)
    m = 1e-3 * _pulse_train(t, [1.0, 2.0])
    assert load_delay(t, -m * 1e6, m) is None               # falls as the sleeper goes down
    assert load_delay(t[:10], m[:10] * 1e6, m[:10]) is None  # too few samples
    assert load_delay(t, np.zeros_like(t), np.zeros_like(t)) is None


def _clock(file, stream, off, lo, hi):
    return {"file": file, "stream": stream, "offset_ms": off, "range_ms": [lo, hi],
            "significant": lo > 0 or hi < 0}


def test_an_offset_fitted_on_the_clock_that_agrees_with_the_loads_is_restated():
    clocks = {"files": [_clock("data/dispA.csv", "a", -6.5, -8.0, -5.2),
                        _clock("data/dispB.csv", "b", 0.5, -1.0, 1.8)]}
    r = referred_time_offset({"stream": "b"}, 7.0, clocks)
    assert r["where"] == {"file": "data/dispA.csv"} and r["offset_ms"] == -7.0
    assert r["against_ms"] == -6.5 and r["range_ms"] == [-8.0, -5.2]
    # several files of one stream are named by the stream
    many = {"files": [_clock(f"run0{k}_A.csv", "a", -6.5, -8.0, -5.2) for k in range(3)]
            + [_clock(f"run0{k}_B.csv", "b", 0.4, -1.1, 1.7) for k in range(3)]}
    assert referred_time_offset({"stream": "b"}, 7.0, many)["where"] == {"stream": "a"}


def test_the_clocks_that_do_not_decide_leave_the_offset_as_fitted():
    agree = {"files": [_clock("A.csv", "a", 0.5, -1.0, 1.8), _clock("B.csv", "b", 4.5, 3.0, 5.1)]}
    # the shifted stream is the one off the load clock: nothing to restate
    assert referred_time_offset({"stream": "b"}, 4.0, agree) is None
    # a third clock that agrees with neither: no single other clock takes the offset
    three = {"files": [_clock("A.csv", "a", -6.5, -8.0, -5.2), _clock("B.csv", "b", 0.5, -1.0, 1.8),
                       _clock("C.csv", "c", 0.2, -1.3, 1.5)]}
    assert referred_time_offset({"stream": "b"}, 7.0, three) is None
    # the others off the load clock with the same sign as the fitted offset: not the same fit
    same_sign = {"files": [_clock("A.csv", "a", 6.5, 5.2, 8.0), _clock("B.csv", "b", 0.5, -1.0, 1.8)]}
    assert referred_time_offset({"stream": "b"}, 7.0, same_sign) is None
    assert referred_time_offset({"stream": "b"}, 7.0, None) is None
