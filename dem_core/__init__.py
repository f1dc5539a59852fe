"""dem_core - a compact discrete element method (DEM) for ballast and sand.

Spheres and rigid multi-sphere clumps (e.g. 34-ball ballast stones) between
walls and a loading sleeper, with the linear spring-dashpot-slider contact of
the reference paper (Section 4, Eqs. 5-14) or Hertz-Mindlin, and the
paper's energy bookkeeping (Eqs. 15-23).  Small interchangeable pieces
(materials and contact sub-models, wall shapes, the sleeper drive, fixes)
around one compiled step loop (numba, ``cache=True``; the cache is dropped
once whenever any dem_core source changed, since kernels are inlined across
files), in the spirit of LAMMPS/LIGGGHTS.

Units: SI throughout - m, s, kg, N, Pa, J, rad.

Quick start
-----------
::

    from dem_core import Simulation, PlaneWall, BoxSleeper, clump_template
    sim = Simulation((0, 0, 0), (0.1, 0.1, 0.2), gravity=(0, 0, -9.81),
                     seed=1, local_damping=0.7)
    sand = sim.add_material("sand", density=2650.0)
    steel = sim.add_material("steel", density=7800.0)
    sim.set_contact(sand, sand, kn=2e5, ks=1.5e5, mu=0.65, beta_n=0.2)
    sim.set_contact(sand, steel, kn=1e8, ks=1e8, mu=0.1)
    sim.add_spheres(positions, radii, material=sand)
    sim.add_clumps(clump_template(centres, radii), com_positions,
                   orientations="random", material=sand)
    sim.add_wall(PlaneWall((0, 0, 0), (0, 0, 1), material=steel))
    sim.run_to_equilibrium(ratio=1e-4, max_steps=200_000)
    sim.add_sleeper(BoxSleeper(centre, half_extents, steel, mass=100.0,
                               force=[[0.0, 0.0], [0.01, -20e3]]))
    sim.energy.reset()
    sim.run(time=0.02, progress=True)        # dt = 0.3 x critical by default
    sim.energy.components(), sim.energy.balance_error()

Model
-----
Contact laws (:mod:`dem_core.laws`) are stored per material pair (walls
have materials too) and made of four sub-models, each chosen by an integer
code in the pair's row of the law table: normal, tangential, damping and
rolling.  Each declares its coefficients (names, units, mixing rule) and its
contact-history slots; the compiled loop dispatches on the codes.  Laws:

``"linear"`` (default, :class:`ContactLaw`), the paper's Eqs. 5-14::

    F = F_n n + F_s                                       (Eqs. 5-7)
    F_n = k_n delta + 2 beta_n sqrt(m_c k_n) d(delta)/dt   (Eqs. 8, 11)
    F_s <- R(F_s) - k_s v_t dt                            (Eq. 9, history)
    |F_s| <= mu max(F_n, 0)  (slip; shear dashpot off while sliding, Eq. 10)
    F_s^d = -2 beta_s sqrt(m_c k_s) v_t  (sticking)       (Eq. 12)

``R`` rotates the stored shear spring with the contact frame (projection on
the new tangent plane, magnitude kept).  ``m_c = m_A m_B/(m_A + m_B)`` (clump
mass for clump members; ``m_A`` against walls).  Stiffness either given or
from an effective modulus (Eqs. 13-14): ``k_n = pi r^2 E_c / (R_A + R_B)``,
``r = min(R_A, R_B)``, ``k_s = k_n / k*`` (walls: ``k_n = pi R E_c``).
The normal restitution of the linear dashpot is
``e = exp(-beta pi / sqrt(1 - beta^2))`` and the contact lasts
``t_c = pi / (omega_n sqrt(1 - beta^2))``, ``omega_n = sqrt(k_n/m_c)``.

``"hertz_mindlin"`` (:mod:`dem_core.laws.hertz_mindlin`): Hertz
``F_n = 4/3 E* sqrt(R*) delta^(3/2)``, Tsuji-type dashpots
``c = 2 sqrt(5/6) beta sqrt(m* S)`` on the tangent stiffnesses
``S_n = 2 E* sqrt(R* delta)``, ``k_t = 8 G* sqrt(R* delta)`` (Mindlin, no
slip; the stored tangential force follows ``k_t``), same Coulomb slider::

    sim.set_contact(glass, glass, model="hertz_mindlin", youngs_modulus=63e9,
                    poisson_ratio=0.23, restitution=0.9, mu=0.3)

Optional rolling resistance for either law: elastic-plastic rolling spring
``k_r = k_s R_eff^2`` limited to ``mu_r R_eff F_n``.

A pair of different materials that is not set explicitly takes the default
mixing rule from the two like-pair laws (same sub-models required):
stiffnesses and moduli as springs in series (harmonic mean, exact for
Hertz's ``E*`` and ``G*``), geometric means of friction coefficients and of
restitution coefficients.  ``sim.contact_law(a, b)`` shows a pair's law.

Local (non-viscous) damping as in PFC: ``F_d = -alpha |F| sign(v)`` per
component, on forces and torques of free spheres and clumps.

Integration: velocity Verlet; clumps keep their lab angular momentum and
rotate by a symmetric splitting of the free-rotor flow into exact rotations
about the principal axes (NO_SQUISH-like), so a torque-free body keeps
``L`` exactly and its energy without drift.  Clump mass, centre of mass and
inertia come from the union of the spheres (exact sums without overlaps,
voxel integration otherwise).

Time step: ``Simulation.critical_timestep()`` =
``min_i min(sqrt(m_i/k_n), sqrt(I_i/(k_s R_i^2)))`` (one contact spring;
overlap-dependent stiffnesses at an overlap of 1 % of ``R_eff``);
``run(dt=None)`` uses ``0.3`` of it (the paper's reduction factor).  Dense
packings have several contacts per particle and shear dashpots act on the
small rotational inertia: keep ``beta_s`` small there or lower ``safety``.

Boundaries (:mod:`dem_core.walls`): ``PlaneWall`` (half-space),
``RectWall``, ``DiscWall``, ``CylinderWall``, ``ConeWall`` (funnels) and
``BoxSleeper`` (rigid box guided vertically, driven by a force history -
callable or (t, F) table - or by a prescribed velocity; reports
``displacement``, ``velocity_now`` and ``contact_force``).  Walls may move at
a constant velocity.

Neighbour search: cell lists, a half Verlet list with skin (default 0.3
mean radius), rebuilt when some sphere moved more than ``skin/2``; contact
history is carried across rebuilds.  Each build also lists, per sphere, the
walls it can reach before the next build (every moving boundary, fixed ones
closer than the skin), so the force pass only tests those.  Forces are
summed per sphere in a fixed order (no atomics), so results do not depend
on the thread count.
Systems under 4000 spheres run on one thread (``threads=`` overrides).

Energy (Eqs. 15-23, :class:`dem_core.energy.EnergyTracker`)::

    W = dE_k + dE_g + dE_s + E_dashpot + E_local + E_friction + E_rolling

boundary work ``W`` (walls and sleepers on particles, trapezoidal), kinetic
(translation + rotation, Eqs. 18-19), gravitational potential, strain
energy (Eq. 17, contacts with walls included; Hertz: ``2/5 F_n delta``),
dashpot work (Eqs. 22-23),
local damping work, friction slip work (Eqs. 20-21: mean shear force times
slip increment), rolling slip.  ``sim.energy.balance_error()`` reports the
closure relative to the input work.

Equilibrium: ``sim.run_to_equilibrium(ratio)`` runs until PFC's ratio
mean |net force on bodies| / mean |contact force| falls below ``ratio``.

State and output
----------------
All state lives in numpy arrays: ``sim.state_arrays()`` returns copies
(keys ``sphere_*``, ``clump_*``, ``boundary_*``, ``neighbor_*``,
``contact_table``, ``energy_baseline``, ``time``, ``step_count``, ...) and
``sim.load_state_arrays(d)`` restores them into a simulation built with the
same materials and walls; continuing gives the identical trajectory.
Read-only views: ``positions``, ``velocities``, ``angular_velocities``,
``forces``, ``torques``, ``radii``, ``masses``, ``material_ids``,
``clump_ids`` (-1 for free spheres), ``clump_positions``,
``clump_orientations``, ``clump_velocities``, ``clump_angular_momenta``,
``time``, ``step_count``.  ``sim.contacts(include_walls=False)`` returns
arrays ``i, j, point, normal_force, shear_force, overlap`` for force chains.
``sim.add_fix(fn, every=N)`` calls ``fn(sim)`` every N steps (writers).

Bad input raises :class:`DemInputError` (a ``ValueError``) with a one-line
message.

Threads
-------
The kernels run in parallel with numba's ``prange``; set the number with
``numba.set_num_threads(n)``.  Importing ``dem_core`` asks numba for its
OpenMP threading layer, whose launch cost suits the several short parallel
regions of each step (on two cores, a 2-thread speedup of about 1.8 where
TBB gave about 1.5).  numba fixes its layer when it first launches threads,
so import ``dem_core`` before calling ``numba.set_num_threads`` or running
any other parallel numba code; ``numba.threading_layer()`` says which one
runs.
"""
import os as _os

import numba as _numba

# The step loop launches several short parallel regions per step; OpenMP's
# launch latency is far lower than TBB's on a busy machine, so prefer it
# unless the user chose a layer (it only matters before the first launch).
if "NUMBA_THREADING_LAYER" not in _os.environ and \
        "NUMBA_THREADING_LAYER_PRIORITY" not in _os.environ:
    _numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]

from .clumps import ClumpTemplate, ballast_stone_template, clump_template, union_mass_properties
from .errors import DemInputError
from .energy import EnergyTracker
from .materials import (ContactLaw, Material, damping_from_restitution, restitution_from_damping,
                        stiffness_from_modulus)
from .packing import cubic_lattice, random_nonoverlapping
from .simulation import Simulation
from .walls import BoxSleeper, ConeWall, CylinderWall, DiscWall, PlaneWall, RectWall, Wall

__all__ = [
    "BoxSleeper", "ClumpTemplate", "ConeWall", "ContactLaw", "CylinderWall", "DemInputError",
    "DiscWall", "EnergyTracker", "Material", "PlaneWall", "RectWall", "Simulation", "Wall",
    "ballast_stone_template", "clump_template", "cubic_lattice", "random_nonoverlapping", "damping_from_restitution",
    "restitution_from_damping", "stiffness_from_modulus", "union_mass_properties",
]

# kernels are inlined across files: recompile whatever an edit made stale
from ._numba_cache import drop_stale_caches as _drop_stale_caches  # noqa: E402

_drop_stale_caches(__name__)
