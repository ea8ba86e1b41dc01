"""The LIGGGHTS deck of a plan: a pure function of its inputs, the same stages, markers,
restarts and dumps as the LAMMPS deck, the plan's walls as checked STL meshes in one wall fix
that stay inside the box, and only the contact terms the mix needs. No engine runs here."""

import math
import re
import shutil
import tomllib
from dataclasses import replace
from datetime import date
from functools import lru_cache

import meshio
import numpy as np
import pytest

from dem_orch import physics as ph
from dem_orch.case import Case
from dem_orch.engines import lammps, liggghts, template
from dem_orch.engines.base import RUN_END, STAGE_END, STAGE_START, Resume
from dem_orch.engines.deck import _g as g
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.errors import EngineNotFound
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.paths import CASES, MESHES
from dem_orch.scenes import load_scene

# meshio probes every STL as binary first; on ASCII text that overflows harmlessly.
pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")

DAMPING = {"pp": 0.31, "pw": 0.29}
#: the fidelity each scene is rendered at: the half-size scenes at the test preset, the
#: standard ones at the default (whose coarser walls are meshed in seconds)
PRESETS = {"slump_small": "test", "jring_small": "test", "slump": "default",
           "jring": "default"}
MODEL = "model hertz tangential history cohesion sjkr rolling_friction epsd2"
#: the models' settings, last on a pair_style or wall line: with cohesion, the friction and
#: rolling caps see the net normal force
SETTINGS = " tangential_reduce on"


def steel(deck):
    """The walls' atom type: the one after the grains' types, one a size class the fill
    holds, as the packing file declares."""
    return int(re.search(r"^(\d+) atom types$", deck.files["packing.data"], re.M).group(1))


def profile(mesh_walls=True):
    cap = CAPABILITIES["liggghts"][-1][1]
    return EngineProfile("liggghts", "/usr/bin/liggghts", "LIGGGHTS-PUBLIC 3.8.0", None, {},
                         replace(cap, cohesion=("sjkr", "sjkr2"), rolling=("cdt", "epsd2"),
                                 mesh_walls=mesh_walls))


def lammps_profile():
    return EngineProfile("lammps", "/usr/bin/lmp", "29 Sep 2021 update 2", date(2021, 9, 29),
                         {}, CAPABILITIES["lammps"][0][1])


def case(mix=None, prof=None, seed=1, scene="slump_small"):
    m = load_materials()
    return Case(mix=mix or load_mix("B1"), scene=load_scene(scene),
                fidelity=load_preset(PRESETS[scene]), profile=prof or profile(),
                glass=m["glass"], steel=m["steel"], psd=load_psd(), seed=seed)


@lru_cache(maxsize=None)
def _plan(scene, seed):
    # A plan depends on the scene, the scaled sizes and the seed, not on mix or engine:
    # placing the grains once per scene and seed keeps the module fast.
    c = case(scene=scene, seed=seed)
    return c.scene.plan(c.resolve())


def setup(mix=None, prof=None, seed=1, scene="slump_small"):
    c = case(mix, prof, seed, scene)
    return c, c.resolve(), _plan(scene, seed)


@pytest.fixture(scope="module")
def mesh_dir(tmp_path_factory):
    """A copy of the project's mesh cache: meshes missing from it are made here, never in
    the project tree."""
    directory = tmp_path_factory.mktemp("meshes")
    for path in MESHES.glob("*.stl"):
        shutil.copy(path, directory)
    return directory


@pytest.fixture
def render(mesh_dir):
    def _render(mix=None, prof=None, resume=None, seed=1, scene="slump_small"):
        c, model, plan = setup(mix, prof, seed, scene)
        return c.template.render(plan, model, DAMPING, resume, mesh_dir=mesh_dir)
    return _render


def lines_starting(text, word):
    return [line for line in text.splitlines() if line.startswith(word)]


def lift_resume(step=300, lift=120):
    return Resume(f"restart-lift.{step}.restart", "lift", step,
                  {"fill": 0, "strike": lift - 20, "lift": lift})


def test_template_is_found_by_engine_name():
    assert template("liggghts") is liggghts.TEMPLATE
    assert template("lammps") is lammps.TEMPLATE
    assert case().template is liggghts.TEMPLATE


def test_same_inputs_same_deck(render):
    a, b = render(), render()
    assert a.text == b.text and a.files == b.files and a.meta == b.meta


def test_seed_changes_the_packing_only(render):
    a, b = render(seed=1), render(seed=2)
    assert a.text == b.text and a.files["packing.data"] != b.files["packing.data"]
    assert {k: v for k, v in a.files.items() if k != "packing.data"} == \
        {k: v for k, v in b.files.items() if k != "packing.data"}


def test_same_packing_and_meta_as_lammps(render):
    c = case(prof=lammps_profile())
    model = c.resolve()
    lmp = c.template.render(_plan("slump_small", 1), model, DAMPING)
    lig = render()
    assert set(lig.meta) == set(lmp.meta)
    for key in ("dt", "rayleigh_time", "particles_placed", "stage_caps",
                "simulated_time_cap", "potential_energy", "psd"):
        assert lig.meta[key] == lmp.meta[key], key

    def atoms(data):
        return [line.split() for line in data.split("Atoms # sphere")[1].split("\n")
                if line.strip()]
    lig_atoms, lmp_atoms = atoms(lig.files["packing.data"]), atoms(lmp.files["packing.data"])
    # The same grains; on LIGGGHTS each size class is a type (1 the smallest), the walls'
    # material the type after them, which the box declares.
    assert [a[:1] + a[2:] for a in lig_atoms] == [a[:1] + a[2:] for a in lmp_atoms]
    assert {a[1] for a in lmp_atoms} == {"1"}
    diameters = c.resolve().psd.diameters
    present, _ = _plan("slump_small", 1).packing.class_types()
    for a in lig_atoms:
        assert float(a[2]) == pytest.approx(diameters[present[int(a[1]) - 1]], rel=1e-6)
    assert {int(a[1]) for a in lig_atoms} == set(range(1, len(present) + 1))
    assert f"{len(present) + 1} atom types" in lig.files["packing.data"]


def test_same_stage_lines_as_lammps(render):
    c = case(prof=lammps_profile())
    lmp = c.template.render(_plan("slump_small", 1), c.resolve(), DAMPING).text
    lig = render().text
    for word in ("print ", "restart ", "dump ", "region          above", "delete_atoms",
                 "thermo_style", "thermo "):
        assert lines_starting(lig, word) == lines_starting(lmp, word), word


def test_contact_model_with_cohesion_and_rolling(render):
    text = render().text
    assert lines_starting(text, "pair_style")[0].split(None, 1)[1] == "gran " + MODEL + SETTINGS
    walls = lines_starting(text, "fix             walls")
    assert walls and all(f"wall/gran {MODEL} mesh" in line and line.endswith(SETTINGS)
                         for line in walls)


def test_no_cohesion_term_without_surface_energy(render):
    text = render(load_mix("B1").replace(gamma=0.0)).text
    assert "cohesion" not in lines_starting(text, "pair_style")[0]
    assert not any("cohesion" in line for line in lines_starting(text, "fix             walls"))
    # Nothing to take off the normal force: no setting for it either.
    assert "tangential_reduce" not in text
    assert "rolling_friction epsd2" in text


def test_no_rolling_term_without_rolling_friction(render):
    text = render(load_mix("B1").replace(mu_r_pp=0.0, mu_r_pw=0.0)).text
    assert "rolling_friction" not in text
    assert "cohesion sjkr" in text


def _table(text, name):
    return re.search(rf"property/global {name} \w+ (.*)$", text, re.M).group(1).split()


def test_materials_come_from_the_contacts(render):
    c, model, _ = setup()
    pair = liggghts.contacts(c.mix, c.glass, c.steel, c.fidelity, model.psd, c.profile,
                             DAMPING)
    assert pair == c.template.contacts(model, DAMPING)
    pp, pw = pair["pp"], pair["pw"]
    text = render().text
    n = len(_plan("slump_small", 1).packing.class_types()[0])
    # Grain types 1..n, one a size class, and the steel n + 1: per type pair, row by row.
    for name, grains, wall in (("coefficientRestitution", DAMPING["pp"], DAMPING["pw"]),
                               ("coefficientFriction", pp.mu_s, pw.mu_s),
                               ("coefficientRollingFriction", pp.mu_roll, pw.mu_roll)):
        table = _table(text, name)
        assert table[0] == str(n + 1)
        values = np.array([float(v) for v in table[1:]]).reshape(n + 1, n + 1)
        assert values[:n, :n] == pytest.approx(np.full((n, n), grains), rel=1e-9), name
        assert values[n] == pytest.approx(np.full(n + 1, wall), rel=1e-9), name
        assert values[:, n] == pytest.approx(np.full(n + 1, wall), rel=1e-9), name
    assert [float(v) for v in _table(text, "youngsModulus")] == \
        pytest.approx([pw.E] * n + [pw.E_other])
    assert [float(v) for v in _table(text, "poissonsRatio")] == \
        pytest.approx([pw.nu] * n + [pw.nu_other])
    assert "hard_particles  yes" in text


def test_every_pair_of_size_classes_gets_the_studys_pulloff_force(render):
    c, model, _ = setup()
    pair = c.template.contacts(model, DAMPING)
    pp, pw = pair["pp"], pair["pw"]
    table = _table(render().text, "cohesionEnergyDensity")
    present, _ = _plan("slump_small", 1).packing.class_types()
    radii = [model.psd.diameters[k] / 2 for k in present]
    n = len(radii)
    k = np.array([float(v) for v in table[1:]]).reshape(n + 1, n + 1)
    assert np.allclose(k, k.T)
    # SJKR's pull-off at each pair's own R*: the study's 1.5·π·γ·R*, for the smallest and
    # the largest grains alike (one k matched at the mean grain missed it by 0.38–1.28×).
    assert len(radii) >= 6
    for a in range(n):
        for b in range(n):
            r_eff = ph.effective_radius(radii[a], radii[b])
            assert ph.sjkr_pulloff_force(k[a, b], r_eff, pp.e_eff) == pytest.approx(
                1.5 * math.pi * c.mix.gamma * r_eff, rel=1e-9)
        assert ph.sjkr_pulloff_force(k[a, n], radii[a], pw.e_eff) == pytest.approx(
            1.5 * math.pi * c.mix.gamma * radii[a], rel=1e-9)
    # The representative pair's k, which the pull-off calibration deck checks, lies between
    # the classes' own.
    assert k[:n, :n].min() < pp.cohesion_energy_density < k[:n, :n].max()


def test_walls_are_the_checked_meshes(render, mesh_dir):
    c, model, plan = setup()
    deck = render()
    text = deck.text
    paths = c.template.wall_files(plan, model, mesh_dir)
    assert set(paths) == {w.name for w in plan.walls} == {"plate", "cone", "funnel", "collar"}
    for name in paths:
        fname = f"wall-{name}.stl"
        assert (f"fix             {name} all mesh/surface file {fname} type {steel(deck)}"
                in text)
        assert deck.files[fname] == paths[name].read_text()
    assert {f for f in deck.files if f.endswith(".stl")} == {f"wall-{n}.stl" for n in paths}
    first, second = lines_starting(text, "fix             walls")
    assert first.endswith("mesh n_meshes 4 meshes plate cone funnel collar" + SETTINGS)
    assert second.endswith("mesh n_meshes 2 meshes plate cone" + SETTINGS)


def test_stages_in_order_funnel_removed_before_the_lift(render):
    s = load_scene("slump_small")
    text = render().text
    order = [f"{STAGE_START} fill", f"{STAGE_END} fill", f"{STAGE_START} strike",
             "unfix           walls", "unfix           funnel", "unfix           collar",
             "mesh n_meshes 2 meshes plate cone", "delete_atoms    region above",
             f"{STAGE_END} strike", f"{STAGE_START} lift", "variable        s_cone equal $(step)",
             "move/mesh mesh cone linear/variable", "dump            frames",
             f"{STAGE_END} lift", "write_dump", RUN_END]
    at = [text.index(word) for word in order]
    assert at == sorted(at)
    # The strike-off takes what is above the cone's top and what the fill spilled outside it.
    assert (f"region          above cone z 0 0 {g(s.r_bottom)} {g(s.r_top)} 0 "
            f"{g(s.cone_height)} side out units box") in text
    # The cone has no motion before its stage.
    assert text.count("move/mesh") == 1


def test_rest_criteria_and_caps_come_from_the_scene(render):
    s = load_scene("slump_small")
    _, model, _ = setup()
    deck = render()
    text, caps = deck.text, deck.meta["stage_caps"]
    assert caps == {"fill": math.ceil(s.fill_max_time / model.dt),
                    "strike": math.ceil(s.settle_after_strike / model.dt),
                    "lift": math.ceil(s.rest_max_time / model.dt)}
    for stage in ("fill", "strike", "lift"):
        assert f"variable        end_{stage} equal v_s_{stage}+{caps[stage]}" in text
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
    every = model.check_every
    for stage in ("fill", "lift"):
        assert (f'variable        chunk_{stage} equal "{every} + (v_left_{stage} - {every})*'
                f'(v_left_{stage} < {every})"') in text
        assert f'if              "$(step) >= ${{end_{stage}}}" then "jump SELF done_{stage}"' \
            in text
    # The settle runs for its time, without a rest check.
    assert "run             ${end_strike} upto" in text and "rest_strike" not in text
    assert f'vz_cone equal "{g(s.lift_speed)}*(v_t_cone < {g(s.lift_duration)})"' in text
    assert 'vx_cone equal "0*(' in text and 'vy_cone equal "0*(' in text
    assert f"timestep        {g(model.dt)}" in text
    assert f"neighbor        {g(model.skin)} bin" in text


def test_every_stage_writes_its_own_restarts(render):
    _, model, _ = setup()
    text = render().text
    assert lines_starting(text, "restart ") == [
        line for stage in ("fill", "strike", "lift")
        for line in (f"restart         {model.restart_every} restart-{stage}.*.restart",
                     "restart         0")]
    assert "lift_step" not in text


def test_dumps_carry_only_the_metric_columns(render):
    _, model, plan = setup()
    text = render().text
    (dump,) = lines_starting(text, "dump ")
    assert dump.split()[4] == str(model.dump_every)
    assert dump.split()[6:] == list(plan.dump_columns) == ["x", "y", "z", "radius", "vz"]
    (final,) = lines_starting(text, "write_dump")
    assert final.split()[4:4 + len(plan.dump_columns)] == list(plan.dump_columns)
    # One number format per column: 3.8.0 has no "format float".
    formats = re.search(r'format "([^"]*)"', final).group(1).split()
    assert formats == [liggghts.DUMP_FORMAT] * len(plan.dump_columns)


def test_thermo_columns_are_the_ones_progress_reads(render):
    assert "thermo_style    custom step v_tsim atoms c_ke v_vrms" in render().text
    tpl = liggghts.TEMPLATE
    assert tpl.progress_time("   2000     0.098047322      422  0.0023  0.11") == \
        pytest.approx(0.098047322)
    assert tpl.progress_time(f"{STAGE_START} lift 2000") is None


def _box(data):
    lo, hi = [], []
    for axis in "xyz":
        a, b = re.search(rf"^(\S+) (\S+) {axis}lo {axis}hi$", data, re.M).groups()
        lo.append(float(a))
        hi.append(float(b))
    return np.array(lo), np.array(hi)


@pytest.mark.parametrize("scene", list(PRESETS))
def test_every_mesh_stays_inside_the_box_for_the_whole_run(render, scene, tmp_path):
    _, model, plan = setup(scene=scene)
    deck = render(scene=scene)
    lo, hi = _box(deck.files["packing.data"])
    assert np.allclose(lo, plan.box[0]) and np.allclose(hi, plan.box[1])
    for wall in plan.walls:
        fname = f"wall-{wall.name}.stl"
        (tmp_path / fname).write_text(deck.files[fname])
        points = meshio.read(tmp_path / fname, file_format="stl").points
        moved = points.copy()
        if wall.motion:
            # moved for whole steps: at most one step's travel past its full offset
            m = wall.motion
            moved += np.array(m.offset(m.duration)) + np.array(m.velocity) * model.dt
        for p in (points, moved):
            assert (p > lo).all() and (p < hi).all(), fname


# --- resumed decks --------------------------------------------------------------------

def test_resume_in_the_lift_reads_the_restart_and_appends_frames(render):
    deck = render(resume=lift_resume(300, 120))
    text = deck.text
    assert "read_restart    restart-lift.300.restart" in text and "read_data" not in text
    assert "newton          off" in text.split("read_restart")[0]
    assert "append yes" in text and "first no" in text
    assert "delete_atoms" not in text and STAGE_START not in text
    assert f"{STAGE_END} fill" not in text and f"{STAGE_END} strike" not in text
    assert f"{STAGE_END} lift" in text and RUN_END in text
    assert "variable        s_lift equal 120" in text
    assert "variable        s_cone equal 120" in text
    # The cone moves again from the step its lift started on, before the first run.
    assert text.index("move/mesh mesh cone") < text.index("run ")
    # No filling walls after the strike-off: only the plate and the cone.
    assert "funnel" not in text and "collar" not in text
    assert lines_starting(text, "fix             walls") == [
        f"fix             walls all wall/gran {MODEL} mesh n_meshes 2 meshes plate cone"
        + SETTINGS]
    # The deck still gets every mesh it reads, and a resumed run reads them again.
    assert "wall-plate.stl" in deck.files and "wall-cone.stl" in deck.files
    # Materials and models are not in LIGGGHTS restart files: they are re-issued.
    assert "property/global youngsModulus" in text and "pair_style      gran" in text


def test_resume_in_the_fill_keeps_the_filling_walls(render):
    text = render(resume=Resume("restart-fill.200.restart", "fill", 200, {"fill": 0})).text
    assert "read_restart    restart-fill.200.restart" in text
    assert "mesh n_meshes 4 meshes plate cone funnel collar" in text
    assert "variable        s_fill equal 0" in text
    assert f"{STAGE_START} fill" not in text and f"{STAGE_END} fill" in text
    assert f"{STAGE_START} strike" in text and "delete_atoms" in text
    assert f"{STAGE_START} lift" in text and "dump_modify     frames first yes" in text
    # The cone starts moving with the lift, not at the restart.
    assert text.index("move/mesh") > text.index(f"{STAGE_START} lift")


def test_resume_in_the_strike_does_not_strike_off_again(render):
    text = render(resume=Resume("restart-strike.450.restart", "strike", 450,
                                {"fill": 0, "strike": 400})).text
    assert "delete_atoms" not in text and "funnel" not in text
    assert "variable        s_strike equal 400" in text
    assert "mesh n_meshes 2 meshes plate cone" in text
    assert f"{STAGE_START} strike" not in text and f"{STAGE_START} lift" in text


# --- the J-Ring -----------------------------------------------------------------------

def _ring_from_toml(name):
    """Bar centres, radius and height as cases/scenes/<name>.toml states the ring."""
    ring = tomllib.loads((CASES / "scenes" / f"{name}.toml").read_text())["ring"]
    rc = ring["circle_diameter"] / 2
    angles = [2 * math.pi * (k + ring["phase"]) / ring["bars"] for k in range(ring["bars"])]
    return (np.array([(rc * math.cos(a), rc * math.sin(a)) for a in angles]),
            ring["bar_diameter"] / 2, ring["height"])


@pytest.mark.parametrize("name", ["jring_small", "jring"])
def test_jring_bars_are_one_mesh_in_the_single_wall_fix(render, name, tmp_path):
    deck = render(scene=name)
    text = deck.text
    assert f"fix             bars all mesh/surface file wall-bars.stl type {steel(deck)}" in text
    assert [f for f in deck.files if "bars" in f] == ["wall-bars.stl"]
    fixes = lines_starting(text, "fix             walls")
    assert fixes == [
        f"fix             walls all wall/gran {MODEL} mesh n_meshes 5 meshes plate cone "
        "funnel collar bars" + SETTINGS,
        f"fix             walls all wall/gran {MODEL} mesh n_meshes 3 meshes plate cone bars"
        + SETTINGS]
    assert "unfix           bars" not in text

    centres, radius, height = _ring_from_toml(name)
    (tmp_path / "bars.stl").write_text(deck.files["wall-bars.stl"])
    points = meshio.read(tmp_path / "bars.stl", file_format="stl").points
    distance = np.hypot(points[:, None, 0] - centres[None, :, 0],
                        points[:, None, 1] - centres[None, :, 1])
    nearest = distance.argmin(axis=1)
    # Every vertex is on a polygon about one bar's axis, within the faceting of its
    # circle (vertices lie r·α²/3 outside it), and every bar has its vertices.
    assert np.abs(distance.min(axis=1) - radius).max() < 0.02 * radius
    assert set(nearest) == set(range(len(centres)))
    for k in range(len(centres)):
        z = points[nearest == k, 2]
        assert z.min() == pytest.approx(0.0, abs=1e-9)
        assert z.max() == pytest.approx(height, rel=1e-6)
        around = points[nearest == k, :2].mean(axis=0)
        assert around == pytest.approx(centres[k], abs=1e-3 * radius)


def test_jring_resume_in_the_lift_keeps_the_bars(render):
    deck = render(scene="jring_small", resume=lift_resume())
    text = deck.text
    assert f"fix             bars all mesh/surface file wall-bars.stl type {steel(deck)}" in text
    assert lines_starting(text, "fix             walls")[0].endswith(
        "mesh n_meshes 3 meshes plate cone bars" + SETTINGS)
    assert "funnel" not in text and STAGE_START not in text


# --- what a build can run -------------------------------------------------------------

def test_build_without_mesh_walls_is_refused():
    _, _, plan = setup()
    liggghts.TEMPLATE.supports(plan, profile())
    with pytest.raises(EngineNotFound, match="lacks mesh walls.*--engine lammps"):
        liggghts.TEMPLATE.supports(plan, profile(mesh_walls=False))


def test_command_line_and_log_names():
    tpl = liggghts.TEMPLATE
    cmd = tpl.command(profile(), "slump.in")
    assert cmd[-6:] == ["/usr/bin/liggghts", "-in", "slump.in", "-log", "log.liggghts",
                        "-nocite"]
    assert tpl.log_name() == "log.liggghts"
    assert tpl.log_name(lift_resume(300)) == "log.resume-300.liggghts"
    assert lammps.TEMPLATE.log_name() == "log.lammps"


@pytest.mark.parametrize("word", ["{{", "}}", "{%", "None", "nan"])
def test_no_template_leftovers(render, word):
    for deck in (render(), render(resume=lift_resume()), render(scene="jring_small"),
                 render(scene="jring_small", resume=lift_resume())):
        assert word not in deck.text


def test_atom_types_start_at_1_whatever_classes_the_fill_holds():
    # LIGGGHTS refuses a granular run whose types do not start at 1: a fill of the largest
    # class alone is type 1, the steel type 2.
    from dem_orch.packing import Packing
    psd = load_psd()
    one = Packing(np.zeros((3, 3)), np.full(3, psd.diameters[-1] / 2), psd)
    assert one.class_types()[0] == [len(psd.diameters) - 1]
    assert list(one.class_types()[1]) == [1, 1, 1]
    two = Packing(np.zeros((3, 3)), np.array([psd.diameters[5], psd.diameters[2],
                                              psd.diameters[5]]) / 2, psd)
    present, kinds = two.class_types()
    assert present == [2, 5] and list(kinds) == [2, 1, 2]


# --- a sector between mirror planes ------------------------------------------------------

def _sector(sector, mesh_dir, resume=None):
    c = case()
    c = replace(c, fidelity=c.fidelity.replace(sector=sector))
    model = c.resolve()
    plan = c.scene.plan(model)
    return c, model, plan, c.template.render(plan, model, DAMPING, resume, mesh_dir=mesh_dir)


def test_a_quarter_has_two_primitive_mirror_planes_of_a_type_of_their_own(mesh_dir):
    c, model, plan, deck = _sector(90.0, mesh_dir)
    text = deck.text
    pm = c.template.contacts(model, DAMPING)["pm"]
    mirror = steel(deck)              # the last type the packing file declares
    assert f"type {mirror - 1}" in text and f"type {mirror} " in text
    for axis in "xy":
        assert (f"fix             mirror_{axis} all wall/gran {MODEL} primitive type {mirror} "
                f"{axis}plane 0.0{SETTINGS}") in text.splitlines()
    # No mesh for a plane, and none replaces it when the funnel goes.
    assert not any(name.startswith("wall-mirror") for name in deck.files)
    assert "mirror" not in "".join(lines_starting(text, "fix             walls"))
    assert len(lines_starting(text, "unfix           mirror")) == 0
    # The mirror type's row of the tables: no sliding friction, the pair's damping input,
    # half the pair's rolling cap, each class's own pair cohesion.
    n = mirror
    table = {f: np.array(_table(text, f)[1:], dtype=float).reshape(n, n)
             for f in ("coefficientFriction", "coefficientRestitution",
                       "coefficientRollingFriction", "cohesionEnergyDensity")}
    grains = n - 2
    assert (table["coefficientFriction"][:grains, n - 1] == 0).all()
    assert (table["coefficientRestitution"][:grains, n - 1] == DAMPING["pp"]).all()
    assert np.allclose(table["coefficientRollingFriction"][:grains, n - 1],
                       table["coefficientRollingFriction"][0, 0] / 2, rtol=1e-5)
    k = table["cohesionEnergyDensity"]
    assert np.allclose(k[:grains, n - 1], np.diag(k)[:grains], rtol=1e-5)
    assert pm.mu_s == 0 and pm.e_eff == pytest.approx(2 * c.template.contacts(
        model, DAMPING)["pp"].e_eff, rel=1e-3)


def test_a_quarters_meshes_are_cut_to_it_and_lie_in_its_box(mesh_dir, tmp_path):
    _, model, plan, deck = _sector(90.0, mesh_dir)
    lo, hi = _box(deck.files["packing.data"])
    whole = {w.name: w.shape for w in plan.walls}
    for name in ("plate", "cone", "funnel"):
        (tmp_path / f"{name}.stl").write_text(deck.files[f"wall-{name}.stl"])
        mesh = meshio.read(tmp_path / f"{name}.stl", file_format="stl")
        p = mesh.points
        assert (p[:, :2] >= -1e-9).all() and (p > lo).all() and (p < hi).all(), name
        tri = p[mesh.get_cells_type("triangle")]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                    axis=1).sum()
        assert area == pytest.approx(whole[name].area / 4, rel=0.01), name


def test_a_sectors_ranks_cut_along_x_at_the_grains_median(mesh_dir):
    _, _, plan, deck = _sector(90.0, mesh_dir)
    text = deck.text
    assert lines_starting(text, "processors") == ["processors      * 1 1"]
    assert text.index("processors") < text.index("read_data")
    lo, hi = _box(deck.files["packing.data"])
    x = plan.packing.positions[:, 0]
    middle = (lo[0] + hi[0]) / 2
    assert (x < middle).sum() == pytest.approx(len(x) / 2, abs=1)
    assert hi[0] == plan.box[1][0] and lo[1] == plan.box[0][1]
    # A half is cut at its axis: the box is the plan's, symmetric across x = 0.
    _, _, plan, deck = _sector(180.0, mesh_dir)
    lo, hi = _box(deck.files["packing.data"])
    assert lo[0] == pytest.approx(-hi[0], abs=0.02)


def test_a_resumed_sector_deck_lays_out_its_ranks_before_the_restart(mesh_dir):
    _, _, _, deck = _sector(90.0, mesh_dir, lift_resume())
    text = deck.text
    assert text.index("processors      * 1 1") < text.index("read_restart")
    assert len(lines_starting(text, "fix             mirror_")) == 2


def test_the_whole_cone_has_no_mirror_type_and_keeps_the_engines_own_cut(render):
    deck = render()
    assert "mirror" not in deck.text and "processors" not in deck.text
