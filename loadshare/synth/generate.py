"""Campaign generation: config -> passages -> dynamics -> sensor logs + truth.

Per passage (drawn by :mod:`loadshare.synth.traffic`) the track (with the
campaign's effects) is integrated in time with the moving wheels of the
train (:mod:`loadshare.synth.dynamics`) at the accelerometer rate, the
train running at constant acceleration (:mod:`loadshare.synth.kinematics`,
0 for most); displacement and load channels are brought to the
displacement rate by a polyphase anti-aliasing resampler (as a DAQ's
decimation filter does).  Each passage has ``lead_in_s`` / ``lead_out_s``
of quiet track around the train; the DAQ modules log it in files of their
own (triggered logs) or in long files with the quiet track between the
trains (continuous logs; :mod:`loadshare.synth.recording`), in the raw
values of :mod:`loadshare.synth.daq`.

True axle times: with ``v_0`` the speed and ``x_f0`` the front coupler
position at the start of the simulation, axle ``j`` (``w_j`` behind the
front coupler) is above sleeper ``k`` at ``x_k`` after rolling ``D = d (x_k -
x_f0) + w_j``, at ``t = t_0 + 2 D / (v_0 + sqrt(v_0^2 + 2 a D))``.

True sharing ratios (``OUT.truth.json``) come from the static response of
the same track (effects included):

* single axle: one axle of ``Q = 225.6 kN`` (split left/right as the
  passages' lateral balance) standing above instrumented sleeper ``k``;
  ``share_pct`` = support reaction of each neighbour (both halves) / Q,
  labelled ``3', 2', 1, 2, 3`` around the loaded sleeper ``1`` (``2`` is the
  next label, at ``x - s``); ``eq2_pct`` the same normalised over the five
  (the paper's Eq. 2);
* dual axle: an isolated C70E bogie (1.83 m) in the paper's two
  configurations (step 1: wheel A 30 mm ahead of Sleeper 1, wheel B above
  Sleeper 4; step 2: A above Sleeper 1, B 30 mm past Sleeper 4); sleepers
  ``1..6`` from step 1, ``5', 6'`` are sleepers ``5, 6`` of step 2 mirrored
  about the bogie centre; normalised to 200 % as the paper does.
"""
from __future__ import annotations

import time as _time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from loadshare.errors import InputError
from loadshare.synth.config import SynthConfig
from loadshare.synth.daq import invert, is_inverted, output_unit, unit_factor, written_calibration
from loadshare.synth.dynamics import Observables, PassageSimulator
from loadshare.synth.effects import flat_depth, parse_effects
from loadshare.synth.irregularity import rail_roughness
from loadshare.synth.kinematics import rate_limit, start_speed, travel_time
from loadshare.synth.recording import clock_quantum, quantise_time, record, recording_groups
from loadshare.synth.sensors import N_INSTRUMENTED, default_channels, label_x
from loadshare.synth.track import TrackModel
from loadshare.synth.traffic import draw_passages
from loadshare.synth.vehicles import VEHICLE_TABLES, is_wagon, train_wheels

NOMINAL_AXLE_N = 225.6e3
BOGIE_C70E_M = 1.83


@dataclass
class SynthResult:
    """A generated campaign in memory (write it with ``write_campaign``).

    ``logs``: list of dicts ``{"stem", "module", "passage", "passages", "t0_s",
    "dt_s", "n", "channels": {name: raw values}, "decimals", "unit",
    "raw_values", "time_jitter_s"}`` (``t0_s`` the module's clock at the
    first sample, clock offset included; ``passage`` the passage of a
    triggered log, ``None`` for a continuous one, ``passages`` the passages
    it holds; raw values in the kind of ``config.raw_values``, NaN for a
    dropout; ``time_jitter_s`` the stamp deviations of the time column or
    ``None``; see :func:`loadshare.synth.recording.record`); ``channels``:
    the sensor list with the *written* unit and calibration (``physical =
    gain * raw + offset``); ``passages``: per-passage truth (keys in
    ``TRUTH_DEFINITIONS``); ``truth``: the JSON truth; ``truth_arrays``:
    dict of arrays for ``OUT.truth.nc``.
    """

    config: SynthConfig
    channels: list
    logs: list
    passages: list
    truth: dict
    truth_arrays: dict
    manifest: dict
    timing_s: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------- track
def build_track(cfg: SynthConfig, effects=None):
    """Track model, effect set and nonlinear laws of a configuration."""
    p = cfg.track
    ns, a = p.n_sleepers, p.sleeper_spacing_m
    centre = -0.5 * (N_INSTRUMENTED - 1) * a
    x_first = centre - (ns // 2) * a
    x_sl = x_first + a * np.arange(ns)
    chans = default_channels(cfg.channel_prefix, a, cfg.acc_depth_m, np.random.default_rng(0))
    es = parse_effects(cfg.effects if effects is None else effects, x_sl, a, chans, cfg.n_passages)
    kb = p.ballast_k_N_m * es.stiffness_factor
    cb = p.ballast_c_Ns_m * es.damping_factor + es.damping_extra
    tm = TrackModel(p, x_first, kb, cb)
    laws = es.laws(kb, cb)
    return tm, es, laws


def instrumented_index(tm: TrackModel, label: str) -> int:
    return tm.sleeper_index(label_x(label, tm.params.sleeper_spacing_m))


def static_sharing(tm: TrackModel, laws, left_fraction=0.5, Q=NOMINAL_AXLE_N) -> dict:
    """True single- and dual-axle sharing ratios of the track (see module doc)."""
    a = tm.params.sleeper_spacing_m
    labels5 = ["3'", "2'", "1", "2", "3"]
    by = {}
    eq2_all = []
    for k in range(1, N_INSTRUMENTED + 1):
        x = label_x(str(k), a)
        _, R = tm.static([(0, x, left_fraction * Q), (1, x, (1 - left_fraction) * Q)], laws)
        i = tm.sleeper_index(x)
        # labels increase toward -x: "2" is at x - a, "2'" at x + a
        share = np.array([R[i + d].sum() for d in (2, 1, 0, -1, -2)]) / Q * 100.0
        eq2 = share / share.sum() * 100.0
        eq2_all.append(eq2)
        by[str(k)] = {"share_pct": _r(share), "eq2_pct": _r(eq2),
                      "left_half_pct": _r([R[i + d, 0] / Q * 100 for d in (2, 1, 0, -1, -2)]),
                      "right_half_pct": _r([R[i + d, 1] / Q * 100 for d in (2, 1, 0, -1, -2)])}
    single = {"labels": labels5, "axle_load_kN": Q / 1e3, "by_sleeper": by,
              "mean_eq2_pct": _r(np.mean(eq2_all, axis=0))}
    # dual axle
    xa1, xa2 = 0.030, 0.0
    steps = []
    for xa in (xa1, xa2):
        xb = xa - BOGIE_C70E_M
        loads = []
        for xw in (xa, xb):
            loads += [(0, xw, left_fraction * Q), (1, xw, (1 - left_fraction) * Q)]
        _, R = tm.static(loads, laws)
        steps.append({str(k): float(R[tm.sleeper_index(label_x(str(k), a))].sum() / Q * 100)
                      for k in range(1, N_INSTRUMENTED + 1)})
    paper = np.array([steps[1]["6"], steps[1]["5"]] + [steps[0][str(k)] for k in range(1, 7)])
    # one static bogie: Wheel A above Sleeper 1, Wheel B behind it; 6' and 5' ahead of A
    loads = []
    for xw in (0.0, -BOGIE_C70E_M):
        loads += [(0, xw, left_fraction * Q), (1, xw, (1 - left_fraction) * Q)]
    _, R = tm.static(loads, laws)
    vals = np.array([R[tm.sleeper_index(x)].sum() for x in np.array([2, 1, 0, -1, -2, -3, -4, -5]) * a])
    dual = {"labels": ["6'", "5'", "1", "2", "3", "4", "5", "6"], "ratios_pct": _r(vals / vals.sum() * 200.0),
            "configuration": "Wheel A above Sleeper 1, Wheel B one bogie spacing behind it",
            "paper_two_step_pct": _r(paper / paper.sum() * 200.0),
            "step1": {"wheel_A_x_m": xa1, "wheel_B_x_m": xa1 - BOGIE_C70E_M, "share_pct": _rd(steps[0])},
            "step2": {"wheel_A_x_m": xa2, "wheel_B_x_m": xa2 - BOGIE_C70E_M, "share_pct": _rd(steps[1])},
            "bogie_axle_spacing_m": BOGIE_C70E_M}
    return {"single_axle": single, "dual_axle": dual}


def _r(v, nd=4):
    return [round(float(x), nd) for x in np.asarray(v).ravel()]


def _rd(d, nd=4):
    return {k: round(float(v), nd) for k, v in d.items()}


# ----------------------------------------------------------------------------- passages
def _observables(tm: TrackModel, sim: PassageSimulator, chans):
    rows = []
    p = tm.params
    for c in chans:
        s = instrumented_index(tm, c.sleeper)
        if c.quantity == "displacement":
            d, w = tm.sleeper_point(s, c.y_m)
            rows.append((c.name, d, w, (1.0, 0.0, 0.0), None))
        elif c.quantity == "rail_seat_load":
            d, w = tm.seat(s, 0 if c.side == "L" else 1)
            rows.append((c.name, d, w, (p.pad_k_N_m, p.pad_c_Ns_m, 0.0), None))
        else:
            d, w = tm.sleeper_point(s, c.y_m)
            rows.append((c.name, d, w, (0.0, 0.0, 1.0), None))
    for k in range(1, N_INSTRUMENTED + 1):
        s = instrumented_index(tm, str(k))
        for side in (0, 1):
            d, w = tm.half(s, side)
            rows.append((f"R{k}{'LR'[side]}", d, w, (tm.ballast_k[s, side], tm.ballast_c[s, side], 0.0),
                         sim.nl_index(s, side)))
    return Observables.build(rows)


def plan_motion(tm: TrackModel, lay, pas: dict, fs: float) -> dict:
    """Start position, start speed, acceleration and steps of one passage.

    The simulation starts with the front coupler at the entry end of the
    model track (``x_front0``) and ends when the last axle is 5 cm past its
    exit end.  ``pas["speed_mps"]`` is the speed when the first axle is above
    Sleeper 1 (``x = 0``), a rolled distance ``s_1`` after the start, so the
    start speed is ``sqrt(v_1^2 - 2 a s_1)`` (:mod:`loadshare.synth.kinematics`).
    The rate is limited so that the speed stays above ``v_1 / 2`` on the
    model track (:func:`~loadshare.synth.kinematics.rate_limit`).
    """
    d = pas["direction"]
    x0r, x1r = float(tm.x_nodes[0]), float(tm.x_nodes[-1])
    x_front0 = x0r if d > 0 else x1r
    s1 = d * (0.0 - x_front0) + float(lay.offset_m[0])
    total = (x1r - x0r) + float(lay.offset_m[-1]) + 0.05
    v1, a = float(pas["speed_mps"]), float(pas["accel_mps2"])
    if a != 0.0:
        cap = rate_limit(v1, total - s1 if a < 0 else s1)
        a = float(np.clip(a, -cap, cap))
    v0 = start_speed(v1, a, s1)
    n_sim = int(np.ceil(float(travel_time(total, v0, a)) * fs)) + 1
    return {"x_front0_m": x_front0, "v0_mps": v0, "accel_mps2": a, "n_sim": n_sim}


def _simulate_one(cfg, tm, sim, obs, es, pas, rough, rough_x0, rough_dx, rng):
    fs = cfg.acc_rate_hz
    dt = 1.0 / fs
    names, lay, loads, wh = train_wheels(pas["consist"], pas["vehicle_loaded"], es.left_fraction)
    for fl in es.flats:
        if pas["index"] not in fl["passages"]:
            continue
        if fl["by"] == "axle":
            axles = [a for a in fl["index"] if a < lay.n_axles]
        else:
            axles = [a for a in range(lay.n_axles) if lay.vehicle_index[a] in fl["index"]]
        for a in axles:
            for side in fl["sides"]:
                j = 2 * a + side
                D = wh.diameter_m[j]
                wh.flat_len_m[j] = fl["length_m"]
                wh.flat_depth_m[j] = fl["depth_m"] if fl["depth_m"] is not None else flat_depth(fl["length_m"], D)
                wh.flat_phase_m[j] = rng.uniform(0.0, np.pi * D)
    mo = pas["motion"]
    direction, x_front0, n_sim = pas["direction"], mo["x_front0_m"], mo["n_sim"]
    out, newton = sim.run(wh, mo["v0_mps"], direction, x_front0, n_sim, rough, rough_x0, rough_dx, obs,
                          accel=mo["accel_mps2"])
    n_lead = int(round(cfg.lead_in_s * fs))
    n_tail = int(round(cfg.lead_out_s * fs))
    up = Fraction(cfg.disp_rate_hz / cfg.acc_rate_hz).limit_denominator(50)
    total = n_lead + 1 + n_sim + n_tail
    total = int(np.ceil(total / up.denominator) * up.denominator)
    full = np.zeros((total, out.shape[1]))
    full[n_lead + 1:n_lead + 1 + n_sim] = out
    t_sim0 = pas["t_record_start_s"] + n_lead * dt
    # true axle times above each instrumented sleeper: the rolled distance
    # from the start to axle j above x_k is d (x_k - x_front0) + w_j
    a = tm.params.sleeper_spacing_m
    times = {}
    for k in range(1, N_INSTRUMENTED + 1):
        xk = label_x(str(k), a)
        tau = travel_time(direction * (xk - x_front0) + lay.offset_m, mo["v0_mps"], mo["accel_mps2"])
        times[str(k)] = [round(float(t_sim0 + tk), 6) for tk in tau]
    return {"full": full, "n_total": total, "newton": newton, "layout": lay, "names": names, "loads": loads,
            "axle_times_s": times, "t_sim0": t_sim0, "wheels": wh}


def _schedule(cfg, tm, passages):
    """Motion of each passage and record start times: a recording starts on a
    sample of both clocks, at least 5 s after the previous one ended."""
    fs = cfg.acc_rate_hz
    quantum = clock_quantum(cfg.acc_rate_hz, cfg.disp_rate_hz)
    t_free = -np.inf
    for pas in passages:
        lay = train_wheels(pas["consist"], True)[1]
        pas["motion"] = plan_motion(tm, lay, pas, fs)
        dur = cfg.lead_in_s + cfg.lead_out_s + pas["motion"]["n_sim"] / fs
        pas["t_record_start_s"] = quantise_time(max(pas["t_record_start_s"], t_free + 5.0), quantum)
        t_free = pas["t_record_start_s"] + dur + 1.0


def generate(config: SynthConfig) -> SynthResult:
    """Generate a synthetic campaign in memory (deterministic for ``config.seed``)."""
    from scipy.signal import resample_poly

    t_start = _time.perf_counter()
    cfg = config
    cfg.validate()
    ss = np.random.SeedSequence(int(cfg.seed))
    rng_cal, rng_rough, rng_pas, rng_drift, *rng_noise = [np.random.default_rng(s) for s in
                                                          ss.spawn(4 + 2 * cfg.n_passages)]
    # streams added later draw from later children, so the older ones keep their numbers
    rng_traffic, rng_daq = [np.random.default_rng(s) for s in ss.spawn(2)]
    tm, es, laws = build_track(cfg)
    a = tm.params.sleeper_spacing_m
    chans = default_channels(cfg.channel_prefix, a, cfg.acc_depth_m, rng_cal)
    for pat in cfg.inverted_channels:
        if not any(is_inverted(c.name, [pat]) for c in chans):
            raise InputError(f"inverted channel pattern {pat!r} matches no channel "
                             f"(channels: {', '.join(c.name for c in chans)})", key="inverted_channels")
    for c in chans:
        if is_inverted(c.name, cfg.inverted_channels):
            invert(c)
    fs = cfg.acc_rate_hz
    sim = PassageSimulator(tm, 1.0 / fs, laws)
    obs = _observables(tm, sim, chans)
    rough_dx = 0.001
    rough_x0 = tm.x_nodes[0] - 0.1
    rough = np.vstack([rail_roughness(rng_rough, rough_x0, tm.x_nodes[-1] - tm.x_nodes[0] + 0.2, rough_dx,
                                      cfg.roughness_rms_um * 1e-6, *cfg.roughness_lambda_m) for _ in range(2)])
    passages = draw_passages(cfg, rng_pas, rng_traffic)
    _schedule(cfg, tm, passages)
    t_setup = _time.perf_counter()

    def one(k):
        return _simulate_one(cfg, tm, sim, obs, es, passages[k], rough, rough_x0, rough_dx, rng_noise[2 * k])

    if cfg.n_jobs > 1 and cfg.n_passages > 1:
        with ThreadPoolExecutor(max_workers=int(cfg.n_jobs)) as ex:
            sims = list(ex.map(one, range(cfg.n_passages)))
    else:
        sims = [one(k) for k in range(cfg.n_passages)]
    t_dyn = _time.perf_counter()

    up = Fraction(cfg.disp_rate_hz / cfg.acc_rate_hz).limit_denominator(50)
    col = {n: i for i, n in enumerate(obs.names)}
    acc_att = np.exp(-cfg.acc_depth_m / cfg.acc_attenuation_depth_m)
    slow_cols = [col[c.name] for c in chans if c.quantity != "acceleration"]
    fast_cols = [col[c.name] for c in chans if c.quantity == "acceleration"]
    pieces, ptruth = [], []
    tr_time, tr_reac, tr_disp, tr_load, tr_pass = [], [], [], [], []
    tr_time_acc, tr_acc = [], []
    disp_names = [c.name for c in chans if c.quantity == "displacement"]
    for k, (pas, res) in enumerate(zip(passages, sims)):
        full = res["full"]
        slow = resample_poly(full, up.numerator, up.denominator, axis=0)
        n_slow = slow.shape[0]
        t_rec = pas["t_record_start_s"]
        t_fast = t_rec + np.arange(res["n_total"]) / fs
        t_slow = t_rec + np.arange(n_slow) / cfg.disp_rate_hz
        pieces.append({"slow": slow[:, slow_cols], "fast": full[:, fast_cols]})
        ptruth.append(_passage_truth(pas, res, t_rec, float(t_fast[-1])))
        tr_time.append(t_slow)
        tr_pass.append(np.full(n_slow, k, dtype=np.int32))
        tr_reac.append(np.stack([[slow[:, col[f"R{j}{s}"]] for s in "LR"] for j in range(1, N_INSTRUMENTED + 1)],
                                axis=0).transpose(2, 0, 1))
        tr_disp.append(np.stack([[slow[:, col[f"{cfg.channel_prefix}D{s}{j}"]] for s in "LCR"]
                                 for j in range(1, N_INSTRUMENTED + 1)], axis=0).transpose(2, 0, 1))
        tr_load.append(np.stack([slow[:, col[c.name]] for c in chans if c.quantity == "rail_seat_load"], axis=1))
        tr_time_acc.append(t_fast)
        tr_acc.append(np.stack([full[:, col[c.name]] * acc_att for c in chans if c.quantity == "acceleration"],
                               axis=1))
        sims[k] = None  # the state history at the integration rate is no longer needed
    logs = []
    drift_state = {}
    for g, group in enumerate(recording_groups(cfg.n_passages, cfg.log_layout, cfg.passages_per_log)):
        logs += record(cfg, chans, es, passages, pieces, group, g, rng_noise[2 * group[0] + 1], rng_drift, rng_daq,
                       drift_state, acc_att)
        for k in group:
            pieces[k] = None
    for pt in ptruth:
        pt["files"] = [lg["stem"] for lg in logs if pt["passage"] in lg["passages"]]
    # calibration as written in sensors.csv (a wrong gain is the effect)
    true_cal, written = {}, []
    for c in chans:
        u = output_unit(c.quantity, cfg.disp_unit, cfg.acc_unit)
        g_true, o_true = written_calibration(c.gain, c.offset, cfg.raw_values, unit_factor(c.quantity, u),
                                             cfg.adc_bits, cfg.adc_range_V)
        c2 = type(c)(**{**c.__dict__})
        c2.unit = u
        c2.gain = g_true * es.gain_factor.get(c.name, 1.0)
        c2.offset = o_true
        true_cal[c.name] = (g_true, o_true)
        written.append(c2)
    sharing = static_sharing(tm, laws, es.left_fraction)
    t_stat = _time.perf_counter()
    manifest = campaign_manifest(cfg, logs, passages)
    truth = {
        "format": "loadshare-synth-truth", "version": 2,
        "campaign_id": manifest["campaign"]["id"], "section": cfg.section, "seed": int(cfg.seed),
        "effects": [dict(e) for e in es.effects],
        "units": {"speed_mps": "m/s", "accel_mps2": "m/s2", "axle_times_s": "s since campaign start_time",
                  "share_pct": "% of axle load", "support_reaction": "N",
                  "sleeper_displacement": "m, positive downward",
                  "axle_load_kN": "kN"},
        "definitions": TRUTH_DEFINITIONS,
        "traffic": {"mode": cfg.traffic, "load_mix": cfg.load_mix_p, "accel_fraction": cfg.accel_p,
                    "accel_range_mps2": list(cfg.accel_range_mps2), "brake_fraction": cfg.brake_fraction},
        "daq": {"log_layout": cfg.log_layout, "raw_values": cfg.raw_values, "disp_unit": cfg.disp_unit,
                "acc_unit": cfg.acc_unit, "time_jitter": cfg.time_jitter, "dropout_fraction": cfg.dropout_fraction,
                "disp_rate_hz": cfg.disp_rate_hz, "acc_rate_hz": cfg.acc_rate_hz,
                "files": {lg["stem"]: lg["passages"] for lg in logs}},
        "track": {"sleeper_spacing_m": a, "n_sleepers": tm.params.n_sleepers,
                  "elements_per_bay": tm.params.elements_per_bay, "rail_EI_Nm2": tm.params.rail_EI,
                  "rail_mass_kg_m": tm.params.rail_mass_kg_m, "pad_k_N_m": tm.params.pad_k_N_m,
                  "pad_c_Ns_m": tm.params.pad_c_Ns_m, "sleeper_mass_kg": tm.params.sleeper_mass_kg,
                  "ballast_k_N_m": {str(k): _r(tm.ballast_k[instrumented_index(tm, str(k))], 6)
                                    for k in range(1, N_INSTRUMENTED + 1)},
                  "ballast_c_Ns_m": {str(k): _r(tm.ballast_c[instrumented_index(tm, str(k))], 6)
                                     for k in range(1, N_INSTRUMENTED + 1)},
                  "roughness_rms_um": cfg.roughness_rms_um, "roughness_lambda_m": list(cfg.roughness_lambda_m)},
        "sensors": {"true_gain": {n: g for n, (g, _) in true_cal.items()},
                    "true_offset": {n: o for n, (_, o) in true_cal.items()},
                    "written_gain": {c.name: c.gain for c in written},
                    "unit": {c.name: c.unit for c in written},
                    "inverted": [c.name for c in chans if c.gain < 0],
                    "clock_offset_s": {lg["stem"]: lg["clock_offset_s"] for lg in logs if lg["clock_offset_s"]},
                    "acc_attenuation_factor": float(acc_att)},
        "lateral_left_fraction": es.left_fraction,
        "passages": ptruth,
        **sharing,
    }
    arrays = {"time": np.concatenate(tr_time), "passage": np.concatenate(tr_pass),
              "support_reaction": np.concatenate(tr_reac), "sleeper_displacement": np.concatenate(tr_disp),
              "rail_seat_load": np.concatenate(tr_load), "time_acc": np.concatenate(tr_time_acc),
              "ballast_acceleration": np.concatenate(tr_acc), "disp_channels": disp_names}
    t_end = _time.perf_counter()
    timing = {"setup": t_setup - t_start, "dynamics": t_dyn - t_setup, "signals": t_stat - t_dyn,
              "total": t_end - t_start}
    return SynthResult(cfg, written, logs, ptruth, truth, arrays, manifest, timing)


#: meaning of the per-passage truth keys (written into OUT.truth.json)
TRUTH_DEFINITIONS = {
    "speed_mps": "train speed when the first axle is above Sleeper 1 (x = 0)",
    "accel_mps2": "constant acceleration of the train (negative: braking); speed v(t) = speed_mps + accel_mps2 "
                  "(t - axle_times_sleeper1_s[0])",
    "axle_times_s": "{sleeper label: time of each axle above that sleeper}, true clock",
    "axle_times_by_sleeper_s": "[sleeper][axle] times of each axle above each sleeper of sleeper_labels, true clock",
    "axle_times_sleeper1_s": "time of each axle above Sleeper 1, true clock",
    "vehicle_loaded": "per vehicle, front to back: loaded (locomotives always true)",
    "wagons_loaded": "per wagon (vehicles that can run empty), front to back: loaded",
    "load": "L all wagons loaded (or no wagons), E all empty, M mixed",
    "loaded": "load == 'L'",
    "axle_vehicle": "index of each axle's vehicle in the consist (0-based)",
    "axle_vehicle_type": "vehicle type of each axle",
    "axle_vehicle_axle": "[vehicle number (1-based), axle number in the vehicle (1-based), type] per axle",
    "axle_offset_m": "distance of each axle behind the first axle",
    "window_s": "[first, last] axle time above any instrumented sleeper",
    "files": "stems of the logs that hold the passage",
}


def _passage_truth(pas, res, t_rec, t_end) -> dict:
    lay = res["layout"]
    names = res["names"]
    labels = [str(k) for k in range(1, N_INSTRUMENTED + 1)]
    times = res["axle_times_s"]
    by = [times[lab] for lab in labels]
    flat = [t for row in by for t in row]
    vi = [int(v) for v in lay.vehicle_index]
    in_vehicle = [vi[:j].count(vi[j]) + 1 for j in range(len(vi))]
    flags = pas["vehicle_loaded"]
    return {"passage": pas["passage"], "consist": pas["consist"], "vehicles": names,
            "direction": pas["direction"], "speed_mps": round(pas["speed_mps"], 6),
            "speed_kmh": round(pas["speed_mps"] * 3.6, 4), "speed_kmh_crew": pas["speed_kmh_crew"],
            "accel_mps2": round(pas["motion"]["accel_mps2"], 6),
            "loaded": pas["load"] == "L", "load": pas["load"], "vehicle_loaded": list(flags),
            "wagons_loaded": [f for f, n in zip(flags, names) if is_wagon(n)],
            "t_record_start_s": t_rec, "t_record_end_s": round(t_end, 6), "files": [],
            "window_s": [min(flat), max(flat)],
            "axle_offset_m": _r(lay.relative_to_first_axle(), 6),
            "axle_load_kN": _r(res["loads"] / 1e3, 4), "axle_vehicle": vi,
            "axle_vehicle_type": [names[v] for v in vi],
            "axle_vehicle_axle": [[v + 1, i, names[v]] for v, i in zip(vi, in_vehicle)],
            "sleeper_labels": labels, "axle_times_s": times, "axle_times_by_sleeper_s": by,
            "axle_times_sleeper1_s": times["1"], "max_newton_iterations": int(res["newton"])}


def declared_vehicles(cfg: SynthConfig, passages) -> list:
    """Vehicle types campaign.toml declares: those the campaign's trains use
    (with mixed traffic every type the traffic may draw)."""
    used = {n for p in passages for n in p["vehicles"]}
    if cfg.traffic == "mixed":
        used |= {cfg.loco_type, *cfg.wagon_types}
    return [k for k in VEHICLE_TABLES if k in used]


def campaign_manifest(cfg: SynthConfig, logs, passages) -> dict:
    """The content of campaign.toml (nothing about effects)."""
    ext = "csv" if cfg.fmt == "csv" else "tdms"
    cid = cfg.campaign_id or f"SYN-{cfg.section}-{int(cfg.seed)}"
    p = cfg.track
    return {
        "campaign": {"id": cid, "section": cfg.section, "start_time": cfg.start_time,
                     "notes": "train passages over seven instrumented sleepers"},
        "track": {"sleeper_spacing_m": p.sleeper_spacing_m, "sleeper_length_m": p.sleeper_length_m,
                  "rail": "CHN60N", "rail_mass_kg_m": p.rail_mass_kg_m, "ballast_depth_m": 0.35,
                  "gauge_m": p.gauge_m},
        "vehicles": {k: dict(VEHICLE_TABLES[k]) for k in declared_vehicles(cfg, passages)},
        "daq": {"files": [f"data/{lg['stem']}.{ext}" for lg in logs]},
    }
