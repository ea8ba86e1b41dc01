"""Two-body probes: one of the package's LAMMPS contacts, two bodies (or a body and a wall)
driven along a path by ``fix move``, every step's force and torque dumped.

A heap is chaotic: two builds, or two settings, that differ in the last digit of one force
give heaps that differ by a seed's scatter, so a slump run cannot show which term of a
contact model two builds compute differently. Bodies whose motion is imposed cannot diverge,
so a probe compares one part of the model exactly (``benchmarks/build_terms.py``), and checks
what a profile declares about it (``tests/integration/test_lammps_probes.py``).

The probes (``PROBES``):

- ``pair-normal``  a small and a mean grain pulled apart from the overlap ``load`` grain
  weights press to past the JKR neck: normal force, damping, pull-off, where the neck breaks
- ``pair-slide``   the pair at that overlap, one grain slid past the other and back: the
  tangential spring, its damping and its Coulomb cap
- ``pair-roll``    one grain spun about its centre one way and back: the rolling spring, cap
- ``pair-orbit``   one grain carried round the other over several neighbour-list rebuilds:
  the contact history carried and turned with the contact
- ``wall-normal``, ``wall-slide``, ``wall-roll``  a mean grain on the plate (``fix wall/gran``)
- ``region-slide`` the same on a plane region (``fix wall/gran/region``), as the cone is built
- ``region-orbit`` a grain carried round the inside of a cylinder region: a curved wall
- ``region-lift``  a grain held against a plane region that moves along itself, as the cone's
  wall moves past the grains it holds when it is lifted
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from . import physics as ph
from .dumps import read_frames
from .engines.deck import Deck, environment
from .execute import run_engine

PROBES = ("pair-normal", "pair-slide", "pair-roll", "pair-orbit", "wall-normal", "wall-slide",
          "wall-roll", "region-slide", "region-orbit", "region-lift")
#: grain weights on the probed contact: a grain near the foot of a 300 mm heap of grains a
#: few centimetres across carries about ten above it
LOAD = 10
#: steps of each leg of a path
LEG = 200
#: how far past its slip distance a leg drives a spring: far enough to slide on its cap
PAST_SLIP = 3.0
#: how far past the JKR pull-off distance the normal probes pull
PAST_NECK = 3.0
#: the orbits travel this many neighbour skins, so that the lists are rebuilt on the way
ORBIT_SKINS = 3.0
#: the curved wall's radius, in mean grain radii: curved more tightly than the cone's top
CYLINDER_RADII = 4.0
#: dumped per atom: force and torque, the quantities a probe compares
COLUMNS = ("fx", "fy", "fz", "tqx", "tqy", "tqz")
DUMP = "probe.dump"


@dataclass(frozen=True)
class Geometry:
    """Radii (m) of the small and the mean probe grain, grain density (kg/m³), the probed
    overlaps (m) grain–grain and grain–wall, the load (N) that presses them, the timestep
    (s) and the neighbour skin (m)."""

    r_small: float
    r_mean: float
    density: float
    overlap_pp: float
    overlap_pw: float
    load: float
    dt: float
    skin: float


def same_model(profile, wall: str = "dmt"):
    """``profile`` with the damping every LAMMPS build takes (viscoelastic) and the wall law
    ``wall``: two builds so given render decks that differ only in the wall modulus each
    types for the same contact stiffness."""
    caps = replace(profile.capabilities, damping="viscoelastic", wall_cohesion=wall)
    return replace(profile, capabilities=caps)


def loaded_overlap(load: float, e_eff: float, r_eff: float) -> float:
    """Overlap (m) at which the Hertz force 4/3·E*·√R*·δ^{3/2} equals ``load`` (N)."""
    return (3 * load / (4 * e_eff * math.sqrt(r_eff))) ** (2 / 3)


def slip_distance(contact, load: float, r_eff: float, overlap: float) -> float:
    """Tangential displacement (m) at which Mindlin's spring, k_t·√(R*δ), reaches μ·load."""
    return contact.mu_s * load / (contact.kt * math.sqrt(r_eff * overlap))


def roll_slip_distance(contact, load: float) -> float:
    """Rolling displacement (m) at which the rolling spring reaches μ_r·load."""
    return contact.mu_roll * load / contact.k_roll if contact.k_roll else 0.0


def geometry(model, pp, pw, weights: float = LOAD) -> Geometry:
    """The probes of a resolved case (``case.Model``) and its two contacts, pressed by
    ``weights`` mean-grain weights."""
    psd, glass = model.psd, model.case.glass
    r_small, r_mean = psd.d_min / 2, psd.d_mean_volume / 2
    load = weights * ph.sphere_mass(r_mean, glass.density) * ph.G_EARTH
    return Geometry(r_small, r_mean, glass.density,
                    loaded_overlap(load, pp.e_eff, ph.effective_radius(r_small, r_mean)),
                    loaded_overlap(load, pw.e_eff, r_mean), load, model.dt, model.skin)


def _cylinder_axis(g: Geometry) -> float:
    """x (m) of the cylinder's axis: the grain at the origin sits ``overlap_pw`` inside its
    wall, on the far side of the grain from the axis."""
    return -(CYLINDER_RADII * g.r_mean - g.r_mean + g.overlap_pw)


def render(name: str, g: Geometry, pp, pw) -> Deck:
    """The deck of probe ``name`` (one of ``PROBES``) with contacts ``pp`` and ``pw``
    (``engines.lammps.Contact``); it dumps every step's force and torque to ``DUMP``."""
    if name not in PROBES:
        raise ValueError(f"unknown probe {name!r}; the probes are {', '.join(PROBES)}")
    pair = name.startswith("pair")
    kind = name.split("-")[1]
    if pair:
        overlap, r_eff, c = g.overlap_pp, ph.effective_radius(g.r_small, g.r_mean), pp
        mover = (0.0, g.r_small + g.r_mean - overlap)
        atoms = [{"x": 0.0, "z": 0.0, "r": g.r_small}]
        wall = None
    else:
        overlap, r_eff, c = g.overlap_pw, g.r_mean, pw
        mover = (0.0, 0.0 if kind == "orbit" else g.r_mean - overlap)
        atoms = []
        wall = {"kind": "plate" if name.startswith("wall") else
                {"orbit": "cylinder", "lift": "moving"}.get(kind, "plane"),
                "axis_x": _cylinder_axis(g), "radius": CYLINDER_RADII * g.r_mean,
                # the plane slides along itself by a skin per leg
                "per_step": g.skin / LEG}
    atoms.append({"x": mover[0], "z": mover[1], "r": g.r_mean})
    if kind == "normal":
        neck = ph.jkr_pulloff_distance(c.gamma, r_eff, c.e_eff)
        legs = [{"style": "linear", "args": (0, 0, (overlap + PAST_NECK * neck) / LEG / g.dt)}]
    elif kind == "slide":
        v = PAST_SLIP * slip_distance(c, g.load, r_eff, overlap) / LEG / g.dt
        legs = [{"style": "linear", "args": (sign * v, 0, 0)} for sign in (1, -1)]
    elif kind == "lift":
        legs = [{"style": "linear", "args": (0, 0, 0)}] * 2
    elif kind == "roll":
        # Turns about the grain's own centre: it stays put and spins.
        rate = PAST_SLIP * roll_slip_distance(c, g.load) / r_eff / LEG / g.dt
        legs = [{"style": "rotate", "args": (mover[0], 0, mover[1], 0, sign, 0,
                                             2 * math.pi / rate)} for sign in (1, -1)]
    else:
        radius = mover[1] if pair else -_cylinder_axis(g)
        rate = ORBIT_SKINS * g.skin / radius / (2 * LEG) / g.dt
        axis = (0, 0, 0, 0, 1, 0) if pair else (_cylinder_axis(g), 0, 0, 0, 0, 1)
        legs = [{"style": "rotate", "args": (*axis, 2 * math.pi / rate)}] * 2
    ctx = {"name": name, "atoms": atoms, "density": g.density, "wall": wall, "pp": pp,
           "pw": pw, "box": 8 * g.r_mean, "skin": g.skin, "dt": g.dt, "legs": legs,
           "steps": LEG, "columns": COLUMNS, "dump": DUMP}
    return Deck("probe.in", environment("lammps").get_template("probe.in.j2").render(ctx))


def run(profile, deck: Deck) -> np.ndarray:
    """Every step's force (N) and torque (N·m) on the driven body, and where it is (m):
    an array of steps × (COLUMNS, x, y, z)."""
    with tempfile.TemporaryDirectory(prefix="dem_orch-probe-") as tmp:
        run_engine(profile, deck.write(Path(tmp)), timeout=600)
        rows, seen = [], set()
        for frame in read_frames(Path(tmp) / DUMP):
            if frame.step in seen:   # a run's last step is dumped again by the next
                continue
            seen.add(frame.step)
            k = int(np.argmax(frame["id"]))
            rows.append([frame[q][k] for q in COLUMNS + ("x", "y", "z")])
    return np.array(rows)


def slide_plateau(data: np.ndarray) -> tuple[float, float]:
    """(largest tangential force, normal force at that step), N, of a slide probe (its
    normal is z)."""
    ft = np.hypot(data[:, 0], data[:, 1])
    k = int(np.argmax(ft))
    return float(ft[k]), float(abs(data[k, 2]))
