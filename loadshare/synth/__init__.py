"""Physically based synthetic field campaigns (``loadshare synth``).

A finite-element track (two Euler–Bernoulli rails on railpads, rigid
sleepers with heave and roll, ballast spring and dashpot under each half;
:mod:`.track`) carries the moving wheels of real consists (DF4, C70E and
the six-axle X6, loaded, empty or mixed; :mod:`.vehicles`, :mod:`.traffic`)
at constant speed or acceleration (:mod:`.kinematics`) through a
linearised Hertz contact with rail roughness (:mod:`.irregularity`),
integrated by Newmark's average acceleration rule (:mod:`.dynamics`,
:mod:`.kernels`).  Sensors and DAQ (:mod:`.sensors`, :mod:`.daq`,
:mod:`.recording`) turn the response into raw logs in the field format
(volts, ADC counts or physical values, triggered or continuous;
:mod:`.writer`);
effects (:mod:`.effects`) alter track, wheels or sensors and are written
only to the truth files beside the campaign folder.

    cfg = SynthConfig.preset("sandy", n_passages=10, seed=1,
                             effects=[{"effect": "voided_sleeper", "sleeper": "3", "gap_mm": 0.6}])
    result = generate(cfg)
    paths = write_campaign(result, "out/sandy")
"""
from loadshare.synth.config import SECTION_PRESETS, SynthConfig
from loadshare.synth.generate import SynthResult, build_track, generate, static_sharing
from loadshare.synth.track import SupportLaw, TrackModel, TrackParams
from loadshare.synth.writer import write_campaign

__all__ = ["SynthConfig", "SECTION_PRESETS", "SynthResult", "generate", "write_campaign", "build_track",
           "static_sharing", "TrackModel", "TrackParams", "SupportLaw"]
