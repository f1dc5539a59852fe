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

from ..errors import InputError
from .track import TrackParams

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
        ``n_passages``; ``consists`` (list of consist strings, cycled) or
        ``n_wagons`` (``DF4+C70E*n_wagons``); ``speed_kmh_range`` (uniform);
        ``direction_mix`` (probability of a ``+1`` passage); ``loaded_fraction``
        (probability that the wagons of a passage are loaded);
        ``passage_interval_s`` (start-to-start spacing of the recordings),
        ``lead_in_s`` / ``lead_out_s`` (quiet before and after each train).
    Output
        ``fmt`` ``"csv"`` or ``"tdms"``; ``delimiter`` ``","`` or ``";"``;
        ``write_passages`` (passages.csv with the crew's speed rounded to
        5 km/h); ``campaign_id``, ``start_time``.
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
    consists: list | None = None
    n_wagons: int = 4
    speed_kmh_range: tuple = (40.0, 50.0)
    direction_mix: float = 0.5
    loaded_fraction: float = 0.5
    passage_interval_s: float = 300.0
    lead_in_s: float = 1.5
    lead_out_s: float = 1.5
    fmt: str = "csv"
    delimiter: str = ","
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
        if not isinstance(self.n_wagons, int) or self.n_wagons < 0:
            bad("n_wagons", f"n_wagons must be a non-negative integer, got {self.n_wagons!r}")
        lo, hi = self.speed_kmh_range
        if not (0 < lo <= hi <= 200):
            bad("speed_kmh_range", f"speed range must satisfy 0 < low <= high <= 200 km/h, got {lo}..{hi}")
        for key in ("direction_mix", "loaded_fraction"):
            v = getattr(self, key)
            if not 0.0 <= v <= 1.0:
                bad(key, f"{key} must be a probability in [0, 1], got {v}")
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
        if self.passage_interval_s < 0:
            bad("passage_interval_s", "passage_interval_s must be >= 0")
        from ..consist import parse_consist
        from .vehicles import VEHICLE_TABLES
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
        if self.consists:
            return [str(c) for c in self.consists]
        return ["DF4" if self.n_wagons == 0 else f"DF4+C70E*{self.n_wagons}"]

    @property
    def channel_prefix(self) -> str:
        s = str(self.section).strip()
        return (s[:1] or "X").upper()

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["track"] = dataclasses.asdict(self.track)
        return d
