"""The LAMMPS template: how LAMMPS expresses a plan and the two-body tests, and how its output
is read. Which build is present, and its quirks, come from the profile. Walls are analytic
regions (``templates/lammps/_lib.j2``); the scene's stage script calls that vocabulary."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .. import physics as ph
from ..errors import EngineNotFound
from ..fidelity import Fidelity
from ..mixes import Material, Mix, SizeDistribution
from .base import EngineTemplate, collision_box, collision_kinematics, deck_context
from .deck import Deck, deck_meta, environment
from .profiles import EngineProfile, embedded_python_problem

#: the engine's log file in a run directory
LOG = "log.lammps"
#: number format of the dumped columns: 7 significant digits resolve a micrometre on a
#: metre-sized plate
DUMP_FORMAT = "%.7g"
#: the busiest rank's grains over the mean above which a sector run's cut moves; the whole
#: cone, cut at its axis, runs with its ranks' Pair times 1.5–1.7 % apart
BALANCE_THRESHOLD = 1.05
#: the build (its profile key's start) a half of the cone was measured on against the whole
HALF_MEASURED_ON = "lammps-20210929"
#: cut adjustments per rebalance: each bisects the cut's range, so ten place it within
#: 1/1024 of the box, finer than a grain at every scale
BALANCE_ITERATIONS = 10


@dataclass(frozen=True)
class Contact:
    """Engine inputs of one contact pair (pp: particle–particle, pw: particle–wall, pm:
    particle–mirror plane), SI."""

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
    out["pm"] = mirror_contact(out["pp"], mix, cap.wall_modulus, cap.wall_cohesion)
    return out


def mirror_contact(pp: Contact, mix: Mix, wall_modulus: str, law: str) -> Contact:
    """The contact of a grain with a mirror plane (pm): its grain–grain contact ``pp`` with
    its own image, as a wall fix expresses it (``dem_orch.physics``, mirror planes). The
    damping input is the pair's: every damping model's force on the grain comes out the same
    at twice the overlap rate and half the mass. No sliding friction: the image's surface
    slides with the grain's. The cohesion law is the walls' (``law``), at the pair's
    pull-off force."""
    e_eff = ph.mirror_modulus(pp.e_eff)
    mu_roll, k_roll, gamma_roll = ph.mirror_rolling_inputs(pp.mu_roll, pp.k_roll,
                                                           pp.gamma_roll)
    return replace(pp, cohesion=law, E=ph.wall_modulus_input(e_eff, pp.nu, wall_modulus),
                   gamma=ph.mirror_surface_energy(ph.engine_surface_energy(mix.gamma, law)),
                   mu_s=0.0, mu_roll=mu_roll, k_roll=k_roll, gamma_roll=gamma_roll,
                   e_eff=e_eff)


@dataclass(frozen=True)
class ClassContacts:
    """The contacts of a deck whose damping depends on the pair's size, one per size class
    held: ``types`` the atom types (1, 2, …), ``pp[a][b]`` between the grains of types a + 1
    and b + 1, ``pw[a]`` and ``pm[a]`` of a grain of type a + 1 on a wall and on a mirror
    plane. Only the damping input differs from the reference contacts."""

    types: tuple[int, ...]
    pp: tuple[tuple[Contact, ...], ...]
    pw: tuple[Contact, ...]
    pm: tuple[Contact, ...]


def class_contacts(pair: dict[str, Contact], radii: list[float], model
                   ) -> ClassContacts | None:
    """Each size class's contacts (``radii``, m, smallest first) from ``model``'s reference
    ones ``pair``, calibrated on two of its volume-mean grains (pp) and one on the plate
    (pw): None where the damping model's rebound does not depend on size (Tsuji's), else
    every pair's damping input scaled so that it rebounds as the calibrated pair does
    (``physics.SIZE_DEPENDENT_DAMPING``). A mirror plane's contact is its class's own pair's."""
    scale = ph.SIZE_DEPENDENT_DAMPING.get(pair["pp"].damping)
    if scale is None:
        return None
    r_ref = model.psd.d_mean_volume / 2
    cap = model.case.profile.capabilities
    # Masses of one density: m ∝ R³, and m* = m_a·m_b/(m_a + m_b) keeps the proportion.
    mass = [r ** 3 for r in radii]
    m_ref = r_ref ** 3

    def at(kind, r_eff, m_eff, r0, m0):
        c = pair[kind]
        return replace(c, damping_input=c.damping_input * scale(r_eff, m_eff, r0, m0))

    pp = tuple(tuple(at("pp", ph.effective_radius(ra, rb), ph.effective_mass(ma, mb),
                        r_ref / 2, m_ref / 2) for rb, mb in zip(radii, mass))
               for ra, ma in zip(radii, mass))
    pw = tuple(at("pw", r, m, r_ref, m_ref) for r, m in zip(radii, mass))
    pm = tuple(mirror_contact(pp[a][a], model.case.mix, cap.wall_modulus, cap.wall_cohesion)
               for a in range(len(radii)))
    return ClassContacts(tuple(range(1, len(radii) + 1)), pp, pw, pm)


def render_collision(kind: str, contact: Contact, radius: float, density: float,
                     speed: float, dt_fraction: float, shear_modulus: float,
                     poisson: float) -> Deck:
    """Head-on collisions of two equal spheres (pp) or a sphere on the plate (pw) at
    ``speed`` (m/s, relative), one per sub-step phase, side by side; prints each one's
    rebound velocity (m/s)."""
    dt, t_h, gaps = collision_kinematics(kind, contact, radius, density, speed, dt_fraction,
                                         shear_modulus, poisson)
    # Approach, several contact times, then enough travel to clear the JKR neck.
    t_total = max(gaps) / speed + 5 * t_h + 0.2 * radius / speed
    ctx = {"kind": kind, "c": contact, "radius": radius, "density": density, "speed": speed,
           "gaps": gaps, "dt": dt, "steps": math.ceil(t_total / dt),
           "box": collision_box(radius, len(gaps))}
    return Deck("collision.in", environment("lammps").get_template("collision.in.j2")
                .render(ctx), meta={"dt": dt, "contact_time": t_h})


def render_pulloff(kind: str, contact: Contact, radius: float, density: float,
                   speed: float, dt: float, overlap: float, travel: float) -> Deck:
    """Two touching spheres (pp) or a sphere on the plate (pw) pulled apart at ``speed``
    (m/s) from ``overlap`` (m) over ``travel`` (m); prints the contact force every step."""
    steps = math.ceil(travel / speed / dt)
    ctx = {"kind": kind, "c": contact, "radius": radius, "density": density, "speed": speed,
           "overlap": overlap, "dt": dt, "steps": steps, "every": max(1, steps // 4000),
           "box": collision_box(radius)}
    return Deck("pulloff.in", environment("lammps").get_template("pulloff.in.j2").render(ctx))


class LammpsTemplate(EngineTemplate):
    """LAMMPS (2021 and 2025 builds): region walls, fix halt, JKR or DMT cohesion."""

    engine = "lammps"
    LOG = LOG
    ROLLING_LAWS = frozenset({"relative", "own-spin"})
    alternative = "liggghts"
    SHAPES = frozenset({"plate", "frustum", "bars", "vfunnel", "tube", "gate", "panel",
                        "ubox", "mirror"})
    # Regions move with `move`; the plate is a wall fix's plane, which stands.
    MOVING_SHAPES = frozenset({"frustum", "bars", "panel"})

    def contacts(self, model, damping_input=None):
        c = model.case
        return contacts(c.mix, c.glass, c.steel, c.fidelity, model.psd, c.profile,
                        damping_input)

    def half_measured(self, profile) -> str:
        # Measured on the Debian build only (docs/speed.md, "A half of the cone on LIGGGHTS
        # and on LAMMPS 2021").
        if not profile.key.startswith(HALF_MEASURED_ON):
            return ""
        return ("B1 at real sizes, 10 seeds against 8 whole cones: slump flow +0.3 mm, the "
                "curve within 1.0 mm; the slump +1.8 mm, 2.3 standard errors")

    def supports_rolling(self, law, profile) -> None:
        if law == "own-spin" and "python/invoke" not in profile.styles.get("fix", ()):
            raise EngineNotFound(f"{profile.describe()} lacks the PYTHON package (fix "
                                 "python/invoke) the own-spin rolling law runs in; install "
                                 "Debian's lammps, or run with --rolling relative")
        super().supports_rolling(law, profile)
        problem = embedded_python_problem(profile.executable) if law == "own-spin" else None
        if problem:
            raise EngineNotFound(f"{profile.describe()}: {problem}, which the own-spin "
                                 "rolling law needs; run from an environment of that Python "
                                 "version with numpy, or with --rolling relative")

    def render(self, plan, model, damping_input, resume=None) -> Deck:
        pair = self.contacts(model, damping_input)
        pp, own_spin = pair["pp"], None
        if model.case.rolling == "own-spin":
            # The grain pairs' rolling is the own-spin torque, not the pair style's spring.
            pp = replace(pp, mu_roll=0.0, k_roll=0.0, gamma_roll=0.0)
            own_spin = {"mu_r": model.case.mix.mu_r_pp, "inertia": ph.SPHERE_INERTIA}
        ctx = deck_context(plan, model, pp, pair["pw"], resume)
        ctx["pm"] = pair["pm"]
        present, kinds = plan.packing.class_types()
        classes = class_contacts({**pair, "pp": pp},
                                 [plan.packing.psd.diameters[k] / 2 for k in present], model)
        ctx["classes"] = classes
        ctx["num"]["balance"] = ({"every": model.check_every,
                                  "threshold": BALANCE_THRESHOLD,
                                  "iterations": BALANCE_ITERATIONS} if plan.mirrors else None)
        ctx["own_spin"] = own_spin
        ctx["num"]["pair_cutoff"] = ph.pair_cutoff(model.psd.d_max, pair["pp"].gamma,
                                                  pair["pp"].e_eff)
        ctx["dump_format"] = DUMP_FORMAT
        lo, hi = plan.box
        density = model.case.glass.density
        types, grain_types = (len(classes.types), kinds) if classes else (1, None)
        files = {"packing.data": plan.packing.lammps_data(density, lo, hi, types, grain_types)}
        text = self.environment().get_template(f"{plan.script}.in.j2").render(ctx)
        return Deck(f"{plan.script}.in", text, files, deck_meta(plan, model, density))

    render_collision = staticmethod(render_collision)
    render_pulloff = staticmethod(render_pulloff)

    def pulloff_plan(self, kind, contact, radius, density, dt):
        """JKR: pressed together by 0.1 % of R and pulled through the pull-off distance δ_c
        twice over, so the force minimum of the JKR curve is always crossed."""
        r_eff = ph.effective_radius(radius, radius if kind == "pp" else None)
        overlap = 1e-3 * radius
        travel = overlap + 2 * ph.jkr_pulloff_distance(contact.gamma, r_eff, contact.e_eff)
        return {"overlap": overlap, "travel": travel, "speed": 1e-4}

    def command(self, profile, deck, log=None):
        return [profile.executable, "-in", deck, "-log", log or LOG, "-nocite"]


TEMPLATE = LammpsTemplate()
engine_error = TEMPLATE.engine_error
thermo_rows = TEMPLATE.thermo_rows
thermo_row = TEMPLATE.thermo_row
