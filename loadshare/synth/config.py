"""Configuration of a synthetic campaign: :class:`SynthConfig` and its presets.

Every parameter is physical and SI unless its name carries the field unit
(``_kmh``, ``_mm``, ``_g``, ``_kN``, ``_um``, ``_hz``).

Track presets ("clean", "sandy")
--------------------------------
Both sections share the rail (CHN60N: ``E = 2.06e11 Pa``, ``I = 3217 cm^4``,
``EI = 6.63e6 N m^2``, 60.64 kg/m), the fastening (railpad ``k_p = 3.0e8
N/m``, ``c_p = 5.0e4 N s/m``, a stiff pad of a type II clip fastening) and
the type II concrete sleeper (2.5 m, 275 kg, rigid, roll inertia ``m L^2 /
12``), on 0.6 m spacing.  Only the ballast differs.  Statically the rail sees
the series stiffness ``k_s = (1/k_p + 1/k_b)^-1`` per rail seat; ``k_b`` per
half sleeper was chosen so that the single-axle sharing ratios of sleepers
3', 2', 1, 2, 3 (support reactions of a static axle, normalised over the five
sleepers as the paper's Eq. 2 does) best match Table 1 of the paper in the
max-norm:

=======  ===========  ==========  =========================================
section  k_b [N/m]    c_b [N s/m]  ratios (paper Table 1)
=======  ===========  ==========  =========================================
clean    3.60e7       4.0e4       9.3/23.6/34.2 (8.9/24.3/33.5)
sandy    1.956e8      6.0e4       3.3/23.7/45.9 (2.1/25.0/45.9)
=======  ===========  ==========  =========================================

so the sandy support is about 5.4 times stiffer than the clean one (the
paper cites 5.9 times for 62.7 % sand content).  A discretely supported
Euler–Bernoulli rail cannot reach the paper's 25 % on the adjacent sleepers
together with 2 % on the far ones; the residual error is at most about
1.3 percentage points (see ``tests/test_synth_track.py``).

Excitation: rail roughness of 1.5 um RMS in the 1–12 cm wavelength band
(:mod:`loadshare.synth.irregularity`).  At 45 km/h it gives ballast
acceleration peaks of about 0.75 g (sandy) to 0.8 g (clean) at 0.12 m depth
(paper: 0.73–0.79 g) while the dynamic part of the sleeper displacement
stays about 1–1.5 um RMS (below the 3 um transducer noise).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from loadshare.errors import InputError
from loadshare.synth.track import TrackParams

#: per-section ballast stiffness / damping per half sleeper (see module doc)
SECTION_PRESETS = {
    "clean": {"ballast_k_N_m": 3.60e7, "ballast_c_Ns_m": 4.0e4, "roughness_rms_um": 1.5},
    "sandy": {"ballast_k_N_m": 1.956e8, "ballast_c_Ns_m": 6.0e4, "roughness_rms_um": 1.5},
}

EFFECT_NAMES = ("voided_sleeper", "support_stiffness", "nonlinear_support", "support_damping",
                "transducer_drift", "time_offset", "channel_gain", "lateral_imbalance", "wheel_flat")


@dataclass
class SynthConfig:
    """Everything that defines a synthetic campaign (deterministic for ``seed``).

    Passages
        ``n_passages``; ``traffic``: ``"fixed"`` (``consists``, a list of
        consist strings cycled over the passages, or ``n_wagons`` for
        ``DF4+C70E*n_wagons``) or ``"mixed"`` (each passage's consist drawn
        at random, see :mod:`loadshare.synth.traffic`: ``locos_range``
        locomotives ``loco_type`` at the head, one more at the rear with
        probability ``rear_loco_fraction``, ``wagons_range`` wagons drawn
        from ``wagon_types``); ``speed_kmh_range`` (uniform; the speed
        when the first axle is above Sleeper 1); ``direction_mix``
        (probability of a ``+1`` passage).
    Loads
        ``loaded_fraction`` (probability that the wagons of a passage are
        all loaded rather than all empty); ``load_mix`` (probability that a
        passage mixes loaded and empty wagons, each wagon then loaded with
        probability 1/2 and both states present; ``None``: 0 for fixed
        traffic, 1/3 for mixed).
    Acceleration
        ``accel_fraction`` (probability that a passage accelerates or brakes
        at a constant rate through the site; ``None``: 0 for fixed traffic,
        1/2 for mixed), ``accel_range_mps2`` (uniform range of the rate's
        magnitude [m/s^2]), ``brake_fraction`` (probability that such a
        passage brakes).  The rate is limited so that the speed on the
        model track never falls below half the speed over Sleeper 1
        (braking trains until the last axle has left it, accelerating ones
        from the moment the front coupler entered it); the truth gives the
        rate used.
    Recordings
        ``passage_interval_s`` (start-to-start spacing of the recordings;
        ``None``: 300 s for triggered logs, 30 s for continuous ones),
        ``lead_in_s`` / ``lead_out_s`` (quiet before and after each train);
        ``log_layout`` ``"triggered"`` (one file per DAQ module and passage)
        or ``"continuous"`` (one file per module covering
        ``passages_per_log`` passages, 0 all of them, quiet track in between).
    Output
        ``fmt`` ``"csv"`` or ``"tdms"``; ``delimiter`` ``","`` or ``";"``;
        ``write_passages`` (passages.csv with the crew's speed rounded to
        5 km/h); ``campaign_id``, ``start_time``.
    Raw values (see :mod:`loadshare.synth.daq`)
        ``raw_values``: ``"volts"`` (transducer volts, sensors.csv holds the
        unit-per-volt gain), ``"counts"`` (integer ADC codes, gain in unit
        per count) or ``"physical"`` (the logger scaled the values to the
        channel unit; gain 1, or -1 for an inverted transducer);
        ``disp_unit`` ``"mm"`` or ``"um"`` (physical micrometres are written
        as integers), ``acc_unit`` ``"g"`` or ``"m/s2"``;
        ``inverted_channels``: channel-name patterns (``fnmatch``, e.g.
        ``"*DR*"``) of transducers mounted upside down (negative gain);
        ``time_jitter``: half-width of the uniform jitter of each time
        stamp as a fraction of the sample step (CSV only; at most 0.004 so
        that every step stays within 1 % of the nominal one);
        ``dropout_fraction``: fraction of the cells left empty, in bursts of
        1 to ``dropout_max_samples`` samples (CSV only).
    Sensors
        ``disp_rate_hz`` (displacement and load modules), ``acc_rate_hz``
        (accelerometer module and integration step ``1/acc_rate_hz``);
        noise RMS ``disp_noise_mm``, ``acc_noise_g``, ``load_noise_kN``;
        ``adc_bits`` (0: no quantisation) over ``adc_range_V``;
        ``acc_highpass_hz`` (first-order high-pass of the accelerometers),
        ``acc_depth_m`` (below the sleeper bottom), ``acc_attenuation_depth_m``
        (e-folding depth of the acceleration in the ballast).
    Track and excitation
        ``track`` (:class:`TrackParams`), ``roughness_rms_um`` (RMS of the
        rail roughness between ``roughness_lambda_m`` wavelengths).
    Compute
        ``n_jobs``: threads simulating passages in parallel (the kernels
        release the GIL; results do not depend on it).
    Effects
        ``effects``: list of dicts ``{"effect": NAME, ...}`` (see
        :mod:`loadshare.synth.effects`); never written into the campaign.
    """

    section: str = "clean"
    n_passages: int = 10
    seed: int = 0
    traffic: str = "fixed"
    consists: list | None = None
    n_wagons: int = 4
    locos_range: tuple = (1, 3)
    rear_loco_fraction: float = 0.25
    wagons_range: tuple = (3, 10)
    loco_type: str = "DF4"
    wagon_types: tuple = ("C70E", "X6")
    speed_kmh_range: tuple = (40.0, 50.0)
    direction_mix: float = 0.5
    loaded_fraction: float = 0.5
    load_mix: float | None = None
    accel_fraction: float | None = None
    accel_range_mps2: tuple = (0.1, 0.5)
    brake_fraction: float = 0.5
    passage_interval_s: float | None = None
    lead_in_s: float = 1.5
    lead_out_s: float = 1.5
    log_layout: str = "triggered"
    passages_per_log: int = 0
    fmt: str = "csv"
    delimiter: str = ","
    raw_values: str = "volts"
    disp_unit: str = "mm"
    acc_unit: str = "g"
    inverted_channels: tuple = ()
    time_jitter: float = 0.0
    dropout_fraction: float = 0.0
    dropout_max_samples: int = 5
    write_passages: bool = True
    campaign_id: str | None = None
    start_time: str = "2021-06-14T10:00:00Z"
    disp_rate_hz: float = 2000.0
    acc_rate_hz: float = 5000.0
    disp_noise_mm: float = 0.003
    acc_noise_g: float = 0.007
    load_noise_kN: float = 0.2
    adc_bits: int = 16
    adc_range_V: float = 10.0
    acc_highpass_hz: float = 0.35
    acc_depth_m: float = 0.12
    acc_attenuation_depth_m: float = 0.35
    roughness_rms_um: float = 1.5
    roughness_lambda_m: tuple = (0.01, 0.12)
    track: TrackParams = field(default_factory=TrackParams)
    effects: list = field(default_factory=list)
    n_jobs: int = 2

    @classmethod
    def preset(cls, section: str, **overrides) -> "SynthConfig":
        """Configuration of the paper's ``"clean"`` or ``"sandy"`` section."""
        if section not in SECTION_PRESETS:
            raise InputError(f"unknown section preset {section!r} (known: clean, sandy)", key="section")
        pre = dict(SECTION_PRESETS[section])
        rough = pre.pop("roughness_rms_um")
        track_over = overrides.pop("track", None)
        track = dataclasses.replace(TrackParams(), **pre)
        if isinstance(track_over, dict):
            track = dataclasses.replace(track, **track_over)
        elif isinstance(track_over, TrackParams):
            track = track_over
        kw = {"section": section, "track": track, "roughness_rms_um": rough}
        kw.update(overrides)
        cfg = cls(**kw)
        cfg.validate()
        return cfg

    # ---------------------------------------------------------------- checks
    def validate(self) -> None:
        """Raise :class:`InputError` naming the first bad parameter."""
        def bad(key, msg):
            raise InputError(msg, key=key)

        if not isinstance(self.n_passages, int) or self.n_passages < 1:
            bad("n_passages", f"n_passages must be a positive integer, got {self.n_passages!r}")
        choices = {"traffic": ("fixed", "mixed"), "log_layout": ("triggered", "continuous"),
                   "raw_values": ("volts", "counts", "physical"), "disp_unit": ("mm", "um"),
                   "acc_unit": ("g", "m/s2")}
        for key, known in choices.items():
            if getattr(self, key) not in known:
                bad(key, f"{key} must be one of {', '.join(known)}, got {getattr(self, key)!r}")
        if not isinstance(self.n_wagons, int) or self.n_wagons < 0:
            bad("n_wagons", f"n_wagons must be a non-negative integer, got {self.n_wagons!r}")
        lo, hi = self.speed_kmh_range
        if not (0 < lo <= hi <= 200):
            bad("speed_kmh_range", f"speed range must satisfy 0 < low <= high <= 200 km/h, got {lo}..{hi}")
        for key in ("direction_mix", "loaded_fraction", "load_mix", "accel_fraction", "brake_fraction",
                    "rear_loco_fraction", "dropout_fraction"):
            v = getattr(self, key)
            if v is not None and not 0.0 <= v <= 1.0:
                bad(key, f"{key} must be a probability in [0, 1], got {v}")
        lo, hi = self.accel_range_mps2
        if not 0.0 <= lo <= hi <= 2.0:
            bad("accel_range_mps2", f"acceleration range must satisfy 0 <= low <= high <= 2 m/s2, got {lo}..{hi}")
        for key in ("locos_range", "wagons_range"):
            lo, hi = getattr(self, key)
            if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi <= 60):
                bad(key, f"{key} must be two integers 0 <= low <= high <= 60, got {lo}..{hi}")
        if self.locos_range[1] < 1:
            bad("locos_range", "a mixed train needs at least one locomotive at its head")
        from loadshare.synth.vehicles import VEHICLE_EXTRA as _EXTRA
        if self.loco_type not in _EXTRA or _EXTRA[self.loco_type]["can_be_empty"]:
            bad("loco_type", f"loco_type must name a locomotive type, got {self.loco_type!r}")
        if not self.wagon_types or any(w not in _EXTRA or not _EXTRA[w]["can_be_empty"] for w in self.wagon_types):
            bad("wagon_types", f"wagon_types must name wagon types (known: "
                               f"{', '.join(k for k, v in _EXTRA.items() if v['can_be_empty'])}), "
                               f"got {self.wagon_types!r}")
        if not 0.0 <= self.time_jitter <= 0.004:
            bad("time_jitter", f"time_jitter must be in [0, 0.004] of a sample step (each step then stays within "
                               f"1 % of the nominal one), got {self.time_jitter}")
        if (self.time_jitter > 0 or self.dropout_fraction > 0) and self.fmt != "csv":
            bad("time_jitter" if self.time_jitter > 0 else "dropout_fraction",
                "time-stamp jitter and empty-cell dropouts need fmt='csv' (TDMS waveforms have neither)")
        if self.dropout_fraction > 0.2:
            bad("dropout_fraction", f"dropout_fraction above 0.2 leaves too little of a log, got "
                                    f"{self.dropout_fraction}")
        if not isinstance(self.dropout_max_samples, int) or self.dropout_max_samples < 1:
            bad("dropout_max_samples", "dropout_max_samples must be a positive integer")
        if not isinstance(self.passages_per_log, int) or self.passages_per_log < 0:
            bad("passages_per_log", "passages_per_log must be a non-negative integer")
        if self.raw_values == "counts" and not self.adc_bits:
            bad("raw_values", "raw counts need an ADC (adc_bits > 0)")
        if isinstance(self.inverted_channels, str) or not all(isinstance(p, str) for p in self.inverted_channels):
            bad("inverted_channels", "inverted_channels must be a list of channel-name patterns")
        if self.fmt not in ("csv", "tdms"):
            bad("fmt", f"format must be 'csv' or 'tdms', got {self.fmt!r}")
        if self.delimiter not in (",", ";"):
            bad("delimiter", f"delimiter must be ',' or ';', got {self.delimiter!r}")
        if self.lead_in_s < 1.0 or self.lead_out_s < 1.0:
            bad("lead_in_s", "lead-in and lead-out must be at least 1 s of quiet")
        if self.acc_rate_hz <= 0 or self.disp_rate_hz <= 0 or self.disp_rate_hz > self.acc_rate_hz:
            bad("disp_rate_hz", "sample rates must be positive with disp_rate_hz <= acc_rate_hz")
        ratio = self.acc_rate_hz / self.disp_rate_hz
        from fractions import Fraction
        fr = Fraction(ratio).limit_denominator(50)
        if abs(float(fr) - ratio) > 1e-9:
            bad("disp_rate_hz", "acc_rate_hz / disp_rate_hz must be a simple fraction")
        for key in ("disp_noise_mm", "acc_noise_g", "load_noise_kN", "roughness_rms_um"):
            if getattr(self, key) < 0:
                bad(key, f"{key} must be >= 0")
        if self.track.n_sleepers < 15:
            bad("track.n_sleepers", "the track needs at least 15 sleepers (7 instrumented in the middle)")
        if self.passage_interval_s is not None and self.passage_interval_s < 0:
            bad("passage_interval_s", "passage_interval_s must be >= 0")
        from loadshare.ingest.consist import parse_consist
        from loadshare.synth.vehicles import VEHICLE_TABLES
        if self.traffic == "mixed" and self.consists:
            bad("consists", "mixed traffic draws its consists; give consists only with traffic='fixed'")
        for c in self.consist_list():
            try:
                parse_consist(c, VEHICLE_TABLES)
            except ValueError as exc:
                bad("consists", str(exc))
        if not isinstance(self.effects, (list, tuple)):
            bad("effects", "effects must be a list of dicts")
        for i, e in enumerate(self.effects):
            if not isinstance(e, dict) or e.get("effect") not in EFFECT_NAMES:
                name = e.get("effect") if isinstance(e, dict) else e
                bad(f"effects[{i}]", f"unknown effect {name!r} (known: {', '.join(EFFECT_NAMES)})")

    def consist_list(self) -> list:
        """The explicit consists of fixed traffic (cycled over the passages)."""
        if self.consists:
            return [str(c) for c in self.consists]
        return ["DF4" if self.n_wagons == 0 else f"DF4+C70E*{self.n_wagons}"]

    @property
    def interval_s(self) -> float:
        """Start-to-start spacing of the recordings [s] (see ``passage_interval_s``)."""
        if self.passage_interval_s is not None:
            return float(self.passage_interval_s)
        return 30.0 if self.log_layout == "continuous" else 300.0

    @property
    def load_mix_p(self) -> float:
        """Probability of a passage with mixed loaded and empty wagons."""
        if self.load_mix is not None:
            return float(self.load_mix)
        return 1.0 / 3.0 if self.traffic == "mixed" else 0.0

    @property
    def accel_p(self) -> float:
        """Probability of a passage that accelerates or brakes."""
        if self.accel_fraction is not None:
            return float(self.accel_fraction)
        return 0.5 if self.traffic == "mixed" else 0.0

    @property
    def channel_prefix(self) -> str:
        s = str(self.section).strip()
        return (s[:1] or "X").upper()

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["track"] = dataclasses.asdict(self.track)
        return d
