"""The LIGGGHTS template: how LIGGGHTS expresses the slump scene and the two-body tests, and
how its output is read. Which build is present comes from the profile.

The slump deck (``render_slump``) mirrors the LAMMPS one: the same packing (read with
``read_data``; ``atom_style granular`` takes the sphere layout), stages, rest criterion,
markers, thermo columns, dumps and restart files, so the run code, the dump reader and the
metrics are shared. What differs: the walls are STL meshes (``fix mesh/surface`` in one
``fix wall/gran``), the cone is lifted by ``fix move/mesh``, and each stage ends by a loop of
short runs, 3.8.0 having no ``fix halt``.

Contact model: ``pair_style gran model hertz tangential history cohesion sjkr
rolling_friction epsd2``, atom type 1 the glass grains, type 2 the steel walls, with per-type
material tables (``fix property/global``). How each measured parameter reaches it:

- γ → ``cohesionEnergyDensity`` k so that the pull-off force is the study's 1.5·π·γ·R*
  (``physics.sjkr_cohesion_energy_density``), per type pair at the representative grain.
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
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path

from .. import meshes
from .. import physics as ph
from ..errors import EngineNotFound
from ..fidelity import Fidelity
from ..mixes import Material, Mix, SizeDistribution
from ..packing import place
from ..scenes import SlumpScene
from .deck import Deck, environment, slump_meta
# The same thermo, dump layout, markers and restart names as LAMMPS: one reader and one run
# logic serve both engines.
from .lammps import (DUMP_COLUMNS, LIFT_STEP_FILE, RESTART_PREFIX, Resume,
                     collision_kinematics, engine_error, progress_rows, progress_time,
                     slump_numerics, thermo_row, thermo_rows)
from .profiles import MESH_WALL_FIXES, EngineProfile

__all__ = ["Contact", "contacts", "render_collision", "render_pulloff", "pulloff_plan",
           "render_slump", "slump_walls", "log_name", "Resume",
           "DUMP_COLUMNS", "LIFT_STEP_FILE", "RESTART_PREFIX", "command", "engine_error",
           "progress_rows", "progress_time", "thermo_row", "thermo_rows"]

COHESION = "sjkr"
ROLLING = "epsd2"
#: atom types of the decks: the grains and the walls (the walls' material, not atoms)
TYPES = {"glass": 1, "steel": 2}

#: the engine's log file in a run directory (LIGGGHTS' own default name)
LOG = "log.liggghts"
#: walls that stay for the whole run, and the filling walls removed at the strike-off. The
#: cone is the one "move/mesh" lifts; the slump deck names its fix "cone".
FIXED_WALLS = ("plate", "cone")
FILLING_WALLS = ("funnel", "collar")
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
            hard_particles=hard, soft_particles=soft, e_eff=e_eff, r_eff=r_eff,
            restitution=e_mix, pulloff_force=ph.pulloff_force(mix.gamma, r_eff, "study"))
    return out


def _box(radius: float) -> dict:
    # Four radii each way hold two touching spheres and their approach gap.
    return {"lo": -4 * radius, "hi": 4 * radius}


def render_collision(kind: str, contact: Contact, radius: float, density: float,
                     speed: float, dt_fraction: float, shear_modulus: float,
                     poisson: float) -> Deck:
    """Head-on collision of two equal spheres (pp) or a sphere on the plate (pw) at
    ``speed`` (m/s, relative); prints the rebound velocity and the final surface gap (m)."""
    dt, t_h, gap = collision_kinematics(kind, contact, radius, density, speed, dt_fraction,
                                        shear_modulus, poisson)
    # Approach, then several contact times: SJKR ends with the overlap, no neck to clear,
    # but its attraction lengthens the contact beyond the Hertz time.
    t_total = gap / speed + 5 * t_h
    ctx = {"kind": kind, "c": contact, "radius": radius, "density": density, "speed": speed,
           "gap": gap, "dt": dt, "steps": math.ceil(t_total / dt), "box": _box(radius),
           "types": TYPES}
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
           "every": max(1, steps // PULLOFF_SAMPLES), "box": _box(radius), "types": TYPES}
    return Deck("pulloff.in", environment("liggghts").get_template("pulloff.in.j2")
                .render(ctx))


# --- running ---------------------------------------------------------------------------

def command(profile: EngineProfile, deck: str, log: str = LOG) -> list[str]:
    """The command line that runs ``deck`` in the current directory.

    Into a pipe, 3.8.0's screen output is block-buffered, and an "ERROR on proc 0" aborts
    through MPI before the buffer is written: the message that names the problem would be
    lost. coreutils' stdbuf makes the output line-buffered where it is installed."""
    cmd = [profile.executable, "-in", deck, "-log", log, "-nocite"]
    stdbuf = shutil.which("stdbuf")
    return [stdbuf, "-oL", "-eL", *cmd] if stdbuf else cmd


# --- the slump scene -------------------------------------------------------------------

def log_name(resume: Resume | None = None) -> str:
    """The log file of a run, or of its resumption from ``resume``."""
    return LOG if resume is None else f"log.resume-{resume.step}.liggghts"


def slump_walls(scene: SlumpScene, fidelity: Fidelity, psd: SizeDistribution,
                cache: Path | None = None) -> dict[str, Path]:
    """The slump scene's wall meshes (ASCII STL, m) by name, each checked by
    ``meshes.check_stl`` against its analytic area and bounding box, cached ones included:
    a mesh edited or corrupted in the cache is refused (InputError) before an engine runs.
    ``psd`` is the study's distribution (unscaled)."""
    return meshes.wall_meshes(scene, psd.scaled(fidelity.size_scale), fidelity.mesh_size,
                              cache or meshes.default_cache())


def slump_box(scene: SlumpScene, column_top: float, d_max: float) -> tuple[tuple, tuple]:
    """Lowest and highest corner (m) of the domain: the plate and the cone lifted by
    lift_height, with one largest grain of room, so no mesh element ever leaves the box
    (LIGGGHTS stops with "mesh elements have been lost") and grains that fall off the plate
    leave it and are counted lost."""
    reach = scene.plate_size / 2 + d_max
    z_hi = max(column_top, scene.cone_height + scene.lift_height) + d_max
    return (-reach, -reach, -d_max), (reach, reach, z_hi)


def render_slump(mix: Mix, scene: SlumpScene, fidelity: Fidelity, profile: EngineProfile,
                 glass: Material, steel: Material, psd: SizeDistribution, seed: int,
                 damping_input: dict[str, float], resume: Resume | None = None,
                 mesh_dir: Path | None = None) -> Deck:
    """The slump deck on LIGGGHTS: the same packing, stages, rest criterion, dumps and
    markers as ``lammps.render_slump``, with STL walls (``slump_walls``, cached in
    ``mesh_dir``) and SJKR cohesion. A pure function of its arguments (the packing is
    seeded, the meshes deterministic). With ``resume`` the deck continues a killed run from
    its restart file (fill or lift stage).
    """
    if not profile.capabilities.mesh_walls:
        raise EngineNotFound(f"{profile.describe()} lacks mesh walls (fix "
                             f"{', '.join(sorted(MESH_WALL_FIXES))}); the slump scene needs "
                             "them; install LIGGGHTS-PUBLIC 3.8.0 or newer")
    wall_paths = slump_walls(scene, fidelity, psd, mesh_dir)
    psd = psd.scaled(fidelity.size_scale)
    column, solid = scene.filling_column(psd)
    packing = place(column, psd, solid, seed)
    num = slump_numerics(scene, fidelity, glass, psd)
    dt = num["dt"]
    lo, hi = slump_box(scene, column.z_top, psd.d_max)
    filling_walls = [n for n in FILLING_WALLS if n in wall_paths]
    wall_files = {name: f"{WALL_PREFIX}{name}.stl" for name in (*FIXED_WALLS, *filling_walls)}
    files = {"packing.data": packing.lammps_data(glass.density, lo, hi, types=len(TYPES))}
    files |= {wall_files[name]: wall_paths[name].read_text() for name in wall_files}
    fill_steps = math.ceil(scene.fill_max_time / dt)
    settle_steps = math.ceil(scene.settle_after_strike / dt)
    flow_steps = math.ceil(scene.rest_max_time / dt)
    lifting = resume is not None and resume.stage == "lift"
    stages = {"fill_steps": fill_steps, "settle_steps": settle_steps, "flow_steps": flow_steps,
              "lift_step": resume.lift_step if lifting else None, "appending": lifting}
    pair = contacts(mix, glass, steel, fidelity, psd, profile, damping_input)
    ctx = {"mix": mix, "scene": scene, "fidelity": fidelity, "profile": profile,
           "pp": pair["pp"], "pw": pair["pw"], "types": TYPES, "numerics": num,
           "stages": stages, "resume": resume, "filling": not lifting,
           "walls": {"fixed": list(FIXED_WALLS), "filling": filling_walls},
           "dump_columns": DUMP_COLUMNS,
           "dump_format": " ".join([DUMP_FORMAT] * len(DUMP_COLUMNS)),
           "files": {"packing": "packing.data", "frames": "frames.dump",
                     "final": "final.dump", "lift_step": LIFT_STEP_FILE,
                     "restart_prefix": RESTART_PREFIX, "walls": wall_files}}
    text = environment("liggghts").get_template("slump.in.j2").render(ctx)
    meta = slump_meta(packing, psd, glass.density, dt, num["rayleigh_time"],
                      (fill_steps, settle_steps, flow_steps))
    return Deck("slump.in", text, files, meta)
