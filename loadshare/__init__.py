"""loadshare: sleeper load-sharing ratios from railway field campaigns.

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

__all__ = ["__version__", "InputError", "DataQualityWarning"]
