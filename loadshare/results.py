"""What every result of the public API can be turned into.

A result is a frozen dataclass.  ``to_dict()`` gives the documented JSON
contract (plain Python, NaN as ``None``), ``to_json()`` the same as text
(or written atomically to a file), ``to_dataframe()`` a tidy table with one
row per passage, axle, sleeper and quantity (:data:`TIDY_COLUMNS`; a
column that does not apply to a row is empty), and ``to_xarray()`` where a
result has dimensions.
"""
from __future__ import annotations

import abc
import json
import os
from pathlib import Path
from typing import Any, Iterable

import pandas as pd

#: the columns of every tidy table: where (passage, axle, sleeper), what
#: (quantity, estimate: the method behind the value), the value and its unit
TIDY_COLUMNS = ("passage", "axle", "sleeper", "quantity", "estimate", "value", "unit")


def tidy_row(quantity: str, value: Any, unit: str, *, passage: str | None = None, axle: int | None = None,
             sleeper: str | None = None, estimate: str = "") -> dict[str, Any]:
    """One row of a tidy table."""
    return {"passage": passage, "axle": axle, "sleeper": sleeper, "quantity": quantity,
            "estimate": estimate, "value": None if value is None else float(value), "unit": unit}


def tidy_frame(rows: Iterable[dict[str, Any]]) -> pd.DataFrame:
    """The rows as a table of :data:`TIDY_COLUMNS` (``axle`` a nullable integer)."""
    df = pd.DataFrame(list(rows), columns=list(TIDY_COLUMNS))
    df["axle"] = df["axle"].astype("Int64")
    df["value"] = df["value"].astype(float)
    return df


def plain(obj: Any) -> Any:
    """``obj`` as plain JSON-ready Python: NumPy values converted, NaN and infinities as ``None``."""
    from loadshare.atomic import _clean, _default

    return _clean(json.loads(json.dumps(obj, default=_default)))


class ResultMixin(abc.ABC):
    """``to_json`` from ``to_dict``; subclasses give ``to_dict`` and ``to_dataframe``."""

    @abc.abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """The result as a plain dictionary."""

    def to_json(self, path: str | os.PathLike | None = None, *, indent: int = 2) -> str:
        """The result as JSON text (NaN as null); with ``path`` also written there atomically."""
        from loadshare.atomic import write_text

        text = json.dumps(plain(self.to_dict()), indent=indent, allow_nan=False)
        if path is not None:
            write_text(Path(path), text + "\n")
        return text
