"""Vehicles of the synthetic campaigns and the wheels they put on the rails.

The geometry is the one of ``campaign.toml`` (``[vehicles.NAME]`` tables,
read by :class:`loadshare.consist.Vehicle`).  The generator needs a few more
properties per vehicle type, all SI:

* ``empty_axle_load_N``: axle load of the empty vehicle (C70E: tare 23.8 t
  on 4 axles, ``23.8e3 * 9.81 / 4 = 58.4 kN``);
* ``wheel_diameter_m``: nominal wheel diameter (C70E 0.84 m, DF4 1.05 m),
  which sets the period of a wheel-flat impact ``pi D / v``;
* ``unsprung_mass_kg``: unsprung mass per wheel (half a wheelset, for the
  DF4 plus half of the axle-hung traction motor).

Wheel loads: an axle with load ``Q`` [N] puts ``f Q`` on the left rail and
``(1 - f) Q`` on the right (``f = 0.5`` unless ``lateral_imbalance``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..consist import Vehicle, axle_layout, parse_consist

G_N = 9.81

#: the ``[vehicles.*]`` tables written to campaign.toml
VEHICLE_TABLES = {
    "DF4": {"axle_positions_m": [0.0, 1.8, 3.6, 11.9, 13.7, 15.5], "axle_load_kN": 225.6,
            "front_overhang_m": 2.5, "length_m": 20.5},
    "C70E": {"axle_positions_m": [0.0, 1.83, 9.21, 11.04], "axle_load_kN": 225.6,
             "front_overhang_m": 1.468, "length_m": 13.976},
}

#: properties the generator needs beyond campaign.toml
VEHICLE_EXTRA = {
    "DF4": {"empty_axle_load_N": 225.6e3, "wheel_diameter_m": 1.05, "unsprung_mass_kg": 1200.0,
            "can_be_empty": False},
    "C70E": {"empty_axle_load_N": 23.8e3 * G_N / 4, "wheel_diameter_m": 0.84, "unsprung_mass_kg": 600.0,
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


def train_axles(consist: str, loaded: bool):
    """Axle layout and per-axle static loads [N] of a consist string."""
    vs = vehicles()
    names = parse_consist(consist, vs)
    lay = axle_layout(names, vs)
    loads = lay.load_N.copy()
    if not loaded:
        for a in range(lay.n_axles):
            name = names[lay.vehicle_index[a]]
            if VEHICLE_EXTRA[name]["can_be_empty"]:
                loads[a] = VEHICLE_EXTRA[name]["empty_axle_load_N"]
    return names, lay, loads


def hertz_stiffness(wheel_load_N: float, diameter_m: float) -> float:
    """Linearised Hertz contact stiffness [N/m] at the static wheel load.

    Conical-tread wheel on a worn rail head: ``delta = Gc P^(2/3)`` with
    ``Gc = 4.57e-8 R^-0.149`` [m N^-2/3] (R the wheel radius [m]), hence
    ``k_H = dP/d(delta) = 1.5 P^(1/3) / Gc``.
    """
    Gc = 4.57e-8 * (0.5 * diameter_m) ** -0.149
    return 1.5 * max(wheel_load_N, 1.0) ** (1.0 / 3.0) / Gc


def train_wheels(consist: str, loaded: bool, left_fraction: float = 0.5):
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
