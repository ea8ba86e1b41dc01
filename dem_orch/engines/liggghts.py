"""The LIGGGHTS template: how LIGGGHTS expresses a plan and the two-body tests, and how its
output is read. Which build is present comes from the profile.

A deck runs the scene's stage script in the vocabulary of ``templates/liggghts/_lib.j2``,
with the same packing (read with ``read_data``; ``atom_style granular`` takes the sphere
layout), stage markers, thermo columns, dumps and restart files as on LAMMPS, so the run
code, the dump reader and the metrics are shared. What differs: the walls are STL meshes
(``fix mesh/surface`` in one ``fix wall/gran``, meshed by ``dem_orch.meshes``), moving walls
use ``fix move/mesh``, and each stage ends by a loop of short runs, 3.8.0 having no
``fix halt``.

Contact model: ``pair_style gran model hertz tangential history cohesion sjkr
rolling_friction epsd2``, with per-type material tables (``fix property/global``). In a
scene's deck each size class the fill holds is an atom type of its own (1 to n, smallest
first), the steel walls are type n + 1 and a sector's mirror planes type n + 2 (primitive
planes with the grain–image contact, ``mirror_contact``); the two-body decks have one grain
type and the steel. How each measured parameter reaches it:

- γ → ``cohesionEnergyDensity`` k so that the pull-off force is the study's 1.5·π·γ·R*
  (``physics.sjkr_cohesion_energy_density``), per type pair at that pair's own R*: SJKR's
  pull-off grows as k³R*², the study's as γR*, so one k for all pairs, matched at the
  representative grain, gave a grain of radius R about R/R_ref times the study's force
  (0.38× for the smallest class, 1.28× for the largest); per size class every pair gets
  the study's force. The other tables take one value for all grain pairs and one for all
  grain–wall pairs.
- e → ``coefficientRestitution``. Hertz damps with β(e) of the value typed in; without
  cohesion it delivers it (B1 pp at 0.5 m/s: 0.249 in, 0.249 out), but SJKR's attraction
  deepens and slows the impact and the same input rebounds far lower (0.14 pp, 0.17 pw).
  So the input is calibrated by two-body collisions (``calibration.calibrate``), as for
  LAMMPS; the LIGGGHTS range of the input is 0.05 < e ≤ 1.
- μ_r → ``coefficientRollingFriction`` of ``epsd2`` (``physics.epsd2_rolling_friction_input``).
  epsd2 rather than cdt: the study's μ_r is a static threshold (a ball on a plate tilted
  below tan θ = μ_r stays put), which a spring with a torque cap holds, while cdt's constant
  torque flips with the spin every step at rest; epsd2 is also the form of LAMMPS ``rolling
  sds``, so both engines share one rolling model. Both are equally slow in 3.8.0 (neither
  sjkr+epsd2 nor sjkr+cdt is in the build's optimised list).
- μ_s → ``coefficientFriction``; E, ν per type, from which LIGGGHTS forms E* and G* by the
  standard Hertz–Mindlin mixing (walls included: the wall is type 2's material, no quirk).
- The friction and rolling caps: ``tangential_reduce on`` (the last word of the pair style
  and of the wall fix), so that both see the net normal force, Hertz minus SJKR's
  attraction. LIGGGHTS' default caps them at μ times the Hertz force alone, which in a
  loaded contact is the load plus the attraction at its overlap; that attraction grows with
  the overlap (2πkR*δ), to several pull-off forces under a few grain weights. LAMMPS' JKR
  (μ·|F_ne + 2F_pulloff|, after Marshall 2009) caps friction at μ times the load
  plus twice the pull-off force, whatever the overlap: closer to the net force than to the
  Hertz force. With the default, B1 at ``ci`` spread to 407 mm against LAMMPS' 489 mm; with
  the net force, 495 mm.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import meshes
from .. import physics as ph
from ..errors import EngineNotFound
from ..fidelity import Fidelity
from ..mixes import Material, Mix, SizeDistribution
from ..shapes import cut_to_sector
from .base import EngineTemplate, collision_box, collision_kinematics, deck_context
from .deck import Deck, deck_meta, environment
from .profiles import MESH_WALL_FIXES, EngineProfile

COHESION = "sjkr"
#: whether SJKR's attraction is taken off the normal force the friction and rolling caps
#: see (module docstring)
TANGENTIAL_REDUCE = True
ROLLING = "epsd2"
#: atom types of the two-body decks: the grains and the walls (the walls' material, not
#: atoms); a scene's deck has one grain type per size class it holds (``Packing.class_types``)
TYPES = {"glass": 1, "steel": 2}

#: the engine's log file in a run directory (LIGGGHTS' own default name)
LOG = "log.liggghts"
#: wall meshes in a run directory are <prefix><name>.stl: the deck reads them there, and so
#: does a resumed run (LIGGGHTS needs the files again after read_restart).
WALL_PREFIX = "wall-"
#: number format of the dumped columns: 7 significant digits resolve a micrometre on a
#: metre-sized plate, as the LAMMPS deck writes them.
DUMP_FORMAT = "%.7g"

#: the pull-off deck starts pressed this many peak overlaps δ_m deep, past the force minimum
PULLOFF_START = 4.0
#: pull slowly enough that damping adds at most this fraction to the peak attraction
PULLOFF_DAMPING_SHARE = 1e-3
#: force samples printed over a pull-off; the peak is flat, so this resolves it to < 1e-5
PULLOFF_SAMPLES = 4000


@dataclass(frozen=True)
class Contact:
    """Engine inputs of one contact pair (pp: type 1–1, pw: type 1–2), SI.

    ``damping_input`` is the coefficientRestitution typed in; ``damping`` names the
    calibration bracket it is searched in. ``E_other``/``nu_other`` are the other body's: the
    grain again (pp) or the steel (pw).
    """

    E: float                        # Young's modulus of the grains, Pa
    nu: float
    E_other: float                  # Pa
    nu_other: float
    damping: str
    damping_input: float
    mu_s: float
    mu_roll: float                  # coefficientRollingFriction
    cohesion: str
    rolling: str
    cohesion_energy_density: float  # k, J/m³
    tangential_reduce: bool         # friction and rolling caps on the net normal force
    hard_particles: bool            # E above the build's limit: needs `hard_particles yes`
    soft_particles: bool            # E below it: needs `soft_particles yes`
    e_eff: float                    # the pair modulus LIGGGHTS forms, Pa (checks, tests)
    r_eff: float                    # R* the cohesion was matched at, m
    restitution: float              # the measured e this contact must reproduce
    pulloff_force: float            # the study's force k was matched to, N


def contacts(mix: Mix, glass: Material, steel: Material, fidelity: Fidelity,
             psd: SizeDistribution, profile: EngineProfile,
             damping_input: dict[str, float] | None = None) -> dict[str, Contact]:
    """Particle–particle and particle–wall contacts for a mix at a fidelity on a build.

    ``psd`` is the size distribution as modelled (already scaled); its volume-mean grain is
    the representative one. The grains take the fidelity's model shear modulus, the steel
    its real one. ``damping_input`` maps "pp"/"pw" to calibrated coefficientRestitution
    inputs; None gives e itself, used only to build calibration decks.
    """
    cap = profile.capabilities
    e_p = ph.youngs_modulus(fidelity.shear_modulus, glass.poisson)
    e_s = ph.youngs_modulus(steel.shear_modulus, steel.poisson)
    hard = max(e_p, e_s) > cap.hard_particles_above
    soft = min(e_p, e_s) < cap.soft_particles_below
    r_ref = psd.d_mean_volume / 2
    damping_input = damping_input or {"pp": mix.e_pp, "pw": mix.e_pw}
    out = {}
    for kind, other, e_mix, mu_s, mu_r in (
            ("pp", glass, mix.e_pp, mix.mu_s_pp, mix.mu_r_pp),
            ("pw", steel, mix.e_pw, mix.mu_s_pw, mix.mu_r_pw)):
        e_o = e_p if other is glass else e_s
        e_eff = ph.effective_modulus(e_p, glass.poisson, e_o, other.poisson)
        r_eff = ph.effective_radius(r_ref, r_ref if other is glass else None)
        out[kind] = Contact(
            E=e_p, nu=glass.poisson, E_other=e_o, nu_other=other.poisson,
            damping=cap.damping, damping_input=damping_input[kind], mu_s=mu_s,
            mu_roll=ph.epsd2_rolling_friction_input(mu_r, r_ref, r_eff),
            cohesion=COHESION, rolling=ROLLING,
            cohesion_energy_density=ph.sjkr_cohesion_energy_density(mix.gamma, r_eff, e_eff),
            tangential_reduce=TANGENTIAL_REDUCE,
            hard_particles=hard, soft_particles=soft, e_eff=e_eff, r_eff=r_eff,
            restitution=e_mix, pulloff_force=ph.pulloff_force(mix.gamma, r_eff, "study"))
    out["pm"] = mirror_contact(out["pp"], e_s, steel.poisson, r_ref)
    return out


def mirror_contact(pp: Contact, e_rigid: float, nu_rigid: float, radius: float) -> Contact:
    """The contact of a grain of ``radius`` (m) with a mirror plane (pm): its grain–grain
    contact ``pp`` with its own image, as a primitive wall of a type of its own expresses it
    (``dem_orch.physics``, mirror planes). The plane takes the steel's material
    (``e_rigid`` Pa, ``nu_rigid``): E* is then the grain's E/(1−ν²) within 1e-4, twice the
    pair's, as the image's Hertz force asks. The damping input is the pair's: Hertz damps
    with β(e)·√(S_n·m*), which at twice S_n and twice m* is twice the pair's coefficient, at
    half the pair's closing speed. No sliding friction: the image's surface slides with the
    grain's."""
    e_eff = ph.effective_modulus(pp.E, pp.nu, e_rigid, nu_rigid)
    return replace(pp, E_other=e_rigid, nu_other=nu_rigid, mu_s=0.0,
                   mu_roll=ph.mirror_epsd2_rolling_input(pp.mu_roll),
                   cohesion_energy_density=ph.mirror_sjkr_energy_density(
                       pp.cohesion_energy_density),
                   e_eff=e_eff, r_eff=radius)


def class_cohesion(mix: Mix, radii: list[float], pp: Contact, pw: Contact
                   ) -> tuple[list[list[float]], list[float]]:
    """SJKR energy densities k (J/m³) of every pair of the size classes of ``radii`` (m, the
    modelled sizes) and of every class on the steel, each matched to the study's pull-off
    force at that pair's R*, with the moduli E* of ``pp`` and ``pw``."""
    k_pp = [[ph.sjkr_cohesion_energy_density(mix.gamma, ph.effective_radius(a, b), pp.e_eff)
             for b in radii] for a in radii]
    k_pw = [ph.sjkr_cohesion_energy_density(mix.gamma, a, pw.e_eff) for a in radii]
    return k_pp, k_pw


def material_tables(pp: Contact, pw: Contact, k_pp: list[list[float]] | None = None,
                    k_pw: list[float] | None = None, pm: Contact | None = None) -> dict:
    """The ``fix property/global`` tables: n grain types (n = len(k_pw), one without the
    class tables), the steel as type n + 1 and, with ``pm``, the mirror planes as type n + 2.
    Per type (``youngsModulus``, ``poissonsRatio``) and per type pair, row by row; grain
    pairs take ``pp``'s values, a grain on the steel ``pw``'s, a grain on a mirror ``pm``'s
    with its own class pair's cohesion (the image is of its own size), the cohesion per
    class pair. Walls never touch walls: a wall pair repeats the last grain class's value on
    the first of the two walls, which keeps the table symmetric and in range."""
    if k_pp is None:
        k_pp, k_pw = [[pp.cohesion_energy_density]], [pw.cohesion_energy_density]
    n = len(k_pw)
    walls = [pw] + ([pm] if pm is not None else [])
    k_wall = [k_pw] + ([[k_pp[a][a] for a in range(n)]] if pm is not None else [])

    def pairs(grains, wall):
        def one(a, b):
            if a < n and b < n:
                return grains(a, b)
            grain, other = (a, b) if a < n else (b, a) if b < n else (n - 1, min(a, b))
            return wall(other - n, grain)
        return [one(a, b) for a in range(n + len(walls)) for b in range(n + len(walls))]

    def same(field):
        return pairs(lambda a, b: getattr(pp, field), lambda w, a: getattr(walls[w], field))

    return {"types": n + len(walls),
            "youngsModulus": [pp.E] * n + [w.E_other for w in walls],
            "poissonsRatio": [pp.nu] * n + [w.nu_other for w in walls],
            "coefficientRestitution": same("damping_input"),
            "coefficientFriction": same("mu_s"),
            "coefficientRollingFriction": same("mu_roll"),
            "cohesionEnergyDensity": pairs(lambda a, b: k_pp[a][b],
                                           lambda w, a: k_wall[w][a])}


def sector_box(plan) -> tuple[tuple, tuple]:
    """The deck's box (m): the plan's, except that a sector's reaches as far behind its x
    plane as it must for its middle, where 3.8.0 cuts the ranks (it has no balance command),
    to lie at the placed grains' median x, the ranks cut along x alone. A sector's grains lie
    in the box's corner at the axis: its own middle would leave one rank with every grain
    of the fill, and the default grid cuts the tall box across z, where the heap leaves the
    upper rank as it spreads. The room behind the plane holds no grain; a half's median is
    at its axis, by the symmetry across x = 0 that the cut then keeps."""
    lo, hi = plan.box
    if not plan.mirrors:
        return lo, hi
    middle = float(np.median(plan.packing.positions[:, 0]))
    return (min(lo[0], 2 * middle - hi[0]), *lo[1:]), hi


def render_collision(kind: str, contact: Contact, radius: float, density: float,
                     speed: float, dt_fraction: float, shear_modulus: float,
                     poisson: float) -> Deck:
    """Head-on collisions of two equal spheres (pp) or a sphere on the plate (pw) at
    ``speed`` (m/s, relative), one per sub-step phase, side by side; prints each one's
    rebound velocity (m/s) and final surface gap (m)."""
    dt, t_h, gaps = collision_kinematics(kind, contact, radius, density, speed, dt_fraction,
                                         shear_modulus, poisson)
    # Approach, then several contact times: SJKR ends with the overlap, no neck to clear,
    # but its attraction lengthens the contact beyond the Hertz time.
    t_total = max(gaps) / speed + 5 * t_h
    ctx = {"kind": kind, "c": contact, "radius": radius, "density": density, "speed": speed,
           "gaps": gaps, "dt": dt, "steps": math.ceil(t_total / dt),
           "box": collision_box(radius, len(gaps)), "types": TYPES,
           "tables": material_tables(contact, contact)}
    return Deck("collision.in", environment("liggghts").get_template("collision.in.j2")
                .render(ctx), meta={"dt": dt, "contact_time": t_h})


def pulloff_plan(kind: str, contact: Contact, radius: float, density: float,
                 dt: float) -> dict:
    """Start overlap (m), travel (m) and speed (m/s) of a quasi-static SJKR pull-off at
    timestep ``dt`` (s).

    The bodies start PULLOFF_START peak overlaps deep and are pulled until the overlap is
    gone plus one more δ_m; the speed keeps the damping force at the peak below
    PULLOFF_DAMPING_SHARE of the force the mapping predicts, and the pull at least
    PULLOFF_SAMPLES steps long.
    """
    k = contact.cohesion_energy_density
    delta_m = ph.sjkr_peak_overlap(k, contact.r_eff, contact.e_eff)
    m = ph.sphere_mass(radius, density)
    m_eff = ph.effective_mass(m, m if kind == "pp" else None)
    c_n = ph.hertz_damping_coefficient(contact.damping_input, contact.e_eff, contact.r_eff,
                                       delta_m, m_eff)
    f_peak = ph.sjkr_pulloff_force(k, contact.r_eff, contact.e_eff)
    overlap = PULLOFF_START * delta_m
    travel = overlap + delta_m
    speed = travel / (PULLOFF_SAMPLES * dt)
    if c_n > 0:
        speed = min(speed, PULLOFF_DAMPING_SHARE * f_peak / c_n)
    return {"overlap": overlap, "travel": travel, "speed": speed}


def render_pulloff(kind: str, contact: Contact, radius: float, density: float,
                   speed: float, dt: float, overlap: float, travel: float) -> Deck:
    """Two pressed spheres (pp) or a sphere on the plate (pw) pulled apart at ``speed``
    (m/s) from ``overlap`` (m) over ``travel`` (m); prints the contact force."""
    steps = math.ceil(travel / speed / dt)
    ctx = {"kind": kind, "c": contact, "radius": radius, "density": density, "speed": speed,
           "overlap": overlap, "dt": dt, "steps": steps,
           "every": max(1, steps // PULLOFF_SAMPLES), "box": collision_box(radius), "types": TYPES,
           "tables": material_tables(contact, contact)}
    return Deck("pulloff.in", environment("liggghts").get_template("pulloff.in.j2")
                .render(ctx))


class LiggghtsTemplate(EngineTemplate):
    """LIGGGHTS-PUBLIC 3.8.0: STL mesh walls, SJKR cohesion, epsd2 rolling."""

    engine = "liggghts"
    LOG = LOG
    alternative = "lammps"
    SHAPES = frozenset({"plate", "frustum", "bars", "vfunnel", "tube", "gate", "panel",
                        "ubox", "mirror"})
    MOVING_SHAPES = SHAPES - {"mirror"}

    def half_measured(self, profile) -> str:
        return ("B1 at real sizes, 4 seeds against 3 whole cones: slump +0.2 mm, slump flow "
                "−1.0 mm, the curve within 3.6 mm")

    def supports(self, plan, profile) -> None:
        if not profile.capabilities.mesh_walls:
            raise EngineNotFound(f"{profile.describe()} lacks mesh walls (fix "
                                 f"{', '.join(sorted(MESH_WALL_FIXES))}); install "
                                 "LIGGGHTS-PUBLIC 3.8.0 or newer, or run with --engine lammps")
        if plan.periodic:
            # Measured: 3.8.0 stops at its first run with "assertion failed
            # (region_neighbor_list_I.h:165)" once a mesh-walled box repeats along an axis,
            # the meshes inside the box or not.
            raise EngineNotFound(f"{profile.describe()} cannot run mesh walls in a periodic "
                                 f"box (periodic along {plan.periodic}); run this slice with "
                                 "--engine lammps, or the whole apparatus")
        super().supports(plan, profile)

    def contacts(self, model, damping_input=None):
        c = model.case
        return contacts(c.mix, c.glass, c.steel, c.fidelity, model.psd, c.profile,
                        damping_input)

    def code_modules(self) -> tuple:
        """The mesher: the deck ships the STL files it writes."""
        return (meshes,)

    def wall_files(self, plan, model, cache: Path | None = None) -> dict[str, Path]:
        """Every wall's mesh (ASCII STL, m) by name, cut to the plan's sector (a mirror plane
        is a primitive wall, no mesh), each checked by ``meshes.check_stl`` against its
        analytic area and bounding box, cached ones included: a mesh edited or corrupted in
        the cache is refused (InputError) before an engine runs."""
        return meshes.wall_meshes({w.name: cut_to_sector(w.shape, plan.mirrors)
                                   for w in plan.walls if w.shape.kind != "mirror"},
                                  model.case.fidelity.mesh_size,
                                  cache or meshes.default_cache())

    def render(self, plan, model, damping_input, resume=None, mesh_dir: Path | None = None
               ) -> Deck:
        """The deck on LIGGGHTS: the plan's walls as meshes (cached in ``mesh_dir``), SJKR
        cohesion; a pure function of its arguments (the packing is seeded, the meshes
        deterministic)."""
        paths = self.wall_files(plan, model, mesh_dir)
        names = {name: f"{WALL_PREFIX}{name}.stl" for name in paths}
        density = model.case.glass.density
        lo, hi = sector_box(plan)
        present, kinds = plan.packing.class_types()
        types = {"glass": 1, "steel": len(present) + 1}
        if plan.mirrors:
            types["mirror"] = len(present) + 2
        files = {"packing.data": plan.packing.lammps_data(density, lo, hi, max(types.values()),
                                                          grain_types=kinds)}
        files |= {names[n]: paths[n].read_text() for n in names}
        pair = self.contacts(model, damping_input)
        pp, pw = pair["pp"], pair["pw"]
        ctx = deck_context(plan, model, pp, pw, resume)
        ctx["files"]["walls"] = names
        radii = [plan.packing.psd.diameters[k] / 2 for k in present]
        tables = material_tables(pp, pw, *class_cohesion(model.case.mix, radii, pp, pw),
                                 pm=pair["pm"] if plan.mirrors else None)
        ctx |= {"types": types, "tables": tables, "dump_format": DUMP_FORMAT,
                "pm": pair["pm"], "ranks_along_x": bool(plan.mirrors)}
        text = self.environment().get_template(f"{plan.script}.in.j2").render(ctx)
        return Deck(f"{plan.script}.in", text, files, deck_meta(plan, model, density))

    render_collision = staticmethod(render_collision)
    render_pulloff = staticmethod(render_pulloff)
    pulloff_plan = staticmethod(pulloff_plan)

    def command(self, profile, deck, log=None):
        """Into a pipe, 3.8.0's screen output is block-buffered, and an "ERROR on proc 0"
        aborts through MPI before the buffer is written: the message that names the problem
        would be lost. coreutils' stdbuf makes the output line-buffered where it is
        installed."""
        cmd = [profile.executable, "-in", deck, "-log", log or LOG, "-nocite"]
        stdbuf = shutil.which("stdbuf")
        return [stdbuf, "-oL", "-eL", *cmd] if stdbuf else cmd


TEMPLATE = LiggghtsTemplate()
