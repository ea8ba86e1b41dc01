"""The LAMMPS deck of a plan is a pure function of its inputs and holds only what the scene
needs: every number comes from the mix, the scene or the fidelity, the walls are the plan's
regions, each stage is marked, capped and checkpointed, and a resumed deck re-creates only
what stands at the stage it resumes in."""

import math
import re
import tomllib
from dataclasses import replace
from datetime import date
from functools import lru_cache

import pytest

from dem_orch import physics as ph
from dem_orch.case import Case
from dem_orch.engines import lammps, template
from dem_orch.engines.base import RUN_END, STAGE_END, STAGE_START, Resume
from dem_orch.engines.deck import _g as g
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.errors import EngineNotFound, InputError
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.paths import CASES
from dem_orch.scenes import load_scene
from dem_orch.scenes.base import Motion

DAMPING = {"pp": 0.134, "pw": 0.126}
FIDELITY = load_preset("test")


def profile(row=0, version="29 Sep 2021 - Update 2", released=date(2021, 9, 29)):
    return EngineProfile("lammps", "/usr/bin/lmp", version, released, {},
                         CAPABILITIES["lammps"][row][1])


NEW_BUILD = dict(row=1, version="22 Jul 2025 - Update 4", released=date(2025, 7, 22))


def case(mix=None, prof=None, seed=1, scene="slump_small"):
    m = load_materials()
    return Case(mix=mix or load_mix("B1"), scene=load_scene(scene), fidelity=FIDELITY,
                profile=prof or profile(), glass=m["glass"], steel=m["steel"], psd=load_psd(),
                seed=seed)


@lru_cache(maxsize=None)
def _plan(scene, seed):
    # A plan depends on the scene, the scaled sizes and the seed, not on mix or build:
    # placing the grains once per scene and seed keeps the module fast.
    c = case(scene=scene, seed=seed)
    return c.scene.plan(c.resolve())


def setup(mix=None, prof=None, seed=1, scene="slump_small"):
    c = case(mix, prof, seed, scene)
    return c, c.resolve(), _plan(scene, seed)


def render(mix=None, prof=None, resume=None, seed=1, scene="slump_small"):
    c, model, plan = setup(mix, prof, seed, scene)
    return c.template.render(plan, model, DAMPING, resume)


def lines_starting(text, word):
    return [line for line in text.splitlines() if line.startswith(word)]


def lift_resume(step=300, lift=120):
    return Resume(f"restart-lift.{step}.restart", "lift", step,
                  {"fill": 0, "strike": lift - 20, "lift": lift})


# --- purity ---------------------------------------------------------------------------

def test_the_template_is_found_by_engine_name():
    assert template("lammps") is lammps.TEMPLATE
    assert case().template is lammps.TEMPLATE


def test_same_inputs_same_deck():
    a, b = render(), render()
    assert a.text == b.text and a.files == b.files and a.meta == b.meta


def test_seed_changes_the_packing_only():
    a, b = render(seed=1), render(seed=2)
    assert a.text == b.text and a.files != b.files


def test_files_hold_the_packing_in_the_plan_box():
    _, _, plan = setup()
    deck = render()
    assert set(deck.files) == {"packing.data"}
    data = deck.files["packing.data"]
    assert f"{len(plan.packing.radii)} atoms" in data and "1 atom types" in data
    lo, hi = plan.box
    for axis, a, b in zip("xyz", lo, hi):
        assert f"{a:.9g} {b:.9g} {axis}lo {axis}hi" in data
    assert "read_data       packing.data" in deck.text


# --- contacts -------------------------------------------------------------------------

def _model_string(c):
    """The contact model the deck must type, field by field from the contact."""
    law = (f"{c.cohesion} {g(c.E)} {g(c.damping_input)} {g(c.nu)} {g(c.gamma)}" if c.gamma > 0
           else f"hertz/material {g(c.E)} {g(c.damping_input)} {g(c.nu)}")
    out = (f"{law} damping {c.damping} tangential mindlin {g(c.kt)} {g(c.x_gamma_t)} "
           f"{g(c.mu_s)}")
    if c.mu_roll > 0:
        out += f" rolling sds {g(c.k_roll)} {g(c.gamma_roll)} {g(c.mu_roll)}"
    return out


@pytest.mark.parametrize("build", [{}, NEW_BUILD], ids=["2021", "2025"])
def test_contact_lines_carry_every_number_of_the_contacts(build):
    c, model, plan = setup(prof=profile(**build))
    pair = lammps.contacts(c.mix, c.glass, c.steel, c.fidelity, model.psd, c.profile, DAMPING)
    assert pair == c.template.contacts(model, DAMPING)
    assert pair["pp"].damping_input == DAMPING["pp"]
    assert pair["pw"].damping_input == DAMPING["pw"]
    text = c.template.render(plan, model, DAMPING).text
    coeffs = lines_starting(text, "pair_coeff")
    walls = [line for line in text.splitlines() if " wall/gran" in line]
    assert coeffs and walls
    # Every number but the damping input (per size class on 2025: the next test) is the
    # reference contact's.
    for line in coeffs:
        types = " ".join(line.split()[1:3])
        assert _without_damping(line) == _without_damping(
            f"pair_coeff {types} {_model_string(pair['pp'])}")
    for line in walls:
        assert _without_damping(f"granular {_model_string(pair['pw'])} ") in \
            _without_damping(line)


def _without_damping(line):
    """A contact line, single-spaced, with its damping input (the second number after the
    cohesion law's name) blanked."""
    words = line.split()
    for k, w in enumerate(words):
        if w in ("jkr", "dmt", "hertz/material"):
            words[k + 2] = "η"
    return " ".join(words)


def test_the_2021_build_gives_every_grain_one_contact():
    """Tsuji's damping gives a Hertz pair one rebound whatever its size: one contact for
    every pair, the walls' fixes on every grain."""
    c, model, plan = setup()
    pair = c.template.contacts(model, DAMPING)
    text = c.template.render(plan, model, DAMPING).text
    assert lines_starting(text, "pair_coeff") == [
        f"pair_coeff      * * {_model_string(pair['pp'])}"]
    walls = [line for line in text.splitlines() if " wall/gran" in line]
    assert all(line.split()[2] == "all" and f"granular {_model_string(pair['pw'])} " in line
               for line in walls)
    assert "group " not in text and "1 atom types" in plan.packing.lammps_data(1, *plan.box)


def _inputs_by_pair(text):
    return {(int(w[1]), int(w[2])): float(w[w.index("jkr") + 2])
            for w in (line.split() for line in lines_starting(text, "pair_coeff"))}


def test_the_2025_build_damps_each_pair_of_size_classes_to_the_measured_rebound():
    """Viscoelastic damping at one input damps a pair of equal grains as R²: every pair of
    the size classes held gets the calibrated input scaled to its own R* and m*
    (``physics.viscoelastic_damping_scale``), and every wall fix one per class."""
    c, model, plan = setup(prof=profile(**NEW_BUILD))
    text = c.template.render(plan, model, DAMPING).text
    present, kinds = plan.packing.class_types()
    radii = [plan.packing.psd.diameters[k] / 2 for k in present]
    r_ref = model.psd.d_mean_volume / 2
    n = len(present)
    assert n > 2
    got = _inputs_by_pair(text)
    assert set(got) == {(a, b) for a in range(1, n + 1) for b in range(a, n + 1)}
    for (a, b), x in got.items():
        ra, rb = radii[a - 1], radii[b - 1]
        scale = ph.viscoelastic_damping_scale(ph.effective_radius(ra, rb),
                                              ph.effective_mass(ra ** 3, rb ** 3),
                                              r_ref / 2, r_ref ** 3 / 2)
        assert x == pytest.approx(DAMPING["pp"] * scale, rel=1e-9), (a, b)
    # The smallest pairs damped most, the largest least, the reference size between.
    assert got[(1, 1)] > DAMPING["pp"] > got[(n, n)]
    for k in range(1, n + 1):
        assert f"group           c{k} type {k}" in text
    for w in plan.walls_at(plan.stages[0].name):
        fixes = [line.split() for line in text.splitlines()
                 if re.match(rf"fix\s+{w.name}(_\d+)?_c\d+ ", line)]
        assert sorted({f[2] for f in fixes}) == sorted(f"c{k}" for k in range(1, n + 1)), w.name
        for f in fixes:
            k = int(f[2][1:])
            scale = ph.viscoelastic_damping_scale(radii[k - 1], radii[k - 1] ** 3, r_ref,
                                                  r_ref ** 3)
            assert float(f[f.index("jkr") + 2]) == pytest.approx(DAMPING["pw"] * scale,
                                                                 rel=1e-9)
    # Each grain's atom type is its class's.
    data = c.template.render(plan, model, DAMPING).files["packing.data"]
    assert f"{n} atom types" in data
    atoms = data.split("Atoms # sphere")[1].split()
    assert [int(t) for t in atoms[1::7]] == list(kinds)


def test_the_2025_build_removes_every_class_fix_of_a_wall_and_resumes_with_them():
    c, model, plan = setup(prof=profile(**NEW_BUILD))
    text = c.template.render(plan, model, DAMPING).text
    fixed = {line.split()[1] for line in lines_starting(text, "fix ") if " wall/gran" in line}
    unfixed = {line.split()[1] for line in lines_starting(text, "unfix")}
    removed = {w.name for s in plan.stages for w in plan.removed_at_start(s.name)}
    assert removed
    assert {f for f in fixed if f.split("_c")[0].rsplit("_", 1)[0] in removed
            or f.split("_c")[0] in removed} <= unfixed
    resumed = c.template.render(plan, model, DAMPING, lift_resume()).text
    assert _inputs_by_pair(resumed) == _inputs_by_pair(text)
    assert all(" cutoff " in line for line in lines_starting(resumed, "pair_coeff"))


def test_cohesion_only_when_the_mix_has_surface_energy():
    assert " jkr " in render().text
    plain = render(load_mix("B1").replace(gamma=0.0)).text
    assert " jkr " not in plain and " dmt " not in plain and "hertz/material" in plain


def test_rolling_term_only_when_the_mix_has_rolling_friction():
    assert "rolling sds" in render().text
    none = load_mix("B1").replace(mu_r_pp=0.0, mu_r_pw=0.0)
    assert "rolling" not in render(none).text


def test_build_specific_choices():
    old = render().text
    new = render(prof=profile(**NEW_BUILD)).text
    # 2021: JKR walls crash, so walls are DMT; tsuji damping. 2025 refuses tsuji with JKR.
    assert "wall/gran granular dmt" in old and "damping tsuji" in old
    assert "wall/gran granular jkr" in new and "damping viscoelastic" in new


# --- numbers from the scene and the fidelity -----------------------------------------

def test_numerics_come_from_the_model():
    _, model, _ = setup()
    text = render().text
    assert f"timestep        {g(model.dt)}" in text
    assert f"neighbor        {g(model.skin)} bin" in text
    assert f"thermo          {model.check_every}" in text
    assert f"fix             gravity all gravity {g(ph.G_EARTH)} vector 0 0 -1" in text


def test_walls_are_the_scene_geometry():
    s = load_scene("slump_small")
    _, _, plan = setup()
    text = render().text
    assert "fix             plate all wall/gran granular" in text and " zplane 0.0 NULL" in text
    assert (f"region          r_cone cone z 0 0 {g(s.r_bottom)} {g(s.r_top)} 0 "
            f"{g(s.cone_height)} side in open 1 open 2 move NULL NULL v_dz_cone units box") in text
    funnel = next(w.shape for w in plan.walls if w.name == "funnel")
    assert (funnel.r0, funnel.z0, funnel.r1) == (s.r_top, s.cone_height, s.r_funnel)
    assert (f"region          r_funnel cone z 0 0 {g(s.r_top)} {g(s.r_funnel)} "
            f"{g(s.cone_height)} {g(s.cone_height + s.funnel_height)} side in") in text
    collar = next(w.shape for w in plan.walls if w.name == "collar")
    assert (f"region          r_collar cylinder z 0 0 {g(s.r_funnel)} {g(collar.z0)} "
            f"{g(collar.z1)} side in") in text
    for w in plan.walls:
        if w.name != "plate":
            assert f"fix             {w.name} all wall/gran/region granular" in text
            assert f" region r_{w.name}\n" in text


def test_rest_criteria_caps_and_lift_come_from_the_scene():
    s = load_scene("slump_small")
    _, model, plan = setup()
    deck = render()
    text, caps = deck.text, deck.meta["stage_caps"]
    assert caps == {"fill": math.ceil(s.fill_max_time / model.dt),
                    "strike": math.ceil(s.settle_after_strike / model.dt),
                    "lift": math.ceil(s.rest_max_time / model.dt)}
    for stage in ("fill", "strike", "lift"):
        assert f"run             $(v_s_{stage}+{caps[stage]}) upto" in text
    # The fill is at rest when the grains in its container are: the cone, funnel and collar.
    sections = s.filling_column(model.psd)[0].sections
    for k, (z0, z1, r0, r1) in enumerate(sections, 1):
        assert (f"region          rest_fill_{k} cone z 0 0 {g(r0)} {g(r1)} {g(z0)} {g(z1)} "
                "units box") in text
    assert "region          rest_fill union 3 rest_fill_1 rest_fill_2 rest_fill_3\n" in text
    assert (f'variable        rest_fill equal "(step-v_s_fill)*dt > {g(s.fill_min_time)} && '
            f'2*ke(all,rest_fill) < {g(s.rest_speed ** 2)}*mass(all,rest_fill)"') in text
    assert (f'variable        rest_lift equal "(step-v_s_lift)*dt > {g(s.rest_min_time)} && '
            f'v_vrms < {g(s.rest_speed)}"') in text
    for stage in ("fill", "lift"):
        assert (f"fix             halt_{stage} all halt {model.check_every} v_rest_{stage} == 1 "
                "error continue message no") in text
    assert "halt_strike" not in text    # the settle runs for its time
    v, t = g(s.lift_speed), g(s.lift_duration)
    assert (f'variable        dz_cone equal "{v}*(v_t_cone*(v_t_cone>0)*(v_t_cone<{t})+'
            f'{t}*(v_t_cone>={t}))"') in text
    # The strike-off takes what is above the cone's top and what the fill spilled outside it.
    assert (f"region          above cone z 0 0 {g(s.r_bottom)} {g(s.r_top)} 0 "
            f"{g(s.cone_height)} side out units box") in text
    assert deck.meta["dt"] == model.dt
    assert deck.meta["simulated_time_cap"] == pytest.approx(sum(caps.values()) * model.dt)
    assert deck.meta["particles_placed"] == len(plan.packing.radii)


def test_the_cone_stands_until_its_stage_starts():
    deck = render()
    text = deck.text
    placeholder = int(re.search(r"^variable        s_cone equal (\d+)$", text, re.M).group(1))
    assert placeholder > sum(deck.meta["stage_caps"].values())
    start = text.index(f"{STAGE_START} lift")
    assert text.index("variable        s_cone equal $(step)") > start


def test_stages_in_order_filling_walls_removed_before_the_strike_off():
    text = render().text
    order = [f"{STAGE_START} fill", f"{STAGE_END} fill", f"{STAGE_START} strike",
             "unfix           funnel", "unfix           collar",
             "delete_atoms    region above", f"{STAGE_END} strike", f"{STAGE_START} lift",
             "variable        s_cone equal $(step)", "dump            frames",
             f"{STAGE_END} lift", "write_dump", RUN_END]
    at = [text.index(word) for word in order]
    assert at == sorted(at)
    assert text.rstrip().endswith(f'print           "{RUN_END} $(step)"')


def test_every_stage_writes_its_own_restarts():
    _, model, _ = setup()
    text = render().text
    assert lines_starting(text, "restart ") == [
        line for stage in ("fill", "strike", "lift")
        for line in (f"restart         {model.restart_every} restart-{stage}.*.restart",
                     "restart         0")]
    assert "lift_step" not in text


def test_dumps_carry_only_the_metric_columns():
    _, model, plan = setup()
    text = render().text
    (dump,) = lines_starting(text, "dump ")
    assert dump.split()[4] == str(model.dump_every)
    assert dump.split()[6:] == list(plan.dump_columns) == ["x", "y", "z", "radius", "vz"]
    (final,) = lines_starting(text, "write_dump")
    assert final.split()[4:4 + len(plan.dump_columns)] == list(plan.dump_columns)
    assert "dump_modify     frames first yes append no" in text


# --- resumed decks --------------------------------------------------------------------

def test_resume_in_the_lift_reads_the_restart_and_appends_frames():
    c, model, _ = setup()
    text = render(resume=lift_resume(300, 120)).text
    assert "read_restart    restart-lift.300.restart" in text and "read_data" not in text
    assert "dump_modify     frames first no append yes" in text
    assert "delete_atoms" not in text
    # Nothing of the fill and strike is run again, and the lift is not started again.
    assert STAGE_START not in text
    assert f"{STAGE_END} fill" not in text and f"{STAGE_END} strike" not in text
    assert f"{STAGE_END} lift" in text and RUN_END in text
    assert "variable        s_lift equal 120" in text
    assert "variable        s_cone equal 120" in text
    # Only the walls that stand in the lift: the funnel and collar went with the fill.
    assert "funnel" not in text and "collar" not in text
    assert "fix             plate" in text and "fix             cone" in text
    pp = c.template.contacts(model, DAMPING)["pp"]
    (coeff,) = lines_starting(text, "pair_coeff")
    cutoff = ph.pair_cutoff(model.psd.d_max, pp.gamma, pp.e_eff)
    assert coeff.endswith(f" cutoff {g(cutoff)}") and cutoff > model.psd.d_max


def test_resume_in_the_fill_keeps_the_filling_walls_and_runs_the_rest():
    text = render(resume=Resume("restart-fill.200.restart", "fill", 200, {"fill": 0})).text
    assert "read_restart    restart-fill.200.restart" in text
    assert "region          r_funnel" in text and "region          r_collar" in text
    assert "variable        s_fill equal 0" in text
    assert f"{STAGE_START} fill" not in text and f"{STAGE_END} fill" in text
    order = [f"{STAGE_END} fill", f"{STAGE_START} strike", "unfix           funnel",
             "delete_atoms", f"{STAGE_START} lift", "dump_modify     frames first yes",
             RUN_END]
    at = [text.index(word) for word in order]
    assert at == sorted(at)
    # The cone has not moved yet: its start is the placeholder until the lift begins.
    assert "variable        s_cone equal $(step)" in text


def test_resume_in_the_strike_does_not_strike_off_again():
    text = render(resume=Resume("restart-strike.450.restart", "strike", 450,
                                {"fill": 0, "strike": 400})).text
    assert "delete_atoms" not in text and "funnel" not in text
    assert "variable        s_strike equal 400" in text
    assert f"{STAGE_END} strike" in text and f"{STAGE_START} lift" in text
    assert f"{STAGE_START} strike" not in text and f"{STAGE_END} fill" not in text


# --- the J-Ring -----------------------------------------------------------------------

def _ring_from_toml(name):
    """Bar centres, radius and height as cases/scenes/<name>.toml states the ring."""
    ring = tomllib.loads((CASES / "scenes" / f"{name}.toml").read_text())["ring"]
    rc = ring["circle_diameter"] / 2
    angles = [2 * math.pi * (k + ring["phase"]) / ring["bars"] for k in range(ring["bars"])]
    return ([(rc * math.cos(a), rc * math.sin(a)) for a in angles], ring["bar_diameter"] / 2,
            ring["height"])


BAR_REGION = re.compile(r"^region\s+r_bars_(\d+) cylinder z (\S+) (\S+) (\S+) (\S+) (\S+) "
                        r"side out units box$", re.M)


@pytest.mark.parametrize("name", ["jring_small", "jring"])
def test_jring_bars_are_one_region_and_wall_fix_each_from_the_scene(name):
    c, model, _ = setup(scene=name)
    centres, radius, height = _ring_from_toml(name)
    deck = render(scene=name)
    text = deck.text
    regions = BAR_REGION.findall(text)
    assert len(regions) == len(centres) > 1
    for (index, x, y, r, z0, z1), (cx, cy) in zip(regions, centres):
        assert float(x) == pytest.approx(cx, rel=1e-9, abs=1e-12)
        assert float(y) == pytest.approx(cy, rel=1e-9, abs=1e-12)
        assert float(r) == pytest.approx(radius, rel=1e-9)
        assert (float(z0), float(z1)) == (0.0, pytest.approx(height, rel=1e-9))
    assert [int(r[0]) for r in regions] == list(range(1, len(centres) + 1))
    pw = _model_string(c.template.contacts(model, DAMPING)["pw"])
    fixes = [line for line in text.splitlines() if "region r_bars_" in line]
    assert fixes == [f"fix             bars_{k} all wall/gran/region granular {pw} "
                     f"region r_bars_{k}" for k in range(1, len(centres) + 1)]
    # No wall on a union region: LAMMPS 2021 blows grains up at one. The one union is the
    # fill's container, which only its rest rule reads.
    assert [ln.split()[1] for ln in text.splitlines() if " union " in ln] == ["rest_fill"]
    assert "region rest_fill" not in text
    # The bars stand from the fill to the end: never removed.
    assert "unfix           bars" not in text
    assert text.index("region          r_bars_1 ") < text.index(f"{STAGE_START} fill")


def test_jring_runs_the_slump_stages_in_the_same_deck():
    slump, ring = render().text, render(scene="jring_small").text
    for line in slump.splitlines():
        if not line.startswith("#"):
            assert line in ring, line


def test_jring_resume_in_the_lift_re_creates_the_bars():
    centres, _, _ = _ring_from_toml("jring_small")
    text = render(scene="jring_small", resume=lift_resume()).text
    assert len(BAR_REGION.findall(text)) == len(centres)
    assert "funnel" not in text and STAGE_START not in text


# --- what a build can run -------------------------------------------------------------

def test_supports_the_scene_walls_and_refuses_a_moving_plate():
    _, _, plan = setup(scene="jring_small")
    lammps.TEMPLATE.supports(plan, profile())
    plate = next(w for w in plan.walls if w.name == "plate")
    moving = replace(plan, walls=tuple(replace(w, motion=Motion("lift", (0, 0, 0.1), 1.0))
                                       if w is plate else w for w in plan.walls))
    with pytest.raises(EngineNotFound, match="cannot move plate walls .*--engine liggghts"):
        lammps.TEMPLATE.supports(moving, profile())


def test_command_line_and_log_names():
    cmd = lammps.TEMPLATE.command(profile(), "slump.in")
    assert cmd == ["/usr/bin/lmp", "-in", "slump.in", "-log", "log.lammps", "-nocite"]
    assert lammps.TEMPLATE.log_name() == "log.lammps"
    assert lammps.TEMPLATE.log_name(lift_resume(300)) == "log.resume-300.lammps"


@pytest.mark.parametrize("word", ["{{", "}}", "{%", "None", "nan", "inf "])
def test_no_template_leftovers(word):
    for deck in (render(), render(resume=lift_resume()), render(scene="jring_small"),
                 render(scene="jring_small", resume=lift_resume())):
        assert word not in deck.text


def _own_spin_deck(mix):
    c, model, plan = setup(mix=mix)
    c = replace(c, rolling="own-spin")
    return c, lammps.LammpsTemplate().render(plan, c.resolve(), DAMPING).text


def test_the_own_spin_law_moves_the_grain_pairs_rolling_into_the_embedded_torque():
    mix = load_mix("C1")
    c, text = _own_spin_deck(mix)
    pair = next(line for line in text.splitlines() if line.startswith("pair_coeff"))
    assert "rolling" not in pair
    # The walls keep the rolling spring, capped at the mix's particle–wall μ_r.
    walls = [line for line in text.splitlines() if " wall/gran" in line]
    assert walls and all("rolling sds" in w and w.split("rolling sds")[1].split()[2]
                         == g(mix.mu_r_pw) for w in walls)
    # The torque's coefficient is the study's own μ_r between grains, not the doubled input
    # the relative spring takes for R* = R/2.
    assert f"np.minimum({g(mix.mu_r_pp)} * load, {g(ph.SPHERE_INERTIA)} * m" in text
    assert re.search(r"^fix\s+own_spin_rolling all python/invoke 1 post_force "
                     r"own_spin_rolling$", text, re.M)
    assert re.search(r"^fix\s+spin_load all ave/atom 1 1 1 ", text, re.M)
    relative = render(mix=mix).text
    assert "python" not in relative and "spin_load" not in relative


def test_the_rolling_law_is_part_of_the_state_point():
    c = case()
    own = replace(c, rolling="own-spin")
    assert own.digest != c.digest and own.state()["rolling"] == "own-spin"
    assert "rolling" not in c.state()         # the runs made before the choice keep their names
    assert "-own-spin-" in own.directory(CASES).name
    with pytest.raises(InputError, match="rolling law 'spin' is unknown"):
        replace(c, rolling="spin")


def test_a_build_without_the_python_package_refuses_the_own_spin_law():
    tpl = lammps.LammpsTemplate()
    with pytest.raises(EngineNotFound, match=r"lacks the PYTHON package .*--rolling relative"):
        tpl.supports_rolling("own-spin", profile())
    with_python = replace(profile(), styles={"fix": {"python/invoke"}})
    tpl.supports_rolling("own-spin", with_python)
    tpl.supports_rolling("relative", profile())
    with pytest.raises(EngineNotFound, match="no own-spin rolling law.*--engine lammps"):
        template("liggghts").supports_rolling("own-spin", profile())
