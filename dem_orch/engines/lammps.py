"""The LAMMPS template: how LAMMPS expresses the slump scene and two-body tests, and how its
output is read. Which build is present, and its quirks, come from the profile."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from .. import physics as ph
from ..fidelity import Fidelity
from ..mixes import Material, Mix, SizeDistribution
from ..packing import place
from ..scenes import SlumpScene
from .deck import Deck, environment, slump_meta
from .profiles import EngineProfile

#: per-atom columns the slump metrics read; nothing else is dumped.
DUMP_COLUMNS = ("x", "y", "z", "radius", "vz")
#: restart files are <prefix><stage>.<step>.restart in the run directory
RESTART_PREFIX = "restart-"
#: the step the lift started on, written by the engine when it starts the lift
LIFT_STEP_FILE = "lift_step.txt"
#: the engine's log file in a run directory
LOG = "log.lammps"


@dataclass(frozen=True)
class Contact:
    """Engine inputs of one contact pair (pp: particle–particle, pw: particle–wall), SI."""

    cohesion: str       # "jkr" or "dmt"
    E: float            # Young's modulus to type, Pa
    nu: float
    gamma: float        # surface energy in the engine's convention, J/m²
    damping: str
    damping_input: float
    kt: float           # Mindlin k_t = 8G*, Pa
    x_gamma_t: float
    mu_s: float
    mu_roll: float
    k_roll: float       # N/m
    gamma_roll: float   # N·s/m
    e_eff: float        # the pair modulus this contact must have, Pa (for checks and tests)
    restitution: float  # the measured e this contact must reproduce


def contacts(mix: Mix, glass: Material, steel: Material, fidelity: Fidelity,
             psd: SizeDistribution, profile: EngineProfile,
             damping_input: dict[str, float] | None = None) -> dict[str, Contact]:
    """Particle–particle and particle–wall contacts for a mix at a fidelity on a build.

    The particles take the fidelity's model shear modulus; steel keeps its real one (a plate
    and cone far stiffer than the grains, as in the experiment). ``damping_input`` maps
    "pp"/"pw" to the engine's damping input found by calibration; None gives a placeholder
    of e itself, used only to build calibration decks.
    """
    cap = profile.capabilities
    e_p = ph.youngs_modulus(fidelity.shear_modulus, glass.poisson)
    e_s = ph.youngs_modulus(steel.shear_modulus, steel.poisson)
    r_ref = psd.d_mean_volume / 2
    m_ref = ph.sphere_mass(r_ref, glass.density)
    damping_input = damping_input or {"pp": mix.e_pp, "pw": mix.e_pw}
    out = {}
    for kind, other, e_mix, mu_s, mu_r, law in (
            ("pp", None, mix.e_pp, mix.mu_s_pp, mix.mu_r_pp, "jkr"),
            ("pw", steel, mix.e_pw, mix.mu_s_pw, mix.mu_r_pw, cap.wall_cohesion)):
        e_o, nu_o = (None, None) if other is None else (e_s, other.poisson)
        e_eff = ph.effective_modulus(e_p, glass.poisson, e_o, nu_o)
        g_eff = ph.effective_shear_modulus(e_p, glass.poisson, e_o, nu_o)
        r_eff = ph.effective_radius(r_ref, None if other else r_ref)
        m_eff = ph.effective_mass(m_ref, None if other else m_ref)
        e_in = e_p if other is None else ph.wall_modulus_input(e_eff, glass.poisson,
                                                               cap.wall_modulus)
        mu_roll = ph.rolling_friction_input(mu_r, r_ref, r_eff)
        k_roll = ph.rolling_stiffness_input(mu_roll, e_eff, r_eff) if mu_roll > 0 else 0.0
        out[kind] = Contact(
            cohesion=law, E=e_in, nu=glass.poisson,
            gamma=ph.engine_surface_energy(mix.gamma, law), damping=cap.damping,
            damping_input=damping_input[kind], kt=ph.mindlin_stiffness_input(g_eff),
            x_gamma_t=ph.tangential_damping_ratio(e_eff, g_eff), mu_s=mu_s, mu_roll=mu_roll,
            k_roll=k_roll,
            gamma_roll=ph.rolling_damping_input(k_roll, m_eff, e_mix) if k_roll else 0.0,
            e_eff=e_eff, restitution=e_mix)
    return out


@dataclass(frozen=True)
class Resume:
    """Where a killed slump run picks up: a restart file written at ``step`` of ``stage``
    ("fill" or "lift"); ``lift_step`` is the step the lift started on (lift stage only)."""

    file: str
    stage: str
    step: int
    lift_step: int | None = None


def slump_numerics(scene: SlumpScene, fidelity: Fidelity, glass: Material,
                   psd: SizeDistribution) -> dict:
    """Timestep, skin and step counts of a slump deck."""
    dt = ph.timestep(fidelity.dt_fraction, psd.d_min / 2, glass.density,
                     fidelity.shear_modulus, glass.poisson)
    return {"dt": dt, "skin": ph.neighbor_skin(psd.d_min), "g": ph.G_EARTH,
            "dump_every": max(1, round(fidelity.dump_interval / dt)),
            "check_every": max(1, round(scene.rest_check_interval / dt)),
            "thermo_every": max(1, round(scene.rest_check_interval / dt)),
            "restart_every": max(1, round(scene.checkpoint_interval / dt)),
            "rayleigh_time": dt / fidelity.dt_fraction}


def log_name(resume: Resume | None = None) -> str:
    """The log file of a run, or of its resumption from ``resume``."""
    return LOG if resume is None else f"log.resume-{resume.step}.lammps"


def slump_walls(scene: SlumpScene, fidelity: Fidelity, psd: SizeDistribution) -> dict:
    """Wall files the slump deck reads: none, LAMMPS' walls are analytic regions."""
    return {}


def render_slump(mix: Mix, scene: SlumpScene, fidelity: Fidelity, profile: EngineProfile,
                 glass: Material, steel: Material, psd: SizeDistribution, seed: int,
                 damping_input: dict[str, float], resume: Resume | None = None) -> Deck:
    """The slump deck: a pure function of its arguments (the packing is seeded). With
    ``resume`` the deck continues a killed run from its restart file instead."""
    psd = psd.scaled(fidelity.size_scale)
    column, solid = scene.filling_column(psd)
    packing = place(column, psd, solid, seed)
    num = slump_numerics(scene, fidelity, glass, psd)
    dt = num["dt"]
    half = scene.plate_size / 2
    z_hi = max(column.z_top, scene.cone_height + scene.lift_height) + psd.d_max
    files = {"packing.data": packing.lammps_data(glass.density, (-half, -half, -psd.d_max),
                                                 (half, half, z_hi)),
             }
    fill_steps = math.ceil(scene.fill_max_time / dt)
    settle_steps = math.ceil(scene.settle_after_strike / dt)
    flow_steps = math.ceil(scene.rest_max_time / dt)
    lifting = resume is not None and resume.stage == "lift"
    lift_step = resume.lift_step if lifting else fill_steps + settle_steps
    stages = {"fill_steps": fill_steps, "settle_steps": settle_steps, "flow_steps": flow_steps,
              "lift_step": lift_step, "appending": lifting,
              "flow_run": f"{lift_step + flow_steps} upto" if lifting else str(flow_steps),
              "funnel_top": column.sections[1][1], "collar_top": column.z_top}
    pair = contacts(mix, glass, steel, fidelity, psd, profile, damping_input)
    num["pair_cutoff"] = ph.pair_cutoff(psd.d_max, pair["pp"].gamma, pair["pp"].e_eff)
    ctx = {"mix": mix, "scene": scene, "fidelity": fidelity, "profile": profile,
           "pp": pair["pp"], "pw": pair["pw"],
           "numerics": num, "stages": stages, "dump_columns": DUMP_COLUMNS,
           "resume": resume,
           "files": {"packing": "packing.data", "frames": "frames.dump",
                     "final": "final.dump", "lift_step": LIFT_STEP_FILE,
                     "restart_prefix": RESTART_PREFIX}}
    text = environment("lammps").get_template("slump.in.j2").render(ctx)
    meta = slump_meta(packing, psd, glass.density, dt, num["rayleigh_time"],
                      (fill_steps, settle_steps, flow_steps))
    return Deck("slump.in", text, files, meta)


#: surface gap (fraction of R) the bodies start apart: touching within a few steps
COLLISION_GAP = 0.05


def collision_kinematics(kind: str, contact, radius: float, density: float,
                         speed: float, dt_fraction: float, shear_modulus: float,
                         poisson: float) -> tuple[float, float, float]:
    """Timestep (s), undamped Hertz contact time (s) and starting gap (m) of a two-body
    collision deck, the same for every engine (``contact``: any engine's, for its e_eff)."""
    dt = ph.timestep(dt_fraction, radius, density, shear_modulus, poisson)
    r_eff = ph.effective_radius(radius, radius if kind == "pp" else None)
    m = ph.sphere_mass(radius, density)
    m_eff = ph.effective_mass(m, m if kind == "pp" else None)
    t_h = ph.hertz_contact_time(m_eff, r_eff, contact.e_eff, speed)
    return dt, t_h, COLLISION_GAP * radius


def render_collision(kind: str, contact: Contact, radius: float, density: float,
                     speed: float, dt_fraction: float, shear_modulus: float,
                     poisson: float) -> Deck:
    """Head-on collision of two equal spheres (pp) or a sphere on the plate (pw) at
    ``speed`` (m/s, relative); prints the rebound velocity."""
    dt, t_h, gap = collision_kinematics(kind, contact, radius, density, speed, dt_fraction,
                                        shear_modulus, poisson)
    # Approach, several contact times, then enough travel to clear the JKR neck.
    t_total = gap / speed + 5 * t_h + 0.2 * radius / speed
    ctx = {"kind": kind, "c": contact, "radius": radius, "density": density, "speed": speed,
           "gap": gap, "dt": dt, "steps": math.ceil(t_total / dt),
           "box": {"lo": -4 * radius, "hi": 4 * radius}}
    return Deck("collision.in", environment("lammps").get_template("collision.in.j2")
                .render(ctx), meta={"dt": dt, "contact_time": t_h})


def render_pulloff(kind: str, contact: Contact, radius: float, density: float,
                   speed: float, dt: float, overlap: float, travel: float) -> Deck:
    """Two touching spheres (pp) or a sphere on the plate (pw) pulled apart at ``speed``
    (m/s) from ``overlap`` (m) over ``travel`` (m); prints the contact force every step."""
    steps = math.ceil(travel / speed / dt)
    ctx = {"kind": kind, "c": contact, "radius": radius, "density": density, "speed": speed,
           "overlap": overlap, "dt": dt, "steps": steps, "every": max(1, steps // 4000),
           "box": {"lo": -4 * radius, "hi": 4 * radius}}
    return Deck("pulloff.in", environment("lammps").get_template("pulloff.in.j2").render(ctx))


_ERROR = re.compile(r"^(ERROR.*)$", re.M)


def engine_error(text: str) -> str | None:
    """The engine's own first ERROR line in its output, if any."""
    m = _ERROR.search(text)
    return m.group(1).strip() if m else None


def thermo_rows(text: str, ncols: int) -> list[list[float]]:
    """Numeric thermo rows with ``ncols`` columns from an engine's output."""
    rows = []
    for line in text.splitlines():
        parts = line.split()
        if len(parts) != ncols:
            continue
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            continue
    return rows


def command(profile: EngineProfile, deck: str, log: str = "log.lammps") -> list[str]:
    """The command line that runs ``deck`` in the current directory."""
    return [profile.executable, "-in", deck, "-log", log, "-nocite"]


def progress_rows(text: str) -> int:
    """How many thermo rows of a slump run ``text`` holds (0: it failed while setting up)."""
    return sum(progress_time(line) is not None for line in text.splitlines())


_STAGE = re.compile(r"^DEMORCH_STAGE (\w+)")


def thermo_row(line: str) -> tuple[int, float, float, float, float] | None:
    """A slump thermo row (step, simulated time s, atoms, kinetic energy J, rms speed m/s),
    or None for any other line of the engine's output."""
    parts = line.split()
    if len(parts) == 5 and parts[0].isdigit():
        try:
            return (int(parts[0]), *(float(p) for p in parts[1:]))
        except ValueError:
            return None
    return None


def progress_time(line: str) -> float | None:
    """Simulated time (s) from a slump thermo row."""
    row = thermo_row(line)
    return None if row is None else row[1]
