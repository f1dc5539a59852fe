"""The six load stages of the paper's Fig. 21 and the energy in each (Fig. 22).

A bogie passing over a sleeper gives a sleeper (rail-seat) load with two
peaks, one per wheel.  The paper's points, found here from the load
history ``P(t)`` (N):

* A: the start of the record;
* B: the load starts rising: the last sample before the first peak at or
  below ``P_0 + rise (P_C - P_0)``, ``P_0`` the load at A;
* C: the first wheel's peak (the paper's Wheel 2);
* D: the least load between the two peaks;
* E: the second wheel's peak (Wheel 1);
* F: after E, the load first falls back to the level of B, or its least
  value before a further wheel's peak, whichever comes first;
* G: the end of the record.

Stages 1-6 are A-B (before loading), B-C (loaded by Wheel 2), C-D
(unloaded by Wheel 2), D-E (loaded by Wheel 1), E-F (unloaded by Wheel 1)
and F-G (the unloading stage: the unloaded bed settling, as A-B is the
bed before the load).  The two wheels are the two consecutive
peaks of the record (the first bogie over the sleeper): local maxima of
at least ``height`` of the largest, of prominence at least ``prominence``
of the load range, ``min_separation_s`` apart.  Wheels after E fall in
stage 6 (``LoadStages.later_wheels`` counts them): choose a record of one
bogie to compare with Fig. 21.

The energy terms (Eqs. 16-23: ``W`` boundary work, ``E_s`` strain Eq. 17,
``E_k`` kinetic Eqs. 18-19, ``E_f`` friction Eqs. 20-21, ``E_d`` dashpot
Eqs. 22-23 and local damping, ``E_g`` gravitational, rolling slip) are
cumulative changes ``E(t) - E(t_A)`` (J); a stage's share is
``E(t_end) - E(t_start)``, so the six shares add up to ``E(t_G) - E(t_A)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from loadshare.errors import InputError

POINTS = "ABCDEFG"
STAGE_NAMES = ("before loading", "loaded by wheel 2", "unloaded by wheel 2",
               "loaded by wheel 1", "unloaded by wheel 1", "unloading")


@dataclass
class LoadStages:
    """Sample indices and times (s) of the points A-G."""

    index: np.ndarray
    time: np.ndarray
    later_wheels: int = 0

    def stage_bounds(self) -> list[tuple[float, float]]:
        return [(float(self.time[k]), float(self.time[k + 1])) for k in range(6)]

    def as_dict(self) -> dict:
        return {"points": {p: float(t) for p, t in zip(POINTS, self.time)},
                "later_wheels": int(self.later_wheels),
                "stages": [{"stage": k + 1, "name": STAGE_NAMES[k], "start_s": a, "end_s": b}
                           for k, (a, b) in enumerate(self.stage_bounds())]}


def detect_stages(t, load, *, rise: float = 0.05, prominence: float = 0.05, height: float = 0.3,
                  min_separation_s: float = 0.02) -> LoadStages:
    """Points A-G of a two-wheel load history (see the module doc)."""
    from scipy.signal import find_peaks

    t = np.asarray(t, dtype=float).reshape(-1)
    p = np.asarray(load, dtype=float).reshape(-1)
    if t.size != p.size or t.size < 7:
        raise InputError(f"load history needs >= 7 samples of time and load "
                         f"(got {t.size} and {p.size})", key="load")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
        raise InputError("load history has NaN or infinite values", key="load")
    if np.any(np.diff(t) <= 0):
        raise InputError("load history times must increase strictly", key="time")
    span = float(p.max() - p.min())
    if not span > 0:
        raise InputError("the load is constant: no wheels to find", key="load")
    dt = float(np.median(np.diff(t)))
    pk, _ = find_peaks(np.concatenate([[-np.inf], p, [-np.inf]]), prominence=prominence * span,
                       height=p.min() + height * span, distance=max(1, int(min_separation_s / dt)))
    pk = pk - 1
    if pk.size < 2:
        raise InputError(f"found {pk.size} wheel peak(s) in the load history; the six stages "
                         "need a bogie's two", key="load")
    c, e = int(pk[0]), int(pk[1])
    d = c + int(np.argmin(p[c:e + 1]))
    p0 = p[0]
    level = p0 + rise * (p[c] - p0)
    below = np.nonzero(p[:c + 1] <= level)[0]
    b = int(below[-1]) if below.size else 0
    end = int(pk[2]) if pk.size > 2 else p.size - 1
    after = np.nonzero(p[e:end + 1] <= level)[0]
    f = e + int(after[0]) if after.size else (e + int(np.argmin(p[e:end + 1])) if pk.size > 2
                                              else p.size - 1)
    g = p.size - 1
    idx = np.array([0, b, c, d, e, f, g], dtype=np.int64)
    if np.any(np.diff(idx) < 0):
        raise InputError(f"load stages out of order (indices {idx.tolist()})", key="load")
    return LoadStages(index=idx, time=t[idx], later_wheels=int(pk.size - 2))


def energy_per_stage(t, energies: dict, stages: LoadStages) -> dict:
    """Each energy term's change in each of the six stages (J).

    ``energies``: name -> cumulative change since the record start (J) on
    the times ``t`` (s).  Returns name -> (6,) array; values at the stage
    points are interpolated in time."""
    t = np.asarray(t, dtype=float).reshape(-1)
    out = {}
    for name, e in energies.items():
        e = np.asarray(e, dtype=float).reshape(-1)
        if e.size != t.size:
            raise InputError(f"has {e.size} samples for {t.size} times", key=name)
        at = np.interp(stages.time, t, e)
        out[name] = np.diff(at)
    return out


def energy_at_points(t, energies: dict, stages: LoadStages) -> dict:
    """Each energy term at the points A-G (J): name -> (7,) array."""
    t = np.asarray(t, dtype=float).reshape(-1)
    return {name: np.interp(stages.time, t, np.asarray(e, dtype=float)) for name, e in energies.items()}
