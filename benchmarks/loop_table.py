"""The residual loop on synthetic campaigns with undeclared effects: a table.

For each campaign: what the generator put in (never written into the
campaign), what the loop found, the RMSE before and after [mm] and the noise
floor [mm].  Run::

    python benchmarks/loop_table.py [--passages 6] [--wagons 2] [--json out.json]

Every campaign goes the way of field data: generated, written in the field
format to a temporary folder, ingested, its passages found from the logs
(axle times and loads estimated, never the generator's), then the loop.
Some effects take a form the loop's library does not have, or did not
when the case was written (a one-sided void, stiffening with an exponent
other than 2, a random-walk drift, a drift that rises and falls back (a
temperature cycle), a mount creeping as a logarithm of time, wheel-flat
impacts, a step in the support's stiffness along the track, a support that
scatters from sleeper to sleeper); six controls over seeds cover clean and
sandy track.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

CAMPAIGNS = [
    ("clean control", "clean", [], 0),
    ("sandy control", "sandy", [], 1),
    ("clean control, seed 2", "clean", [], 2),
    ("sandy control, seed 3", "sandy", [], 3),
    ("clean control, seed 4", "clean", [], 4),
    ("sandy control, seed 5", "sandy", [], 5),
    ("voided sleeper", "clean", [{"effect": "voided_sleeper", "sleeper": "3", "gap_mm": 0.5}], 6),
    ("one-sided void (out of form)", "clean",
     [{"effect": "voided_sleeper", "sleeper": "5", "gap_mm": 0.3, "side": "L"}], 7),
    ("soft sleeper", "clean", [{"effect": "support_stiffness", "sleeper": "2", "factor": 0.5}], 8),
    ("sinusoidal stiffness", "clean",
     [{"effect": "support_stiffness", "profile": "sinusoidal", "amplitude": 0.35, "wavelength_m": 3.0}], 9),
    ("stiffening ballast, n = 2", "sandy", [{"effect": "nonlinear_support", "w_ref_mm": 0.3, "n": 2}], 10),
    ("stiffening ballast, n = 3 (out of form)", "sandy", [{"effect": "nonlinear_support", "w_ref_mm": 0.25, "n": 3}],
     11),
    ("drifting transducer", "clean", [{"effect": "transducer_drift", "channel": "CDL5", "rate_mm_per_h": 2.0}], 12),
    ("random-walk drift (out of form)", "clean",
     [{"effect": "transducer_drift", "channel": "CDL5", "rate_mm_per_h": 2.0, "kind": "random_walk"}], 13),
    ("temperature-cycle drift (out of form)", "clean",
     [{"effect": "transducer_drift", "channel": "CDC3", "rate_mm_per_h": 0.3, "kind": "cycle", "period_s": 3600.0}],
     23),
    ("DAQ clock offset", "clean", [{"effect": "time_offset", "module": "modB", "offset_ms": 4.0}], 14),
    ("wrong gain", "clean", [{"effect": "channel_gain", "channel": "CDC3", "factor": 1.1}], 15),
    ("lateral imbalance", "clean", [{"effect": "lateral_imbalance", "fraction": 0.6}], 16),
    ("wheel flat (out of form)", "clean", [{"effect": "wheel_flat", "axle": 7}], 17),
    ("one-sided void + wrong gain (out of form)", "sandy",
     [{"effect": "voided_sleeper", "sleeper": "5", "gap_mm": 0.3, "side": "R"},
      {"effect": "channel_gain", "channel": "SDR2", "factor": 0.92}], 18),
    ("clock offset + drift", "clean",
     [{"effect": "time_offset", "module": "modB", "offset_ms": -3.0},
      {"effect": "transducer_drift", "channel": "CDC6", "rate_mm_per_h": -1.5}], 19),
    ("stiffness gradient", "clean",
     [{"effect": "support_stiffness", "profile": "linear", "gradient_per_m": 0.06}], 20),
    ("stiffness step (out of form)", "clean",
     [{"effect": "support_stiffness", "factors": {str(k): 0.7 for k in range(5, 21)}}], 21),
    ("logarithmic creep drift (out of form)", "sandy",
     [{"effect": "transducer_drift", "channel": "SDR2", "rate_mm_per_h": 1.5, "kind": "creep",
       "time_constant_s": 1200.0}], 24),
    # sleeper-to-sleeper scatter of the support (lognormal, 20 %), no smooth form
    ("scattered sleeper stiffness (out of form)", "clean",
     [{"effect": "support_stiffness", "factors": {"1": 1.07, "2": 1.0, "3": 0.9, "4": 0.63, "5": 1.0, "6": 1.2,
                                                 "7": 1.23, "8": 0.9, "9": 1.56, "10": 1.48, "11": 0.96,
                                                 "12": 0.97}}], 25),
]


def _fmt_effect(e):
    rest = {k: v for k, v in e.items() if k != "effect"}
    return e["effect"] + "(" + ", ".join(f"{k}={v}" for k, v in rest.items()) + ")"


def _fmt_found(j):
    out = []
    for a in j["accepted"]:
        where = ",".join(f"{k}={v}" for k, v in a["where"].items())
        pv = ",".join(f"{k}={v:.3g}" for k, v in a["params"].items() if k not in ("left_fraction", "s_ref_mm"))
        out.append(f"{a['effect']}({where}{'; ' if where else ''}{pv})")
    for u in j["unexplained"]:
        out.append("UNEXPLAINED " + (",".join(f"{k}={v}" for k, v in u["where"].items()) or "everywhere"))
    return "; ".join(out) or "nothing"


def run(n_passages=6, n_wagons=2, only=None):
    import tempfile
    from pathlib import Path

    from loadshare.ingest.campaign_file import opened_campaign
    from loadshare.loop import run_loop
    from loadshare.synth.config import SynthConfig
    from loadshare.synth.generate import generate
    from loadshare.synth.writer import write_campaign

    rows = []
    for i, (name, section, effects, seed) in enumerate(CAMPAIGNS):
        if only is not None and i not in only:
            continue
        cfg = SynthConfig.preset(section, n_passages=n_passages, n_wagons=n_wagons, seed=seed, effects=effects)
        res = generate(cfg)
        with tempfile.TemporaryDirectory() as tmp:
            write_campaign(res, Path(tmp) / "camp")
            t0 = time.perf_counter()
            with opened_campaign(Path(tmp) / "camp") as tree:
                r = run_loop(tree)
            dt = time.perf_counter() - t0
        j = r.to_json()
        rows.append({"campaign": name, "section": section,
                     "truth": "; ".join(_fmt_effect(e) for e in effects) or "none",
                     "found": _fmt_found(j), "n_accepted": len(j["accepted"]),
                     "rmse_before_mm": j["rmse_before_mm"],
                     "rmse_after_mm": j.get("rmse_after_effects_mm", j["rmse_after_mm"]),
                     "noise_floor_mm": j["noise_floor_mm"],
                     "rmse_dynamic_mm": j.get("rmse_after_dynamic_load_mm") or float("nan"),
                     # the generator's rails are the section's: a fitted EI here is the model's error
                     "ei_factor": j["final_baseline"].get("EI_factor", 1.0),
                     "ei_fitted": bool(j["final_baseline"].get("EI_fitted", False)),
                     "ei_best_factor": j["final_baseline"].get("EI_best_factor"),
                     "loop_s": dt})
        print(f"{len(rows):2d}. {name}: {rows[-1]['found']}", file=sys.stderr, flush=True)
    return rows


def table(rows) -> str:
    head = ("| # | campaign | truth | found by the loop | RMSE before [mm] | RMSE after the effects [mm] | noise floor [mm] | "
            "after / floor | with dynamic load, held out / floor | rails' EI / section's (profile's best) | "
            "ingest + loop [s] |")
    sep = "|---|---|---|---|---|---|---|---|---|---|---|"
    lines = [head, sep]
    for i, r in enumerate(rows, 1):
        lines.append(f"| {i} | {r['campaign']} ({r['section']}) | {r['truth']} | {r['found']} | "
                     f"{r['rmse_before_mm']:.4f} | {r['rmse_after_mm']:.4f} | {r['noise_floor_mm']:.4f} | "
                     f"{r['rmse_after_mm'] / r['noise_floor_mm']:.2f} | "
                     f"{r['rmse_dynamic_mm'] / r['noise_floor_mm']:.2f} | "
                     f"{r['ei_factor']:.4f}{' fitted' if r['ei_fitted'] else ''} "
                     f"({'not profiled' if r['ei_best_factor'] is None else format(r['ei_best_factor'], '.4f')}) | "
                     f"{r['loop_s']:.1f} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passages", type=int, default=6)
    ap.add_argument("--wagons", type=int, default=2)
    ap.add_argument("--only", type=str, default=None, help="comma-separated campaign numbers (1-based)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    only = None if a.only is None else {int(x) - 1 for x in a.only.split(",")}
    rows = run(a.passages, a.wagons, only)
    print(table(rows))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
