"""``loadshare synth OUT_DIR``: generate a synthetic field campaign.

Example::

    loadshare synth out/sandy --section sandy --passages 10 --seed 1 --format csv \\
        --effect voided_sleeper:sleeper=3,gap_mm=0.6 --effect lateral_imbalance:fraction=0.55

Writes ``OUT_DIR/`` in the field format and ``OUT_DIR.truth.json`` /
``OUT_DIR.truth.nc`` beside it.
"""
from __future__ import annotations

import json
import time

from ..errors import InputError


def _value(text: str):
    t = text.strip()
    if t.startswith("[") or t.startswith("{"):
        try:
            return json.loads(t)
        except json.JSONDecodeError:
            pass
    if "|" in t:
        return [_value(x) for x in t.split("|")]
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            pass
    return t


def parse_effect(text: str) -> dict:
    """``NAME:key=value,key=value`` -> ``{"effect": NAME, key: value, ...}``.

    Values are numbers when they parse as such, lists when ``|``-separated
    (``sleepers=1|2|3``) or JSON; sleeper labels stay text.
    """
    name, _, rest = str(text).partition(":")
    name = name.strip()
    if not name:
        raise InputError(f"--effect {text!r}: expected NAME:key=value,...", key="--effect")
    eff = {"effect": name}
    if rest.strip():
        for part in rest.split(","):
            k, eq, v = part.partition("=")
            if not eq or not k.strip():
                raise InputError(f"--effect {text!r}: {part!r} is not key=value", key="--effect")
            k = k.strip()
            keep_text = k in ("sleeper", "channel", "module", "log", "side", "kind", "profile")
            eff[k] = v.strip() if keep_text else _value(v)
            if k == "sleepers" and not isinstance(eff[k], list):
                eff[k] = [str(eff[k])]
            elif k == "sleepers":
                eff[k] = [str(x) for x in eff[k]]
    return eff


def add_arguments(parser) -> None:
    parser.add_argument("out_dir", metavar="OUT_DIR", help="campaign folder to create")
    parser.add_argument("--section", default="clean", help="track preset: clean or sandy (default clean)")
    parser.add_argument("--passages", type=int, default=10, help="number of train passages (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--format", dest="fmt", choices=("csv", "tdms"), default="csv", help="log format")
    parser.add_argument("--delimiter", choices=(",", ";"), default=",", help="CSV delimiter")
    parser.add_argument("--wagons", type=int, default=4, help="C70E wagons behind the DF4 (default 4)")
    parser.add_argument("--consist", action="append", default=None,
                        help="consist such as DF4+C70E*20 (repeatable, cycled over passages)")
    parser.add_argument("--speed", nargs=2, type=float, metavar=("LOW", "HIGH"), default=(40.0, 50.0),
                        help="speed range in km/h (default 40 50)")
    parser.add_argument("--direction-mix", type=float, default=0.5,
                        help="probability of a +1 (toward +x) passage (default 0.5)")
    parser.add_argument("--loaded", type=float, default=0.5, help="probability of loaded wagons (default 0.5)")
    parser.add_argument("--no-passages-csv", action="store_true", help="do not write passages.csv")
    parser.add_argument("--effect", action="append", default=[], metavar="NAME:key=value,...",
                        help="add an effect (repeatable); written only to the truth files")
    parser.add_argument("--jobs", type=int, default=2, help="threads for the passages (default 2)")
    parser.add_argument("--force", action="store_true", help="replace an existing OUT_DIR")


def run(args) -> int:
    from ..synth import SynthConfig, generate, write_campaign

    effects = [parse_effect(e) for e in args.effect]
    if args.section in ("clean", "sandy"):
        make = lambda **kw: SynthConfig.preset(args.section, **kw)  # noqa: E731
    else:
        raise InputError(f"unknown section {args.section!r} (known: clean, sandy)", key="--section")
    cfg = make(n_passages=args.passages, seed=args.seed, fmt=args.fmt, delimiter=args.delimiter,
               n_wagons=args.wagons, consists=args.consist, speed_kmh_range=tuple(args.speed),
               direction_mix=args.direction_mix, loaded_fraction=args.loaded,
               write_passages=not args.no_passages_csv, effects=effects, n_jobs=args.jobs)
    t0 = time.perf_counter()
    result = generate(cfg)
    paths = write_campaign(result, args.out_dir, overwrite=args.force)
    dt = time.perf_counter() - t0
    print(f"wrote {paths['campaign']} ({len(paths['files'])} logs, {cfg.n_passages} passages) in {dt:.1f} s")
    print(f"truth: {paths['truth_json']}, {paths['truth_nc']}")
    return 0
