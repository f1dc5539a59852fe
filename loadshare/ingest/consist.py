"""Train consists: the ``DF4+C70E*20`` grammar and the axle layout it implies.

A consist lists vehicle types front to back, ``+`` separated, each optionally
repeated with ``*N``.  A vehicle type is a table of ``campaign.toml``::

    axle_positions_m  axle positions from the vehicle's first axle [m]
    axle_load_kN      nominal static axle load [kN] (field convention)
    front_overhang_m  front coupler face to first axle [m]
    length_m          over couplers [m]

The axle layout of a train is the list of distances of every axle behind
the train's front coupler face, ``s_j`` [m].  An axle is above the point
``x`` at time ``t_j(x) = t_front(x) + s_j / v`` for a train at constant speed
``v`` [m/s].
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

_TERM = re.compile(r"^\s*([A-Za-z0-9_.\-]+)\s*(?:\*\s*(\d+))?\s*$")


@dataclass(frozen=True)
class Vehicle:
    """One vehicle type (lengths in m, axle load in N)."""

    name: str
    axle_positions_m: tuple
    axle_load_N: float
    front_overhang_m: float
    length_m: float

    @classmethod
    def from_table(cls, name, table):
        """Build from a ``[vehicles.NAME]`` table of campaign.toml (``axle_load_kN``, converted to N)
        or from the campaign file's vehicle table (``axle_load_N``)."""
        pos = tuple(float(p) for p in table["axle_positions_m"])
        if len(pos) == 0 or any(b < a for a, b in zip(pos, pos[1:])):
            raise ValueError(f"vehicle {name}: axle_positions_m must be a non-empty increasing list")
        overhang = float(table.get("front_overhang_m", 0.0))
        length = float(table.get("length_m", overhang + pos[-1] + overhang))
        load = table["axle_load_N"] if "axle_load_N" in table else table.get("axle_load_kN", float("nan")) * 1e3
        return cls(name, pos, float(load), overhang, length)


def parse_consist(text: str, known) -> list[str]:
    """Expand ``"DF4+C70E*3"`` into ``["DF4", "C70E", "C70E", "C70E"]``.

    ``known`` is a collection of vehicle type names; an unknown name or a
    malformed term raises ``ValueError`` naming the term.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError("consist is empty")
    out: list[str] = []
    for term in text.split("+"):
        m = _TERM.match(term)
        if not m:
            raise ValueError(f"consist term {term.strip()!r} is not NAME or NAME*N")
        name, count = m.group(1), int(m.group(2) or 1)
        if name not in known:
            raise ValueError(f"consist names unknown vehicle {name!r} (known: {', '.join(sorted(known)) or 'none'})")
        if count < 1:
            raise ValueError(f"consist term {term.strip()!r} repeats a vehicle {count} times")
        out.extend([name] * count)
    return out


@dataclass(frozen=True)
class AxleLayout:
    """Axles of one train, front to back.

    Attributes
    ----------
    offset_m : (n_axles,) distance of each axle behind the front coupler face [m]
    load_N : (n_axles,) nominal static axle load [N]
    vehicle_index : (n_axles,) index of the vehicle in the consist
    vehicle : list of vehicle type names, front to back
    bogie : (n_axles,) index of the axle group (bogie) inside the train
    """

    offset_m: np.ndarray
    load_N: np.ndarray
    vehicle_index: np.ndarray
    vehicle: list
    bogie: np.ndarray

    @property
    def n_axles(self) -> int:
        return int(self.offset_m.size)

    def relative_to_first_axle(self) -> np.ndarray:
        """Axle distances behind the first axle [m]."""
        return self.offset_m - self.offset_m[0]


def axle_layout(names, vehicles: dict, bogie_gap_m: float = 3.0) -> AxleLayout:
    """Axle layout of a consist given as a list of vehicle type names.

    Axles of one vehicle closer than ``bogie_gap_m`` to each other are one
    bogie (an axle group); the DF4's 0/1.8/3.6 m triple is one bogie.
    """
    offsets, loads, vidx, bogie = [], [], [], []
    front = 0.0
    b = -1
    for i, name in enumerate(names):
        v = vehicles[name]
        prev = None
        for p in v.axle_positions_m:
            if prev is None or p - prev > bogie_gap_m:
                b += 1
            prev = p
            offsets.append(front + v.front_overhang_m + p)
            loads.append(v.axle_load_N)
            vidx.append(i)
            bogie.append(b)
        front += v.length_m
    return AxleLayout(np.asarray(offsets), np.asarray(loads), np.asarray(vidx), list(names), np.asarray(bogie))
