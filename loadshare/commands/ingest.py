"""``loadshare ingest CAMPAIGN_DIR -o campaign.nc``."""
from __future__ import annotations

from pathlib import Path

from loadshare.ingest.campaign_writer import CHUNK_SAMPLES, GAP_S, ingest_campaign


def add_arguments(parser):
    parser.add_argument("campaign_dir", type=Path, help="field campaign folder (campaign.toml, sensors.csv, data/)")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="campaign netCDF file to write; '-' writes it to standard output "
                             "(default: CAMPAIGN_DIR.nc beside the folder)")
    parser.add_argument("--compress", type=int, default=0, choices=range(10), metavar="0-9",
                        help="zlib level of the signals (default 0: none, fastest)")
    parser.add_argument("--chunk-samples", type=int, default=CHUNK_SAMPLES,
                        help=f"netCDF chunk length along time in samples (default {CHUNK_SAMPLES})")
    parser.add_argument("--gap-s", type=float, default=GAP_S,
                        help=f"report runs of missing samples at least this long, in s (default {GAP_S})")
    parser.add_argument("--block-mb", type=float, default=16.0,
                        help="CSV read block in MiB; bounds the memory used (default 16)")
    parser.add_argument("--no-passages", action="store_true",
                        help="do not find passages, axle times and speeds after ingest")
    parser.add_argument("--strict", action="store_true",
                        help="refuse a log whose own unit for a channel (TDMS unit_string) contradicts "
                             "sensors.csv (another dimension, or volts with no calibration), instead of "
                             "warning and reading the values as sensors.csv declares")
    grp = parser.add_mutually_exclusive_group()
    grp.add_argument("--progress", action="store_true", default=None,
                     help="always show progress on standard error, even when it is not a terminal "
                          "(default: on a terminal, for long ingests)")
    grp.add_argument("--quiet", action="store_true", help="never show progress")


def run(args):
    from loadshare.commands._output import Outputs

    out = args.output
    if out is None:
        out = args.campaign_dir.resolve().with_suffix(".nc") if args.campaign_dir.name else Path("campaign.nc")
    progress = False if args.quiet else (True if args.progress else None)

    def write(path):
        ingest_campaign(args.campaign_dir, path, chunk_samples=max(1, args.chunk_samples), compress=args.compress,
                        gap_s=args.gap_s, block_bytes=int(max(0.0625, args.block_mb) * (1 << 20)),
                        progress=progress, strict=args.strict)
        if not args.no_passages:
            _find_passages(path, shown=out)

    with Outputs(output=str(out)) as o:
        o.file(out, write, suffix=".nc")
    return 0


def _find_passages(out, shown=None):
    """Passages, direction, speed and axle times from the data, stored in the campaign file.

    A campaign in which no train can be found is still a valid campaign:
    that is a warning, not an error, and the file stays as ingested.
    """
    import warnings

    from loadshare.commands._output import note
    from loadshare.errors import DataQualityWarning, InputError
    from loadshare.passages.finder import annotate

    try:
        ps = annotate(out)
    except InputError as exc:
        warnings.warn(f"{shown or out}: passages not found ({exc.one_line()})", DataQualityWarning)
        return
    note(f"{shown or out}: {len(ps)} passages: " + ", ".join(f"{p.passage} {p.speed_kmh:.1f} km/h {p.direction:+d}"
                                                               for p in ps))
