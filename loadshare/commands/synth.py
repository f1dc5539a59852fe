"""``loadshare synth OUT_DIR``: generate a synthetic field campaign.

Example::

    loadshare synth out/sandy --section sandy --passages 10 --seed 1 --format csv \\
        --effect voided_sleeper:sleeper=3,gap_mm=0.6 --effect lateral_imbalance:fraction=0.55

Mixed traffic (random consists of DF4 locomotives, C70E and X6 wagons,
loaded, empty or mixed, some accelerating or braking) on continuous logs
of integer micrometres with stamp jitter and dropouts::

    loadshare synth out/mixed --traffic mixed --passages 10 --logs continuous \\
        --raw physical --disp-unit um --time-jitter 0.003 --dropouts 0.001

Writes ``OUT_DIR/`` in the field format and ``OUT_DIR.truth.json`` /
``OUT_DIR.truth.nc`` beside it.
"""
from __future__ import annotations

import json
import time

from loadshare.errors import InputError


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
    parser.add_argument("--format", dest="fmt", choices=("csv", "tdms"), default="csv",
                        help="file format of the logs the loggers write: csv or NI tdms (default csv)")
    parser.add_argument("--delimiter", choices=(",", ";"), default=",", help="field delimiter of the CSV logs (default ,)")
    parser.add_argument("--traffic", choices=("fixed", "mixed"), default="fixed",
                        help="fixed: the --consist list (or DF4+C70E*WAGONS); mixed: random consists of 1-3 DF4, "
                             "3-10 C70E/X6 wagons, sometimes a DF4 at the rear (default fixed)")
    parser.add_argument("--wagons", type=int, default=4, help="C70E wagons behind the DF4 (default 4)")
    parser.add_argument("--consist", action="append", default=None,
                        help="consist such as DF4*2+C70E*3+X6*2+DF4 (repeatable, cycled over passages)")
    parser.add_argument("--speed", nargs=2, type=float, metavar=("LOW", "HIGH"), default=(40.0, 50.0),
                        help="speed range in km/h over Sleeper 1 (default 40 50)")
    parser.add_argument("--direction-mix", type=float, default=0.5,
                        help="probability of a +1 (toward +x) passage (default 0.5)")
    parser.add_argument("--loaded", type=float, default=0.5,
                        help="probability that a passage's wagons are all loaded rather than all empty (default 0.5)")
    parser.add_argument("--load-mix", type=float, default=None, metavar="P",
                        help="probability of a train mixing loaded and empty wagons "
                             "(default 0, 1/3 with mixed traffic)")
    parser.add_argument("--accel", nargs=2, type=float, metavar=("LOW", "HIGH"), default=(0.1, 0.5),
                        help="range of the acceleration or braking rate in m/s2 (default 0.1 0.5)")
    parser.add_argument("--accel-fraction", type=float, default=None, metavar="P",
                        help="probability that a passage accelerates or brakes (default 0, 0.5 with mixed traffic)")
    parser.add_argument("--brake-fraction", type=float, default=0.5, metavar="P",
                        help="probability that such a passage brakes rather than accelerates (default 0.5)")
    parser.add_argument("--interval", type=float, default=None, metavar="S",
                        help="start-to-start spacing of the passages in s (default 300, 30 with continuous logs)")
    parser.add_argument("--logs", dest="log_layout", choices=("triggered", "continuous"), default="triggered",
                        help="triggered: one file per module and passage; continuous: long files with quiet "
                             "track between the trains (default triggered)")
    parser.add_argument("--passages-per-log", type=int, default=0, metavar="N",
                        help="continuous logs: passages per file, 0 all in one file per module (default 0)")
    parser.add_argument("--raw", dest="raw_values", choices=("volts", "counts", "physical"), default="volts",
                        help="what the logger writes: transducer volts, integer ADC counts, or values scaled to "
                             "the channel unit (default volts)")
    parser.add_argument("--disp-unit", choices=("mm", "um"), default="mm",
                        help="displacement unit of sensors.csv (physical um values are integers; default mm)")
    parser.add_argument("--acc-unit", choices=("g", "m/s2"), default="g", help="acceleration unit (default g)")
    parser.add_argument("--disp-rate", type=float, default=2000.0, metavar="HZ",
                        help="displacement and load sample rate (default 2000)")
    parser.add_argument("--acc-rate", type=float, default=5000.0, metavar="HZ",
                        help="accelerometer sample rate and integration rate (default 5000)")
    parser.add_argument("--inverted", action="append", default=[], metavar="PATTERN",
                        help="channels (name or fnmatch pattern such as '*DR*') of transducers mounted upside "
                             "down: negative gain in sensors.csv (repeatable)")
    parser.add_argument("--time-jitter", type=float, default=0.0, metavar="FRAC",
                        help="CSV time stamps jitter uniformly by up to FRAC of a sample step (at most 0.004)")
    parser.add_argument("--dropouts", type=float, default=0.0, metavar="FRAC",
                        help="fraction of CSV cells left empty, in bursts of 1-5 samples (default 0)")
    parser.add_argument("--no-passages-csv", action="store_true", help="do not write passages.csv")
    parser.add_argument("--effect", action="append", default=[], metavar="NAME:key=value,...",
                        help="add an effect (repeatable); written only to the truth files")
    parser.add_argument("--jobs", type=int, default=2, help="threads for the passages (default 2)")
    parser.add_argument("--force", action="store_true", help="replace an existing OUT_DIR")


def config_from_args(args):
    """The :class:`~loadshare.synth.SynthConfig` of parsed command-line arguments."""
    from loadshare.synth import SynthConfig

    effects = [parse_effect(e) for e in args.effect]
    if args.section in ("clean", "sandy"):
        make = lambda **kw: SynthConfig.preset(args.section, **kw)  # noqa: E731
    else:
        raise InputError(f"unknown section {args.section!r} (known: clean, sandy)", key="--section")
    cfg = make(n_passages=args.passages, seed=args.seed, fmt=args.fmt, delimiter=args.delimiter,
               traffic=args.traffic, n_wagons=args.wagons, consists=args.consist, speed_kmh_range=tuple(args.speed),
               direction_mix=args.direction_mix, loaded_fraction=args.loaded, load_mix=args.load_mix,
               accel_range_mps2=tuple(args.accel), accel_fraction=args.accel_fraction,
               brake_fraction=args.brake_fraction, passage_interval_s=args.interval, log_layout=args.log_layout,
               passages_per_log=args.passages_per_log, raw_values=args.raw_values, disp_unit=args.disp_unit,
               acc_unit=args.acc_unit, disp_rate_hz=args.disp_rate, acc_rate_hz=args.acc_rate,
               inverted_channels=tuple(args.inverted), time_jitter=args.time_jitter,
               dropout_fraction=args.dropouts, write_passages=not args.no_passages_csv, effects=effects,
               n_jobs=args.jobs)
    return cfg


def run(args) -> int:
    from loadshare.synth import generate, write_campaign

    cfg = config_from_args(args)
    t0 = time.perf_counter()
    result = generate(cfg)
    paths = write_campaign(result, args.out_dir, overwrite=args.force)
    dt = time.perf_counter() - t0
    print(f"wrote {paths['campaign']} ({len(paths['files'])} logs, {cfg.n_passages} passages) in {dt:.1f} s")
    print(f"truth: {paths['truth_json']}, {paths['truth_nc']}")
    return 0
