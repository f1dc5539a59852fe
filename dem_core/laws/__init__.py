"""Contact laws as interchangeable sub-models (normal, tangential, damping,
rolling), each chosen per material pair by an integer code in the law table.

See :mod:`dem_core.laws.base` for what a sub-model declares and the row
layout, :mod:`dem_core.laws.registry` for the default mixing rule and the
dispatch.  Registered files:

* :mod:`~dem_core.laws.linear` - linear spring-dashpot-slider of the paper
  (Eqs. 8-14), law ``"linear"`` (:class:`ContactLaw`);
* :mod:`~dem_core.laws.rolling` - rolling resistance (``none``,
  elastic-plastic spring);
* :mod:`~dem_core.laws.hertz_mindlin` - Hertz normal force with Tsuji-type
  damping and the Mindlin no-slip tangential spring, law
  ``"hertz_mindlin"`` (:class:`HertzMindlinLaw`).

A new sub-model is a new file defining ``SUBMODELS`` (and ``LAWS`` for a
keyword preset, then usable as ``Simulation.set_contact(a, b, model=name,
...)``) plus its name in ``LAW_FILES``; nothing else changes.
"""
from __future__ import annotations

import importlib

from . import registry
from .base import DAMPING, NORMAL, ROLLING, TANGENTIAL

# one entry per law file, in registration order
LAW_FILES = ("linear", "rolling", "hertz_mindlin")

for _name in LAW_FILES:
    registry.register(importlib.import_module(f".{_name}", __name__))

HIST_OFFSET, NHIST = registry.history_layout()
HIST_SHEAR = HIST_OFFSET[TANGENTIAL]          # shear spring: force (N) or displacement (m)
HIST_ROLL = HIST_OFFSET[ROLLING]              # rolling moment (3, N m)
HIST_NORMAL = HIST_OFFSET[NORMAL]

normal_force = registry.dispatcher(NORMAL, "force")
normal_energy = registry.dispatcher(NORMAL, "energy")
tangential_stiffness = registry.dispatcher(TANGENTIAL, "stiffness")
tangential_stored = registry.dispatcher(TANGENTIAL, "stored")
damping_coefficients = registry.dispatcher(DAMPING, "coefficients")
rolling_stiffness = registry.dispatcher(ROLLING, "stiffness")

from .linear import ContactLaw, stiffness_from_modulus  # noqa: E402

__all__ = ["ContactLaw", "LAW_FILES", "NHIST", "stiffness_from_modulus"]
