"""The residual loop on synthetic campaigns with undeclared effects: a table.

For each campaign: what the generator put in (never written into the
campaign), what the loop found, the RMSE before and after [mm] and the noise
floor [mm].  Run::

    python benchmarks/loop_table.py [--passages 6] [--wagons 2] [--json out.json]

The campaigns are generated in memory and handed to the loop with the
generator's axle times (:func:`loadshare.loop.data.from_synth`).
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
    ("voided sleeper", "clean", [{"effect": "voided_sleeper", "sleeper": "3", "gap_mm": 0.5}], 3),
    ("soft sleeper", "clean", [{"effect": "support_stiffness", "sleeper": "2", "factor": 0.5}], 4),
    ("stiffness along the track", "clean",
     [{"effect": "support_stiffness", "profile": "linear", "gradient_per_m": 0.05}], 5),
    ("stiffening ballast", "sandy", [{"effect": "nonlinear_support", "w_ref_mm": 0.3, "n": 2}], 6),
    ("damped sleeper", "clean", [{"effect": "support_damping", "sleeper": "4", "factor": 6.0}], 7),
    ("drifting transducer", "clean", [{"effect": "transducer_drift", "channel": "CDL5", "rate_mm_per_h": 2.0}], 8),
    ("DAQ clock offset", "clean", [{"effect": "time_offset", "module": "modB", "offset_ms": 4.0}], 9),
    ("wrong gain", "clean", [{"effect": "channel_gain", "channel": "CDC3", "factor": 1.1}], 10),
    ("lateral imbalance", "clean", [{"effect": "lateral_imbalance", "fraction": 0.6}], 11),
    ("wheel flat (outside the library)", "clean", [{"effect": "wheel_flat", "axle": 7}], 12),
    ("voided sleeper + wrong gain", "sandy",
     [{"effect": "voided_sleeper", "sleeper": "5", "gap_mm": 0.3},
      {"effect": "channel_gain", "channel": "SDR2", "factor": 0.92}], 13),
    ("clock offset + drift", "clean",
     [{"effect": "time_offset", "module": "modB", "offset_ms": -3.0},
      {"effect": "transducer_drift", "channel": "CDC6", "rate_mm_per_h": -1.5}], 14),
]


def _fmt_effect(e):
    rest = {k: v for k, v in e.items() if k != "effect"}
    return e["effect"] + "(" + ", ".join(f"{k}={v}" for k, v in rest.items()) + ")"


def _fmt_found(j):
    out = []
    for a in j["accepted"]:
        where = ",".join(f"{k}={v}" for k, v in a["where"].items())
        pv = ",".join(f"{k}={v:.3g}" for k, v in a["params"].items() if k not in ("n", "left_fraction"))
        out.append(f"{a['effect']}({where}{'; ' if where else ''}{pv})")
    for u in j["unexplained"]:
        out.append("UNEXPLAINED " + (",".join(f"{k}={v}" for k, v in u["where"].items()) or "everywhere"))
    return "; ".join(out) or "nothing"


def run(n_passages=6, n_wagons=2, only=None):
    from loadshare.loop import run_loop
    from loadshare.loop.data import from_synth
    from loadshare.synth.config import SynthConfig
    from loadshare.synth.generate import generate

    rows = []
    for i, (name, section, effects, seed) in enumerate(CAMPAIGNS):
        if only is not None and i not in only:
            continue
        cfg = SynthConfig.preset(section, n_passages=n_passages, n_wagons=n_wagons, seed=seed, effects=effects)
        res = generate(cfg)
        t0 = time.perf_counter()
        r = run_loop(from_synth(res))
        dt = time.perf_counter() - t0
        j = r.to_json()
        rows.append({"campaign": name, "section": section,
                     "truth": "; ".join(_fmt_effect(e) for e in effects) or "none",
                     "found": _fmt_found(j), "rmse_before_mm": j["rmse_before_mm"],
                     "rmse_after_mm": j["rmse_after_mm"], "noise_floor_mm": j["noise_floor_mm"],
                     "loop_s": dt})
        print(f"{len(rows):2d}. {name}: {rows[-1]['found']}", file=sys.stderr, flush=True)
    return rows


def table(rows) -> str:
    head = "| # | campaign | truth | found by the loop | RMSE before [mm] | RMSE after [mm] | noise floor [mm] | loop [s] |"
    sep = "|---|---|---|---|---|---|---|---|"
    lines = [head, sep]
    for i, r in enumerate(rows, 1):
        lines.append(f"| {i} | {r['campaign']} ({r['section']}) | {r['truth']} | {r['found']} | "
                     f"{r['rmse_before_mm']:.4f} | {r['rmse_after_mm']:.4f} | {r['noise_floor_mm']:.4f} | "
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
