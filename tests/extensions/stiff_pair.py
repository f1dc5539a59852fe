"""A loop effect: two neighbouring sleepers stiffer or softer together by one factor.

``k_s = f k0`` at the sleeper and at the next instrumented one (parameter
``log f``), as a tamped or a fouled pair of sleepers would be.  Registered
at every sleeper by the decorator.
"""
from __future__ import annotations

from loadshare.loop.effects import SleeperStiffness, register_effect


@register_effect(scope="sleeper")
class StiffPair(SleeperStiffness):
    name = "stiff_pair"

    def log_factor(self, p, model):
        out = super().log_factor(p, model)
        labels = list(model.data.sleeper_labels)
        nxt = labels.index(self.sleeper) + 1
        if nxt < len(labels):
            out[model.inst_model_idx[model.sleeper_index(labels[nxt])]] = p[0]
        return out
