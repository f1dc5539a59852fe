"""Stage 3, sharing: passages -> sleeper load-sharing ratios.

Takes a campaign and its passages and gives a
:class:`~loadshare.sharing.campaign_sharing.ShareResult`: single- and
dual-axle ratios per sleeper (the paper's Eqs. 1-3, Tables 1-2) with
bootstrap intervals over passages, influence lines, the rail-seat check,
and the per-wheel ballast acceleration and rail-seat load.

Modules: :mod:`~loadshare.sharing.ratios` (the mathematics of Section 3),
:mod:`~loadshare.sharing.influence` (influence lines by deconvolution),
:mod:`~loadshare.sharing.acceleration` (per-wheel peaks) and
:mod:`~loadshare.sharing.campaign_sharing` (the campaign-level analysis).
"""
from loadshare.sharing.campaign_sharing import ShareConfig, ShareResult, compare, compute_sharing

__all__ = ["ShareConfig", "ShareResult", "compare", "compute_sharing"]
