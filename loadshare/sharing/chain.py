"""The sharing analysis as a chain of replaceable steps.

:func:`~loadshare.sharing.campaign_sharing.compute_sharing` runs five steps
in turn, each on the campaign tree and the result built so far
(:class:`~loadshare.sharing.campaign_sharing.ShareResult`), each giving one
part of it:

=============  ==========================================  =====================
step           call                                        gives ``res.``
=============  ==========================================  =====================
zero_filter    ``step(tree, res)``                         ``data`` (PassageData per passage)
influence      ``step(tree, res)``                         ``influence`` (InfluenceLine)
ratios         ``step(tree, res)``                         ``single, dual, boot`` (a 3-tuple)
rail_seat      ``step(tree, res)``                         ``rail_seat`` (list of dicts)
models         ``step(tree, res, estimators)``             ``models`` (dict of JSON blocks)
=============  ==========================================  =====================

A step is given to :class:`ShareChain` by the name it was registered under
(:func:`register_step`, the one place a new step is made known) or as a
callable.  A new step is one function in a file of its own::

    from loadshare.sharing.chain import register_step

    @register_step("zero_filter", "no_lowpass")
    def zero_only(tree, res):
        ...

    loadshare.share(campaign, zero_filter="no_lowpass")
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from loadshare.errors import InputError

__all__ = ["STEP_KINDS", "ShareChain", "register_step", "registered_steps"]

#: the steps, in the order they run
STEP_KINDS = ("zero_filter", "influence", "ratios", "rail_seat", "models")

_STEPS: dict[str, dict[str, Callable]] = {kind: {} for kind in STEP_KINDS}


def register_step(kind: str, name: str) -> Callable[[Callable], Callable]:
    """Decorator: make ``func`` the step ``kind`` known as ``name``."""
    if kind not in _STEPS:
        raise InputError(f"unknown sharing step {kind!r} (steps: {', '.join(STEP_KINDS)})")

    def deco(func: Callable) -> Callable:
        _STEPS[kind][name] = func
        return func

    return deco


def registered_steps(kind: str) -> tuple[str, ...]:
    """The names registered for step ``kind``."""
    _load_defaults()
    return tuple(_STEPS[kind])


def _load_defaults() -> None:
    # the default steps live beside the result they build
    import loadshare.sharing.campaign_sharing  # noqa: F401


@dataclass(frozen=True)
class ShareChain:
    """The steps of a sharing analysis, each a registered name or a callable,
    and the estimators the models step fits (``None``: the default ones,
    :data:`loadshare.models.track_models.DEFAULT_ESTIMATORS`)."""

    zero_filter: str | Callable = "default"
    influence: str | Callable = "default"
    ratios: str | Callable = "default"
    rail_seat: str | Callable = "default"
    models: str | Callable = "default"
    estimators: Sequence[Any] | None = field(default=None)

    def resolved(self) -> dict[str, Callable]:
        """Every step as its callable; an unknown name is an error naming what is known."""
        _load_defaults()
        out = {}
        for kind in STEP_KINDS:
            step = getattr(self, kind)
            if callable(step):
                out[kind] = step
                continue
            if step not in _STEPS[kind]:
                raise InputError(f"unknown {kind} step {step!r} (known: {', '.join(_STEPS[kind])})", key=kind)
            out[kind] = _STEPS[kind][step]
        return out

    def describe(self) -> dict[str, str]:
        """Each step's name (a callable by its qualified name), for the record."""
        def name(v):
            return v if isinstance(v, str) else f"{getattr(v, '__module__', '?')}.{getattr(v, '__qualname__', repr(v))}"

        out = {kind: name(getattr(self, kind)) for kind in STEP_KINDS}
        out["estimators"] = "default" if self.estimators is None else ", ".join(map(repr, self.estimators))
        return out
