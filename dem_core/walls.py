"""Boundaries: walls of simple shapes and the rigid sleeper.

Each boundary has its own material (so that the particle-wall contact law,
with its stiffness and friction, comes from the material table entry
``(particle material, wall material)``) and an optional constant translation
velocity (m/s).  Walls are rigid and massless: they move as prescribed and the
work they do on the particles is booked as boundary work (Eq. 15, ``Delta W``).

Geometry is in :mod:`dem_core.geometry`.
"""
from __future__ import annotations

import math
import numpy as np

from .errors import DemInputError
from .geometry import BOX, CONE, CYLINDER, DISC, NPAR, PLANE, RECT
from .materials import Material


def _vec(v, key, unit=False):
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise DemInputError(f"must be 3 finite numbers, got {v!r}", key=key)
    if unit:
        n = np.linalg.norm(a)
        if n == 0:
            raise DemInputError("must not be the zero vector", key=key)
        a = a / n
    return a


def _positive(val, key):
    if not (math.isfinite(val) and val > 0):
        raise DemInputError(f"must be positive, got {val!r}", key=key)
    return float(val)


class Wall:
    """Base of all boundaries (use a subclass).  ``material`` is a
    :class:`Material`; ``velocity`` a constant translation velocity (m/s)."""

    code = -1
    material: Material
    velocity = (0.0, 0.0, 0.0)

    def params(self) -> np.ndarray:
        raise TypeError("use a Wall subclass")

    def _check_material(self):
        if not isinstance(self.material, Material) or self.material.id < 0:
            raise DemInputError("wall material must be a Material returned by Simulation.add_material",
                                key="material")


class PlaneWall(Wall):
    """Infinite plane through ``point`` with unit ``normal`` pointing into the
    particle region (one-sided: the half-space behind it is solid)."""

    code = PLANE

    def __init__(self, point, normal, material, velocity=(0.0, 0.0, 0.0)):
        self.point, self.normal, self.material, self.velocity = point, normal, material, velocity

    def params(self):
        p = np.zeros(NPAR)
        p[0:3] = _vec(self.point, "point")
        p[3:6] = _vec(self.normal, "normal", unit=True)
        return p


class RectWall(Wall):
    """Finite rectangle (two-sided): centre, unit normal, in-plane axis ``u``
    (made normal to ``normal``), half sizes ``half_u`` along u and ``half_v``
    along ``normal x u`` (m)."""

    code = RECT

    def __init__(self, center, normal, u, half_u, half_v, material, velocity=(0.0, 0.0, 0.0)):
        self.center, self.normal, self.u = center, normal, u
        self.half_u, self.half_v = half_u, half_v
        self.material, self.velocity = material, velocity

    def params(self):
        p = np.zeros(NPAR)
        n = _vec(self.normal, "normal", unit=True)
        u = _vec(self.u, "u")
        u = u - (u @ n) * n
        if np.linalg.norm(u) < 1e-12:
            raise DemInputError("must not be parallel to the normal", key="u")
        p[0:3] = _vec(self.center, "center")
        p[3:6] = n
        p[6:9] = u / np.linalg.norm(u)
        p[9] = _positive(self.half_u, "half_u")
        p[10] = _positive(self.half_v, "half_v")
        return p


class DiscWall(Wall):
    """Flat disc (two-sided) of ``radius`` (m) with unit ``normal``."""

    code = DISC

    def __init__(self, center, normal, radius, material, velocity=(0.0, 0.0, 0.0)):
        self.center, self.normal, self.radius = center, normal, radius
        self.material, self.velocity = material, velocity

    def params(self):
        p = np.zeros(NPAR)
        p[0:3] = _vec(self.center, "center")
        p[3:6] = _vec(self.normal, "normal", unit=True)
        p[6] = _positive(self.radius, "radius")
        return p


class CylinderWall(Wall):
    """Lateral surface of a cylinder (two-sided): axis through ``point`` along
    unit ``axis``, ``radius`` (m), from ``h0`` to ``h1`` (m) along the axis."""

    code = CYLINDER

    def __init__(self, point, axis, radius, h0, h1, material, velocity=(0.0, 0.0, 0.0)):
        self.point, self.axis, self.radius, self.h0, self.h1 = point, axis, radius, h0, h1
        self.material, self.velocity = material, velocity

    def params(self):
        if not self.h1 > self.h0:
            raise DemInputError("need h1 > h0", key="h1")
        p = np.zeros(NPAR)
        p[0:3] = _vec(self.point, "point")
        p[3:6] = _vec(self.axis, "axis", unit=True)
        p[6] = _positive(self.radius, "radius")
        p[7], p[8] = float(self.h0), float(self.h1)
        return p


class ConeWall(Wall):
    """Lateral surface of a cone frustum (a funnel; two-sided): axis through
    ``point`` along unit ``axis``; radius ``r0`` at height ``h0`` and ``r1``
    at ``h1`` (m, radii >= 0, not both zero)."""

    code = CONE

    def __init__(self, point, axis, r0, h0, r1, h1, material, velocity=(0.0, 0.0, 0.0)):
        self.point, self.axis = point, axis
        self.r0, self.h0, self.r1, self.h1 = r0, h0, r1, h1
        self.material, self.velocity = material, velocity

    def params(self):
        if self.r0 < 0 or self.r1 < 0 or (self.r0 == 0 and self.r1 == 0):
            raise DemInputError("radii must be >= 0 and not both zero", key="r0")
        if self.h0 == self.h1 and self.r0 == self.r1:
            raise DemInputError("degenerate cone", key="h1")
        p = np.zeros(NPAR)
        p[0:3] = _vec(self.point, "point")
        p[3:6] = _vec(self.axis, "axis", unit=True)
        p[6], p[7], p[8], p[9] = float(self.r0), float(self.h0), float(self.r1), float(self.h1)
        return p


class BoxSleeper(Wall):
    """Rigid axis-aligned box (a sleeper, or a loading plate) guided to move
    vertically (along z).

    Driven either by a prescribed vertical ``force`` (N, positive up, the
    load acts downward so pass negative values), given as a callable
    ``force(t)`` or an array ``[[t0, F0], [t1, F1], ...]`` interpolated
    linearly (held constant outside), or by a prescribed ``velocity``
    (3-vector in m/s, or callable ``velocity(t) -> 3-vector``).

    In force mode the sleeper obeys ``M dv_z/dt = F(t) + F_c,z + M g_z``
    (``F_c`` the resultant contact force of the particles on it, ``M`` =
    ``mass`` in kg; the weight term only when ``include_weight``), integrated
    with the same velocity-Verlet scheme as the particles.

    After a run, :attr:`displacement` (m, from the initial centre),
    :attr:`velocity_now` (m/s) and :attr:`contact_force` (N, force of the
    particles on the sleeper) report its state.
    """

    code = BOX

    def __init__(self, center, half_extents, material, *, mass=None, force=None,
                 velocity=None, include_weight=True):
        if (force is None) == (velocity is None):
            raise DemInputError("give exactly one of force or velocity", key="BoxSleeper")
        self.center = _vec(center, "center")
        self.half_extents = _vec(half_extents, "half_extents")
        if np.any(self.half_extents <= 0):
            raise DemInputError("must be positive", key="half_extents")
        self.material = material
        self.force = force
        self.include_weight = bool(include_weight)
        if force is not None:
            if mass is None:
                raise DemInputError("force-driven sleeper needs a mass (kg)", key="mass")
            self.mass = _positive(mass, "mass")
            self._force_fn = _history_function(force, "force")
            self.prescribed_velocity = None
            self.velocity = (0.0, 0.0, 0.0)
        else:
            self.mass = 0.0 if mass is None else _positive(mass, "mass")
            if callable(velocity):
                self.prescribed_velocity = velocity
                self.velocity = tuple(_vec(velocity(0.0), "velocity"))
            else:
                v = tuple(_vec(velocity, "velocity"))
                self.prescribed_velocity = lambda t, v=v: v
                self.velocity = v
            self._force_fn = None
        self.sim = None
        self.index = -1

    @property
    def force_driven(self) -> bool:
        return self._force_fn is not None

    def params(self):
        p = np.zeros(NPAR)
        p[0:3] = self.center
        p[3:6] = self.half_extents
        return p

    def drive(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 3): external force (force mode, only z used) or the
        prescribed velocity at the given times (s)."""
        out = np.zeros((len(times), 3))
        if self._force_fn is not None:
            out[:, 2] = self._force_fn(times)
        else:
            for k, t in enumerate(times):
                out[k] = _vec(self.prescribed_velocity(float(t)), "velocity")
        return out

    # --- reporting, filled by the owning Simulation -------------------------
    def _state(self):
        if self.sim is None:
            raise DemInputError("sleeper is not attached to a Simulation", key="BoxSleeper")
        return self.sim._bnd_state(self.index)

    @property
    def position(self) -> np.ndarray:
        """Current centre (m)."""
        return self._state()[0]

    @property
    def displacement(self) -> np.ndarray:
        """Centre displacement from the initial centre (m)."""
        return self._state()[0] - self.center

    @property
    def velocity_now(self) -> np.ndarray:
        """Current velocity (m/s)."""
        return self._state()[1]

    @property
    def contact_force(self) -> np.ndarray:
        """Resultant force of the particles on the sleeper (N)."""
        return self._state()[2]


def _history_function(hist, key):
    """Callable ``f(t_array) -> array`` from a callable or a (t, F) table."""
    if callable(hist):
        def f(t, hist=hist):
            t = np.asarray(t, dtype=float)
            try:
                val = np.asarray(hist(t), dtype=float)
                if val.shape == t.shape:
                    return val
            except Exception:  # noqa: BLE001 - scalar-only callables are vectorised below
                pass
            return np.array([float(hist(float(tt))) for tt in t])
        return f
    arr = np.asarray(hist, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 1 or not np.all(np.isfinite(arr)):
        raise DemInputError("must be a callable or an (n, 2) table of time (s) and value", key=key)
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise DemInputError("times must increase", key=key)
    return lambda t, a=arr: np.interp(t, a[:, 0], a[:, 1])
