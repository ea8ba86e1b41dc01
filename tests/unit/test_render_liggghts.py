"""The LIGGGHTS slump deck: a pure function of its inputs, the same stages, markers and dumps
as the LAMMPS deck, STL walls that stay inside the box, and only the contact terms the mix
needs. No engine runs here."""

import re
from dataclasses import replace
from datetime import date

import meshio
import numpy as np
import pytest

from dem_orch import meshes
from dem_orch.engines import lammps, liggghts, template
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.errors import EngineNotFound
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.scenes import load_scene

# meshio probes every STL as binary first; on ASCII text that overflows harmlessly.
pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")

DAMPING = {"pp": 0.31, "pw": 0.29}
SCENE = load_scene("slump_small")
FIDELITY = load_preset("test")


def profile(mesh_walls=True):
    cap = CAPABILITIES["liggghts"][-1][1]
    return EngineProfile("liggghts", "/usr/bin/liggghts", "LIGGGHTS-PUBLIC 3.8.0", None, {},
                         replace(cap, cohesion=("sjkr", "sjkr2"), rolling=("cdt", "epsd2"),
                                 mesh_walls=mesh_walls))


def lammps_profile():
    return EngineProfile("lammps", "/usr/bin/lmp", "29 Sep 2021 update 2", date(2021, 9, 29),
                         {}, CAPABILITIES["lammps"][0][1])


@pytest.fixture(scope="module")
def mesh_dir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("meshes")
    meshes.wall_meshes(SCENE, load_psd().scaled(FIDELITY.size_scale), FIDELITY.mesh_size,
                       directory)
    return directory


@pytest.fixture
def render(mesh_dir):
    def _render(mix=None, prof=None, resume=None, seed=1, scene=SCENE):
        m = load_materials()
        return liggghts.render_slump(mix or load_mix("B1"), scene, FIDELITY, prof or profile(),
                                     m["glass"], m["steel"], load_psd(), seed, DAMPING, resume,
                                     mesh_dir=mesh_dir)
    return _render


def lines_starting(text, word):
    return [line for line in text.splitlines() if line.startswith(word)]


def test_template_module_is_found_by_engine_name():
    assert template("liggghts").render_slump is liggghts.render_slump
    assert template("lammps").render_slump is lammps.render_slump


def test_same_inputs_same_deck(render):
    a, b = render(), render()
    assert a.text == b.text and a.files == b.files and a.meta == b.meta


def test_seed_changes_the_packing_only(render):
    a, b = render(seed=1), render(seed=2)
    assert a.text == b.text and a.files["packing.data"] != b.files["packing.data"]


def test_same_packing_and_meta_keys_as_lammps(render):
    m = load_materials()
    lmp = lammps.render_slump(load_mix("B1"), SCENE, FIDELITY, lammps_profile(), m["glass"],
                              m["steel"], load_psd(), 1, DAMPING)
    lig = render()
    assert set(lig.meta) == set(lmp.meta)
    for key in ("dt", "particles_placed", "fill_steps", "flow_steps", "simulated_time_cap"):
        assert lig.meta[key] == lmp.meta[key], key

    def atoms(data):
        return data.split("Atoms # sphere")[1]
    assert atoms(lig.files["packing.data"]) == atoms(lmp.files["packing.data"])
    # Type 2 is the walls' material: the box declares it.
    assert "2 atom types" in lig.files["packing.data"]


def test_contact_model_with_cohesion_and_rolling(render):
    text = render().text
    model = "model hertz tangential history cohesion sjkr rolling_friction epsd2"
    assert lines_starting(text, "pair_style")[0].split(None, 1)[1] == "gran " + model
    walls = lines_starting(text, "fix             walls")
    assert walls and all(model in line for line in walls)


def test_no_cohesion_term_without_surface_energy(render):
    text = render(load_mix("B1").replace(gamma=0.0)).text
    assert "cohesion" not in lines_starting(text, "pair_style")[0]
    assert not any("cohesion" in line for line in lines_starting(text, "fix             walls"))
    assert "rolling_friction epsd2" in text


def test_no_rolling_term_without_rolling_friction(render):
    text = render(load_mix("B1").replace(mu_r_pp=0.0, mu_r_pw=0.0)).text
    assert "rolling_friction" not in text
    assert "cohesion sjkr" in text


def test_materials_come_from_the_contacts(render):
    m = load_materials()
    psd = load_psd().scaled(FIDELITY.size_scale)
    c = liggghts.contacts(load_mix("B1"), m["glass"], m["steel"], FIDELITY, psd, profile(),
                          DAMPING)
    text = render().text
    k = re.search(r"cohesionEnergyDensity peratomtypepair (.*)$", text, re.M).group(1).split()
    assert k[0] == "2"
    assert float(k[1]) == pytest.approx(c["pp"].cohesion_energy_density, rel=1e-9)
    assert float(k[2]) == pytest.approx(c["pw"].cohesion_energy_density, rel=1e-9)
    e = re.search(r"coefficientRestitution peratomtypepair (.*)$", text, re.M).group(1).split()
    assert [float(v) for v in e[1:3]] == [DAMPING["pp"], DAMPING["pw"]]
    assert "hard_particles  yes" in text


def test_walls_are_the_checked_meshes(render, mesh_dir):
    deck = render()
    text = deck.text
    paths = liggghts.slump_walls(SCENE, FIDELITY, load_psd(), mesh_dir)
    for name in ("plate", "cone", "funnel", "collar"):
        fname = f"wall-{name}.stl"
        assert f"fix             {name} all mesh/surface file {fname} type 2" in text
        assert deck.files[fname] == paths[name].read_text()
    first, second = lines_starting(text, "fix             walls")
    assert first.endswith("mesh n_meshes 4 meshes plate cone funnel collar")
    assert second.endswith("mesh n_meshes 2 meshes plate cone")


def test_stages_in_order_funnel_removed_before_the_lift(render):
    text = render().text
    order = ["DEMORCH_STAGE fill", "DEMORCH_FILL_END", "delete_atoms    region above",
             "unfix           funnel", "unfix           collar", "DEMORCH_STAGE lift",
             "file lift_step.txt", "move/mesh mesh cone linear/variable", "dump            frames",
             "write_dump", "DEMORCH_END"]
    at = [text.index(word) for word in order]
    assert at == sorted(at)
    # The strike-off is at the cone top.
    assert f"region          above block INF INF INF INF {SCENE.cone_height:g} INF" in text


def test_rest_criteria_and_caps_come_from_the_scene(render):
    deck = render()
    text = deck.text
    assert f"v_vrms < {SCENE.rest_speed:g}" in text
    assert f"v_tl > {SCENE.rest_min_time:g}" in text
    assert f"v_tsim > {SCENE.fill_min_time:g}" in text
    assert f"$(step) >= {deck.meta['fill_steps']}" in text
    assert f"v_s0+{deck.meta['flow_steps']}" in text
    assert f"{SCENE.lift_speed:g}*(v_tl < {SCENE.lift_duration:g})" in text


def test_dumps_carry_only_the_metric_columns(render):
    text = render().text
    dump = lines_starting(text, "dump ")[0]
    assert dump.split()[6:] == list(lammps.DUMP_COLUMNS)
    final = lines_starting(text, "write_dump")[0]
    assert final.split()[4:9] == list(lammps.DUMP_COLUMNS)


def test_thermo_columns_are_the_ones_progress_reads(render):
    assert "thermo_style    custom step v_tsim atoms c_ke v_vrms" in render().text
    assert liggghts.progress_time("   2000     0.098047322      422  0.0023  0.11") == \
        pytest.approx(0.098047322)


def _box(data):
    lo, hi = [], []
    for axis in "xyz":
        a, b = re.search(rf"^(\S+) (\S+) {axis}lo {axis}hi$", data, re.M).groups()
        lo.append(float(a))
        hi.append(float(b))
    return np.array(lo), np.array(hi)


@pytest.mark.parametrize("scene_name", ["slump_small", "slump"])
def test_every_mesh_stays_inside_the_box_for_the_whole_run(render, scene_name, tmp_path):
    scene = load_scene(scene_name)
    deck = render(scene=scene) if scene_name == "slump_small" else None
    if deck is None:
        m = load_materials()
        deck = liggghts.render_slump(load_mix("B1"), scene, FIDELITY, profile(), m["glass"],
                                     m["steel"], load_psd(), 1, DAMPING, mesh_dir=tmp_path)
    lo, hi = _box(deck.files["packing.data"])
    for fname, text in deck.files.items():
        if not fname.endswith(".stl"):
            continue
        (tmp_path / fname).write_text(text)
        points = meshio.read(tmp_path / fname, file_format="stl").points
        top = points.copy()
        if fname == "wall-cone.stl":
            # lifted for whole steps: at most one step's travel past lift_height
            top[:, 2] += scene.lift_height + scene.lift_speed * deck.meta["dt"]
        for p in (points, top):
            assert (p > lo).all() and (p < hi).all(), fname


def test_resume_in_the_lift_reads_the_restart_and_appends_frames(render):
    text = render(resume=liggghts.Resume("restart-lift.300.restart", "lift", 300, 120)).text
    assert "read_restart    restart-lift.300.restart" in text and "read_data" not in text
    assert "newton          off" in text.split("read_restart")[0]
    assert "append yes" in text and "first no" in text
    assert "delete_atoms" not in text and "DEMORCH_STAGE fill" not in text
    assert "variable        s0 equal 120" in text
    # No filling walls after the strike-off: only the plate and the cone.
    assert "funnel" not in text and "wall-collar.stl" not in text
    assert lines_starting(text, "fix             walls")[0].endswith("meshes plate cone")
    # Materials and models are not in LIGGGHTS restart files: they are re-issued.
    assert "property/global youngsModulus" in text and "pair_style      gran" in text


def test_resume_in_the_fill_keeps_the_filling_walls(render):
    text = render(resume=liggghts.Resume("restart-fill.200.restart", "fill", 200)).text
    assert "read_restart    restart-fill.200.restart" in text
    assert "mesh n_meshes 4 meshes plate cone funnel collar" in text
    assert "DEMORCH_STAGE fill" in text and "delete_atoms" in text


def test_build_without_mesh_walls_is_refused(render):
    with pytest.raises(EngineNotFound, match="lacks mesh walls"):
        render(prof=profile(mesh_walls=False))


def test_command_line_and_log_names():
    cmd = liggghts.command(profile(), "slump.in")
    assert cmd[-6:] == ["/usr/bin/liggghts", "-in", "slump.in", "-log", "log.liggghts",
                        "-nocite"]
    assert liggghts.log_name() == "log.liggghts"
    assert liggghts.log_name(liggghts.Resume("r", "lift", 300, 120)) == \
        "log.resume-300.liggghts"
    assert lammps.log_name() == "log.lammps"


@pytest.mark.parametrize("word", ["{{", "}}", "{%", "None", "nan"])
def test_no_template_leftovers(render, word):
    assert word not in render().text
    assert word not in render(resume=liggghts.Resume("r.restart", "lift", 300, 120)).text
