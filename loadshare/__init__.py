"""loadshare: sleeper load-sharing ratios from railway field campaigns.

The public API (:mod:`loadshare.api`, see ``docs/api.md``)::

    camp = loadshare.open("site_A/")        # raw folder or campaign .nc
    loadshare.find_passages(camp)
    loadshare.share(camp, n_boot=300)
    loadshare.loop(camp)
    loadshare.report(camp, "report.html")
    loadshare.dem.validate(camp, sleeper="4", passage="P01")

Data flows one way: raw logs -> campaign (netCDF, :mod:`data_schema`) ->
passages -> sharing ratios -> track models -> residual loop -> report.
The discrete element ballast model lives in :mod:`dem_core` and knows
nothing of campaigns.
"""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("loadshare")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.1.0"

from loadshare.errors import InputError, DataQualityWarning  # noqa: E402

#: names of :mod:`loadshare.api`, imported when first used (``import loadshare`` stays light)
_API = ("open", "find_passages", "share", "Campaign", "Passages", "Sharing", "LoopOutcome", "ReportFiles")
#: stage packages that are also API functions (``loadshare.loop(...)``) or hold one (``loadshare.dem.validate``)
_STAGES = ("loop", "report", "dem", "synth")


def __getattr__(name: str):
    import importlib

    if name in _API:
        return getattr(importlib.import_module("loadshare.api"), name)
    if name in _STAGES:
        return importlib.import_module(f"loadshare.{name}")
    raise AttributeError(f"module 'loadshare' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API) | set(_STAGES))


__all__ = ["__version__", "InputError", "DataQualityWarning", *_API, *_STAGES]
