"""Vehicles of the synthetic campaigns and the wheels they put on the rails.

The geometry is the one of ``campaign.toml`` (``[vehicles.NAME]`` tables,
read by :class:`loadshare.ingest.consist.Vehicle`).  The generator needs a few more
properties per vehicle type, all SI:

* ``empty_axle_load_N``: axle load of the empty vehicle (C70E: tare 23.8 t
  on 4 axles, ``23.8e3 * 9.81 / 4 = 58.4 kN``);
* ``wheel_diameter_m``: nominal wheel diameter (C70E 0.84 m, DF4 1.05 m),
  which sets the period of a wheel-flat impact ``pi D / v``;
* ``unsprung_mass_kg``: unsprung mass per wheel (half a wheelset, for the
  DF4 plus half of the axle-hung traction motor);
* ``can_be_empty``: a wagon (its load state is drawn per vehicle) rather
  than a locomotive (always at its service load).

Vehicle types
-------------
``DF4`` diesel locomotive (two three-axle bogies, 23 t per axle) and
``C70E`` four-axle gondola (23 t per axle loaded), as in the reference
campaigns.  ``X6`` is a six-axle wagon on two three-axle bogies.  Its
geometry and masses are *representative* of a heavy six-axle flat wagon,
not the drawing of a particular class: 1.75 m axle spacing within each
bogie, 13.0 m between the bogie centres, 1.65 m from the coupler face to the
first axle (19.8 m over couplers), 23 t per axle loaded (138 t gross) and a
30 t tare (``30e3 * 9.81 / 6 = 49.1 kN`` per axle empty).

Wheel loads: an axle with load ``Q`` [N] puts ``f Q`` on the left rail and
``(1 - f) Q`` on the right (``f = 0.5`` unless ``lateral_imbalance``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from loadshare.ingest.consist import Vehicle, axle_layout, parse_consist

G_N = 9.81

#: the ``[vehicles.*]`` tables written to campaign.toml
VEHICLE_TABLES = {
    "DF4": {"axle_positions_m": [0.0, 1.8, 3.6, 11.9, 13.7, 15.5], "axle_load_kN": 225.6,
            "front_overhang_m": 2.5, "length_m": 20.5},
    "C70E": {"axle_positions_m": [0.0, 1.83, 9.21, 11.04], "axle_load_kN": 225.6,
             "front_overhang_m": 1.468, "length_m": 13.976},
    "X6": {"axle_positions_m": [0.0, 1.75, 3.5, 13.0, 14.75, 16.5], "axle_load_kN": 225.6,
           "front_overhang_m": 1.65, "length_m": 19.8},
}

#: properties the generator needs beyond campaign.toml
VEHICLE_EXTRA = {
    "DF4": {"empty_axle_load_N": 225.6e3, "wheel_diameter_m": 1.05, "unsprung_mass_kg": 1200.0,
            "can_be_empty": False},
    "C70E": {"empty_axle_load_N": 23.8e3 * G_N / 4, "wheel_diameter_m": 0.84, "unsprung_mass_kg": 600.0,
             "can_be_empty": True},
    "X6": {"empty_axle_load_N": 30.0e3 * G_N / 6, "wheel_diameter_m": 0.84, "unsprung_mass_kg": 600.0,
           "can_be_empty": True},
}


def vehicles() -> dict:
    """``name -> Vehicle`` for the built-in vehicle types."""
    return {k: Vehicle.from_table(k, t) for k, t in VEHICLE_TABLES.items()}


@dataclass
class Wheels:
    """All wheels of one train (two per axle), front to back.

    ``offset_m`` distance behind the front coupler face [m], ``rail`` 0 left
    / 1 right, ``load_N`` static wheel load, ``mass_kg`` unsprung mass,
    ``axle`` index of the axle in the train, ``diameter_m``.
    """

    offset_m: np.ndarray
    rail: np.ndarray
    load_N: np.ndarray
    mass_kg: np.ndarray
    axle: np.ndarray
    diameter_m: np.ndarray
    flat_len_m: np.ndarray
    flat_depth_m: np.ndarray
    flat_phase_m: np.ndarray


def is_wagon(name: str) -> bool:
    """A vehicle type whose load state varies (a wagon, not a locomotive)."""
    return bool(VEHICLE_EXTRA[name]["can_be_empty"])


def vehicle_load_states(names, loaded) -> list:
    """Per-vehicle loaded flags from one flag for the whole train or one per vehicle.

    Locomotives are always at their service load (``True``)."""
    if isinstance(loaded, (bool, np.bool_)):
        flags = [bool(loaded)] * len(names)
    else:
        flags = [bool(f) for f in loaded]
        if len(flags) != len(names):
            raise ValueError(f"{len(flags)} load flags for {len(names)} vehicles")
    return [f or not is_wagon(n) for f, n in zip(flags, names)]


def train_axles(consist: str, loaded):
    """Axle layout and per-axle static loads [N] of a consist string.

    ``loaded``: one flag for every wagon of the train or a list with one flag
    per vehicle (front to back); an empty wagon's axles carry its
    ``empty_axle_load_N``."""
    vs = vehicles()
    names = parse_consist(consist, vs)
    lay = axle_layout(names, vs)
    flags = vehicle_load_states(names, loaded)
    loads = lay.load_N.copy()
    for a in range(lay.n_axles):
        i = lay.vehicle_index[a]
        if not flags[i]:
            loads[a] = VEHICLE_EXTRA[names[i]]["empty_axle_load_N"]
    return names, lay, loads


def hertz_stiffness(wheel_load_N: float, diameter_m: float) -> float:
    """Linearised Hertz contact stiffness [N/m] at the static wheel load.

    Conical-tread wheel on a worn rail head: ``delta = Gc P^(2/3)`` with
    ``Gc = 4.57e-8 R^-0.149`` [m N^-2/3] (R the wheel radius [m]), hence
    ``k_H = dP/d(delta) = 1.5 P^(1/3) / Gc``.
    """
    Gc = 4.57e-8 * (0.5 * diameter_m) ** -0.149
    return 1.5 * max(wheel_load_N, 1.0) ** (1.0 / 3.0) / Gc


def train_wheels(consist: str, loaded, left_fraction: float = 0.5):
    """Wheels of a train; returns ``(names, layout, axle_loads, Wheels)``."""
    names, lay, loads = train_axles(consist, loaded)
    na = lay.n_axles
    off = np.repeat(lay.offset_m, 2)
    rail = np.tile([0, 1], na)
    frac = np.tile([left_fraction, 1.0 - left_fraction], na)
    load = np.repeat(loads, 2) * frac
    mass = np.repeat([VEHICLE_EXTRA[names[i]]["unsprung_mass_kg"] for i in lay.vehicle_index], 2)
    diam = np.repeat([VEHICLE_EXTRA[names[i]]["wheel_diameter_m"] for i in lay.vehicle_index], 2)
    z = np.zeros(2 * na)
    w = Wheels(off, rail, load, mass.astype(float), np.repeat(np.arange(na), 2), diam.astype(float), z.copy(),
               z.copy(), z.copy())
    return names, lay, loads, w
