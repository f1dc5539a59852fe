"""A sharing step: zero each passage's displacement on its quiet data, with no low-pass."""
from __future__ import annotations

import dataclasses

from loadshare.sharing.campaign_sharing import passage_data
from loadshare.sharing.chain import register_step


@register_step("zero_filter", "unfiltered")
def zero_only(tree, res):
    cfg = dataclasses.replace(res.config, lowpass_hz=None)
    return [passage_data(tree, p, res.sleepers, cfg) for p in res.passages]
