"""A stage package that can be called as the API function of the same name.

``loadshare.loop`` and ``loadshare.report`` are packages (their modules are
imported as ``loadshare.loop.effects`` ...) and also the API's
``loadshare.loop(campaign)`` and ``loadshare.report(campaign)``: a package
attribute set by the import system would otherwise replace a function of
that name on ``loadshare``.
"""
from __future__ import annotations

import importlib
import sys
import types


class _CallableStage(types.ModuleType):
    def __call__(self, *args, **kwargs):
        return getattr(importlib.import_module("loadshare.api"), self.__name__.rsplit(".", 1)[1])(*args, **kwargs)


def make_callable(name: str) -> None:
    """Let the package ``name`` be called as ``loadshare.api.<its last name>``."""
    sys.modules[name].__class__ = _CallableStage
