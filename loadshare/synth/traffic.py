"""The traffic of a synthetic campaign: which train passes, how loaded, how fast.

Per passage (deterministic for the campaign seed):

* consist: fixed traffic cycles ``SynthConfig.consist_list()``; mixed
  traffic draws ``n_l`` locomotives at the head (uniform integer in
  ``locos_range``), ``n_w`` wagons (uniform in ``wagons_range``) each of a
  type drawn uniformly from ``wagon_types``, and one more locomotive at the
  rear with probability ``rear_loco_fraction``; the consist is written in
  the field grammar with runs collapsed (``DF4*2+C70E*3+X6*2+DF4``);
* load state: with probability ``load_mix`` the wagons are mixed (each one
  loaded with probability 1/2, redrawn until both states occur when there
  are two wagons or more: class ``M``), otherwise all loaded (``L``, with
  probability ``loaded_fraction``) or all empty (``E``); locomotives are
  always at their service load;
* direction ``+1`` with probability ``direction_mix``;
* speed ``v_1`` uniform in ``speed_kmh_range``: the speed at the instant the
  first axle is above Sleeper 1 (``x = 0``);
* acceleration: with probability ``accel_fraction`` a constant rate of
  magnitude uniform in ``accel_range_mps2``, braking (negative) with
  probability ``brake_fraction``; 0 otherwise.
"""
from __future__ import annotations

import numpy as np

from loadshare.ingest.consist import parse_consist
from loadshare.passages.consist_alignment import consist_text
from loadshare.synth.vehicles import VEHICLE_TABLES, is_wagon


def draw_mixed_consist(cfg, rng: np.random.Generator) -> list:
    """Vehicle names of one random train of mixed traffic (front to back)."""
    n_l = int(rng.integers(cfg.locos_range[0], cfg.locos_range[1] + 1))
    n_w = int(rng.integers(cfg.wagons_range[0], cfg.wagons_range[1] + 1))
    wagons = [cfg.wagon_types[int(i)] for i in rng.integers(0, len(cfg.wagon_types), n_w)]
    rear = [cfg.loco_type] if rng.uniform() < cfg.rear_loco_fraction else []
    return [cfg.loco_type] * max(n_l, 1) + wagons + rear


def draw_load_state(names, all_loaded: bool, mix_p: float, rng: np.random.Generator):
    """Per-vehicle loaded flags and the train's load class ``"L"``, ``"E"`` or ``"M"``."""
    wagon = [is_wagon(n) for n in names]
    n_w = sum(wagon)
    if n_w and rng.uniform() < mix_p:
        flags = rng.uniform(size=n_w) < 0.5
        if n_w >= 2 and (flags.all() or not flags.any()):
            flags[int(rng.integers(0, n_w))] ^= True
    else:
        flags = np.full(n_w, bool(all_loaded))
    it = iter(flags.tolist())
    per_vehicle = [bool(next(it)) if w else True for w in wagon]
    return per_vehicle, load_class([f for f, w in zip(per_vehicle, wagon) if w])


def load_class(wagons_loaded) -> str:
    """``"L"`` all wagons loaded (also a train without wagons), ``"E"`` all empty, ``"M"`` mixed."""
    w = list(wagons_loaded)
    if all(w):
        return "L"
    if not any(w):
        return "E"
    return "M"


def draw_accel(cfg, rng: np.random.Generator) -> float:
    """Constant acceleration [m/s^2] of one passage (0, or a rate of either sign)."""
    if rng.uniform() >= cfg.accel_p:
        return 0.0
    mag = float(rng.uniform(*cfg.accel_range_mps2))
    return -mag if rng.uniform() < cfg.brake_fraction else mag


def draw_passages(cfg, rng: np.random.Generator, rng_traffic: np.random.Generator) -> list:
    """The passages of a campaign before the dynamics (see the module doc).

    ``rng`` draws speed, direction, the all-loaded flag and the start-time
    jitter in that order (the campaigns of fixed traffic without load mixing
    or acceleration are those of earlier versions); ``rng_traffic`` draws
    everything else.
    """
    consists = cfg.consist_list()
    interval = cfg.interval_s
    out = []
    for k in range(cfg.n_passages):
        lo, hi = cfg.speed_kmh_range
        v_kmh = float(rng.uniform(lo, hi))
        direction = 1 if rng.uniform() < cfg.direction_mix else -1
        loaded = bool(rng.uniform() < cfg.loaded_fraction)
        jitter = float(rng.uniform(-0.1, 0.1) * interval)
        if cfg.traffic == "mixed":
            names = draw_mixed_consist(cfg, rng_traffic)
            consist = consist_text(names)
        else:
            consist = consists[k % len(consists)]
            names = parse_consist(consist, VEHICLE_TABLES)
        flags, klass = draw_load_state(names, loaded, cfg.load_mix_p, rng_traffic)
        accel = draw_accel(cfg, rng_traffic)
        out.append({"passage": f"run{k + 1:02d}", "index": k, "consist": consist, "vehicles": names,
                    "direction": direction, "speed_mps": v_kmh / 3.6, "speed_kmh_crew": 5.0 * round(v_kmh / 5.0),
                    "accel_mps2": accel, "vehicle_loaded": flags, "load": klass, "loaded": klass == "L",
                    "t_record_start_s": round(10.0 + k * interval + (jitter if k else 0.0), 3)})
    return out
