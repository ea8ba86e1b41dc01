"""LIGGGHTS without the engine: its -h listing and what the build can run, the SJKR and
rolling mappings, the two-body decks."""

import math
import re
from datetime import date
from functools import lru_cache

import pytest
from scipy.optimize import minimize_scalar

from dem_orch import physics as ph
from dem_orch.case import Case
from dem_orch.engines import liggghts, template
from dem_orch.engines.base import EngineTemplate
from dem_orch.engines.profiles import (CAPABILITIES, EngineProfile, _parse_liggghts_help,
                                       _with_styles, capabilities_for)
from dem_orch.errors import EngineNotFound
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.paths import TEMPLATES
from dem_orch.scenes import load_scene

# The layout of `liggghts -h` (3.8.0), cut down to the sections the profile reads.
HELP = ("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd, "
        "git commit unknown)\n") + """

Command line options:

-echo none/screen/log/both  : echoing of input script (-e)

Style options compiled with this executable

* Pair styles:

gran                            bubble                          hybrid

* Normal models for pair gran:

hertz                           hooke

* Tangential models for pair gran:

history                         no_history

* Cohesion models for pair gran:

easo/capillary/viscous          sjkr                            sjkr2

* Rolling models for pair gran:

cdt                             epsd                            epsd2

* Fix styles

mesh/surface                    move                            move/mesh
nve/sphere                      property/global                 wall/gran

* Compute styles:

ke
"""


def test_help_gives_version_and_model_lists():
    version, number, styles = _parse_liggghts_help(HELP)
    assert version == "LIGGGHTS-PUBLIC 3.8.0"
    assert number == (3, 8, 0)
    assert styles["cohesion"] == {"easo/capillary/viscous", "sjkr", "sjkr2"}
    assert styles["rolling"] == {"cdt", "epsd", "epsd2"}
    assert {"wall/gran", "move/mesh", "property/global"} <= styles["fix"]
    assert styles["pair"] == {"gran", "bubble", "hybrid"}


def test_capabilities_record_what_the_build_lists():
    _, number, styles = _parse_liggghts_help(HELP)
    cap = _with_styles(capabilities_for("liggghts", number), styles)
    assert "sjkr" in cap.cohesion and "epsd2" in cap.rolling and cap.mesh_walls
    styles["fix"].discard("move/mesh")
    assert not _with_styles(capabilities_for("liggghts", number), styles).mesh_walls


def test_version_is_parsed_not_assumed():
    _, number, _ = _parse_liggghts_help(HELP.replace("3.8.0", "3.8.1"))
    assert number == (3, 8, 1)
    with pytest.raises(EngineNotFound, match="older than"):
        capabilities_for("liggghts", (3, 7, 0))
    with pytest.raises(EngineNotFound, match="LIGGGHTS version"):
        _parse_liggghts_help("LAMMPS (29 Sep 2021)")


def _profile(version="LIGGGHTS-PUBLIC 3.8.0"):
    cap = CAPABILITIES["liggghts"][-1][1]
    return EngineProfile("liggghts", "/usr/bin/liggghts", version, None, {}, cap)


def test_profile_key_uses_the_version_number_when_no_date_is_printed():
    assert _profile().key == "liggghts-3.8.0"
    assert _profile().as_dict()["released"] is None


def _help_profile(help_text=HELP):
    """The profile a probe of a build printing ``help_text`` makes."""
    version, number, styles = _parse_liggghts_help(help_text)
    cap = _with_styles(capabilities_for("liggghts", number), styles)
    return EngineProfile("liggghts", "/usr/bin/liggghts", version, None, styles, cap)


@lru_cache(maxsize=None)
def _wall_plan(scene="jring_small"):
    m = load_materials()
    case = Case(mix=load_mix("B1"), scene=load_scene(scene), fidelity=load_preset("test"),
                profile=_profile(), glass=m["glass"], steel=m["steel"], psd=load_psd())
    return case.scene.plan(case.resolve())


@pytest.mark.parametrize("scene", ["slump_small", "jring_small"])
def test_a_build_listing_mesh_walls_runs_every_wall_of_the_scenes(scene):
    tpl = template("liggghts")
    assert isinstance(tpl, EngineTemplate) and tpl.engine == "liggghts"
    plan = _wall_plan(scene)
    assert {w.shape.kind for w in plan.walls} <= tpl.SHAPES
    assert {w.shape.kind for w in plan.walls if w.motion} <= tpl.MOVING_SHAPES
    tpl.supports(plan, _help_profile())


@pytest.mark.parametrize("fix", sorted(liggghts.MESH_WALL_FIXES))
def test_a_build_without_a_mesh_wall_fix_is_refused_naming_lammps(fix):
    # The fix names are in the build's listing; drop one from it.
    text = HELP.replace(f" {fix} ", " ").replace(f" {fix}\n", "\n").replace(f"\n{fix} ", "\n")
    prof = _help_profile(text)
    assert fix not in prof.styles["fix"] and not prof.capabilities.mesh_walls
    with pytest.raises(EngineNotFound, match=r"lacks mesh walls.*--engine lammps"):
        template("liggghts").supports(_wall_plan(), prof)


def test_calibration_decks_are_keyed_by_their_own_templates_only():
    paths = template("liggghts").calibration_templates()
    assert paths == sorted(TEMPLATES / "liggghts" / n
                           for n in ("_contact.j2", "collision.in.j2", "pulloff.in.j2"))
    assert all(p.is_file() for p in paths)
    assert not any(p.name in ("_lib.j2", "slump.in.j2", "jring.in.j2") for p in paths)


# --- SJKR cohesion --------------------------------------------------------------------

def _lens_area(r1, r2, overlap):
    """Area of the circle where two spheres' surfaces cross (r2 None: a plane)."""
    if r2 is None:
        return math.pi * (2 * r1 * overlap - overlap ** 2)
    d = r1 + r2 - overlap
    x = (d ** 2 + r1 ** 2 - r2 ** 2) / (2 * d)
    return math.pi * (r1 ** 2 - x ** 2)


@pytest.mark.parametrize("kind", ["pp", "pw"])
def test_sjkr_energy_density_gives_the_study_pulloff_force(kind):
    # B1 at the default fidelity: volume-mean grain ×2, model E of G = 1e7 Pa.
    r = 7.823e-3
    e = ph.youngs_modulus(1e7, 0.25)
    e_eff = ph.effective_modulus(e, 0.25, *((None, None) if kind == "pp" else (1.9e11, 0.305)))
    r_eff = ph.effective_radius(r, r if kind == "pp" else None)
    k = ph.sjkr_cohesion_energy_density(0.370, r_eff, e_eff)
    target = ph.pulloff_force(0.370, r_eff, "study")
    assert ph.sjkr_pulloff_force(k, r_eff, e_eff) == pytest.approx(target, rel=1e-12)

    # The engine's own force law, with the exact overlap circle, opened quasi-statically.
    def net_attraction(delta):
        area = _lens_area(r, r if kind == "pp" else None, delta)
        return k * area - 4 / 3 * e_eff * math.sqrt(r_eff) * delta ** 1.5

    d_m = ph.sjkr_peak_overlap(k, r_eff, e_eff)
    best = minimize_scalar(lambda d: -net_attraction(d), bounds=(0, 10 * d_m),
                           method="bounded", options={"xatol": 1e-12})
    assert -best.fun == pytest.approx(target, rel=1e-3)
    assert best.x == pytest.approx(d_m, rel=1e-2)


def test_sjkr_energy_density_scales_with_modulus_and_size():
    k = ph.sjkr_cohesion_energy_density(0.37, 4e-3, 1.3e7)
    assert ph.sjkr_cohesion_energy_density(0.37, 4e-3, 8 * 1.3e7) == pytest.approx(4 * k)
    # Same γ, twice R*: the force doubles, k³R*² must too, so k falls by 2^(1/3).
    assert ph.sjkr_cohesion_energy_density(0.37, 8e-3, 1.3e7) == pytest.approx(k / 2 ** (1 / 3))


def test_sjkr_contact_area_is_the_overlap_circle_to_first_order():
    r = 7.8e-3
    for r_eff, exact in ((r / 2, _lens_area(r, r, 5e-6)), (r, _lens_area(r, None, 5e-6))):
        assert ph.sjkr_contact_area(r_eff, 5e-6) == pytest.approx(exact, rel=1e-3)


def test_epsd2_rolling_cap_is_the_study_torque():
    # epsd2 caps the torque at μ_roll·|F_n|·R*; the study's is μ_r·F_n·R_i.
    r = 7.8e-3
    for r_eff in (ph.effective_radius(r, r), ph.effective_radius(r)):
        assert r_eff * ph.epsd2_rolling_friction_input(0.086, r, r_eff) == pytest.approx(
            0.086 * r)


def test_hertz_damping_coefficient_vanishes_without_damping():
    assert ph.hertz_damping_coefficient(1.0, 1.3e7, 4e-3, 5e-6, 2.5e-3) == pytest.approx(0.0)
    c = ph.hertz_damping_coefficient(0.25, 1.3e7, 4e-3, 5e-6, 2.5e-3)
    s_n = 2 * 1.3e7 * math.sqrt(4e-3 * 5e-6)
    assert c == pytest.approx(2 * math.sqrt(5 / 6) * 0.4037 * math.sqrt(s_n * 2.5e-3), rel=1e-3)


# --- decks ----------------------------------------------------------------------------

@pytest.fixture
def b1():
    m = load_materials()
    case = Case(mix=load_mix("B1"), scene=load_scene("slump"), fidelity=load_preset("default"),
                profile=_profile(), glass=m["glass"], steel=m["steel"], psd=load_psd())
    model = case.resolve()
    c = case.template.contacts(model)
    assert c == liggghts.contacts(case.mix, case.glass, case.steel, case.fidelity, model.psd,
                                  case.profile)
    return c, model.psd.d_mean_volume / 2, m["glass"], case.fidelity


def test_contacts_map_every_measured_parameter(b1):
    c, r, glass, fid = b1
    mix = load_mix("B1")
    assert c["pp"].mu_roll == pytest.approx(2 * mix.mu_r_pp)
    assert c["pw"].mu_roll == pytest.approx(mix.mu_r_pw)
    assert c["pp"].E == pytest.approx(ph.youngs_modulus(fid.shear_modulus, glass.poisson))
    assert c["pw"].E_other > c["pw"].E
    assert c["pp"].hard_particles  # the steel's E is above LIGGGHTS' 1e9 Pa limit
    for kind in ("pp", "pw"):
        k = c[kind].cohesion_energy_density
        assert ph.sjkr_pulloff_force(k, c[kind].r_eff, c[kind].e_eff) == pytest.approx(
            c[kind].pulloff_force)


def _table(text, name):
    m = re.search(rf"property/global {name} \w+ (.*)$", text, re.M)
    return m.group(1).split()


def test_collision_decks_carry_the_contact(b1):
    c, r, glass, fid = b1
    for kind in ("pp", "pw"):
        deck = template("liggghts").render_collision(kind, c[kind], r, glass.density, 0.5,
                                                     fid.dt_fraction, fid.shear_modulus,
                                                     glass.poisson)
        text = deck.text
        assert "model hertz tangential history cohesion sjkr rolling_friction epsd2" in text
        assert "hard_particles  yes" in text
        k = _table(text, "cohesionEnergyDensity")
        assert k[0] == "2" and float(k[1]) == pytest.approx(c[kind].cohesion_energy_density)
        assert float(_table(text, "coefficientRestitution")[1]) == c[kind].damping_input
        assert ("primitive type 2 zplane" in text) == (kind == "pw")
        assert "{{" not in text and "}}" not in text


def test_pulloff_plan_is_quasi_static(b1):
    c, r, glass, fid = b1
    t_r = ph.rayleigh_time(r, glass.density, fid.shear_modulus, glass.poisson)
    plan = template("liggghts").pulloff_plan("pp", c["pp"], r, glass.density, 0.05 * t_r)
    d_m = ph.sjkr_peak_overlap(c["pp"].cohesion_energy_density, c["pp"].r_eff, c["pp"].e_eff)
    assert plan["overlap"] > d_m and plan["travel"] > plan["overlap"]
    m_eff = ph.sphere_mass(r, glass.density) / 2
    drag = ph.hertz_damping_coefficient(c["pp"].damping_input, c["pp"].e_eff, c["pp"].r_eff,
                                        d_m, m_eff) * plan["speed"]
    assert drag <= 1.001e-3 * c["pp"].pulloff_force


def test_profile_release_is_optional_for_lammps_too():
    # The LAMMPS key is unchanged by the LIGGGHTS branch.
    cap = CAPABILITIES["lammps"][0][1]
    p = EngineProfile("lammps", "lmp", "29 Sep 2021 update 2", date(2021, 9, 29), {}, cap)
    assert p.key == "lammps-20210929u2"
