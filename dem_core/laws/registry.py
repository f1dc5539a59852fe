"""The registry of contact sub-models and laws: table rows, the default
mixing rule, and the compiled dispatch by model code.

A law file (``dem_core/laws/<name>.py``) defines ``SUBMODELS`` (a tuple of
:class:`~dem_core.laws.base.SubModel`) and, optionally, ``LAWS`` (keyword
presets: name -> class whose ``parts()`` names one sub-model per kind with
its coefficients); :func:`register` adds them.

Default mixing rule (a pair i-j the user did not set, derived from the laws
i-i and j-j): the two laws must use the same sub-model of each kind, except
that rolling resistance ``none`` on either side gives ``none``.  Each
coefficient is then mixed by its declared rule: stiffnesses and moduli as
springs in series (harmonic mean; exact for Hertz's effective moduli),
friction and rolling friction coefficients as geometric means, damping
ratios through the geometric mean of the restitution coefficients they give.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .base import CODE, COEF, KINDS, LAW_DEFINED, LAW_NCOL, ROLES, ROLLING, SET_BY_USER, SubModel

SUBMODELS: dict[str, dict[int, SubModel]] = {kind: {} for kind in KINDS}
LAWS: dict[str, type] = {}


def register(module) -> None:
    """Add a law file's ``SUBMODELS`` and ``LAWS`` (codes and names must be
    new within their kind)."""
    for m in module.SUBMODELS:
        known = SUBMODELS[m.kind]
        if m.code in known or any(k.name == m.name for k in known.values()):
            raise ValueError(f"{m.kind} sub-model {m.name!r} (code {m.code}) is registered twice")
        known[m.code] = m
    for name, cls in getattr(module, "LAWS", {}).items():
        if name in LAWS:
            raise ValueError(f"contact law {name!r} is registered twice")
        LAWS[name] = cls


def by_name(kind: str, name: str) -> SubModel:
    for m in SUBMODELS[kind].values():
        if m.name == name:
            return m
    raise KeyError(f"no {kind} sub-model {name!r}")


def submodel(row, kind: str) -> SubModel:
    """The sub-model of ``kind`` a table row uses."""
    return SUBMODELS[kind][int(row[CODE[kind]])]


def history_layout() -> tuple[dict[str, int], int]:
    """First history slot of each kind and the total ``NHIST``: each kind
    gets the largest history of its registered sub-models (one contact
    carries one sub-model of each kind)."""
    offsets, h = {}, 0
    for kind in KINDS:
        offsets[kind] = h
        h += max((m.history for m in SUBMODELS[kind].values()), default=0)
    return offsets, h


def build_row(parts: dict) -> np.ndarray:
    """Table row from ``{kind: (sub-model name, {coefficient: value})}``."""
    row = np.zeros(LAW_NCOL)
    for kind in KINDS:
        name, values = parts[kind]
        m = by_name(kind, name)
        names = [c.name for c in m.coefficients]
        if sorted(values) != sorted(names):
            raise ValueError(f"{kind} sub-model {name!r} takes {names}, got {sorted(values)}")
        row[CODE[kind]] = m.code
        for i, c in enumerate(names):
            row[COEF[kind] + i] = values[c]
    row[LAW_DEFINED] = SET_BY_USER
    return row


def describe(row) -> dict:
    """``{kind: {"model": name, coefficient: value, ...}}`` of a table row."""
    out = {}
    for kind in KINDS:
        m = submodel(row, kind)
        out[kind] = {"model": m.name, **m.values(row)}
    return out


def check_row(row) -> str | None:
    """Why a table row cannot be evaluated (unknown codes), or None."""
    for kind in KINDS:
        if int(row[CODE[kind]]) not in SUBMODELS[kind]:
            return f"unknown {kind} sub-model code {row[CODE[kind]]:g}"
    return None


def mix_rows(row_ii, row_jj) -> tuple[np.ndarray | None, str]:
    """The default i-j row from the i-i and j-j rows (module docstring), or
    ``(None, reason)`` when the rule does not apply."""
    out = np.zeros(LAW_NCOL)
    for kind in KINDS:
        mi, mj = submodel(row_ii, kind), submodel(row_jj, kind)
        if mi.code != mj.code:
            if kind == ROLLING and "none" in (mi.name, mj.name):
                mi = by_name(kind, "none")
                out[CODE[kind]] = mi.code
                continue
            return None, f"their {kind} sub-models differ ({mi.name} and {mj.name})"
        out[CODE[kind]] = mi.code
        if mi.mix is not None:
            vals = mi.mix(row_ii, row_jj)
        else:
            base = COEF[kind]
            vals = [c.mix(float(row_ii[base + k]), float(row_jj[base + k]))
                    for k, c in enumerate(mi.coefficients)]
        out[COEF[kind]:COEF[kind] + len(vals)] = vals
    return out, ""


def dispatcher(kind: str, role: str):
    """Compiled ``dispatch(code, *args)`` over the registered sub-models of
    ``kind`` for one kernel role: an ``if code == ...`` chain (``code`` as the
    table stores it, a float holding an integer) calling each kernel with
    the role's arguments (``ROLES``), the last kernel for any other code
    (codes are checked when a row is written, see :func:`check_row`).
    Generated as source so that numba inlines the kernels: the choice is one
    comparison per kind inside the compiled loop."""
    args = ROLES[kind][role]
    entries = sorted((m.code, m.kernels[role]) for m in SUBMODELS[kind].values())
    namespace = {f"kernel{i}": k for i, (_, k) in enumerate(entries)}
    lines = [f"def {kind}_{role}(code, {args}):"]
    for i, (code, _) in enumerate(entries[:-1]):
        lines += [f"    if code == {code}:", f"        return kernel{i}({args})"]
    lines.append(f"    return kernel{len(entries) - 1}({args})")
    exec("\n".join(lines), namespace)  # noqa: S102 - source built above from the registry
    return nb.njit(inline="always")(namespace[f"{kind}_{role}"])
