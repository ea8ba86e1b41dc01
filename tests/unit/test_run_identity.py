"""A run directory is named by a hash of everything that determines its result: the case's
inputs, the templates its deck loads and the code that renders it, and nothing else (a
calibration deck's template is not part of a scene's run, a scene template is not part of a
calibration)."""

import shutil
from datetime import date

import pytest

from dem_orch.calibration import Conditions, _key
from dem_orch.case import Case
from dem_orch.engines import base as base_module
from dem_orch.engines import deck as deck_module
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.paths import TEMPLATES
from dem_orch.scenes import load_scene


def profile(version="29 Sep 2021 - Update 2", released=date(2021, 9, 29)):
    return EngineProfile("lammps", "/usr/bin/lmp", version, released, {},
                         CAPABILITIES["lammps"][0][1])


def liggghts_profile():
    return EngineProfile("liggghts", "/usr/bin/liggghts", "LIGGGHTS-PUBLIC 3.8.0", None, {},
                         CAPABILITIES["liggghts"][-1][1])


def case(**changes):
    m = load_materials()
    base = dict(mix=load_mix("B1"), scene=load_scene("slump_small"),
                fidelity=load_preset("test"), profile=profile(), glass=m["glass"],
                steel=m["steel"], psd=load_psd(), seed=1)
    return Case(**(base | changes))


def jring(**changes):
    return case(**({"scene": load_scene("jring_small")} | changes))


def calibration_key(c):
    model = c.resolve()
    contact = c.template.contacts(model)["pp"]
    cond = Conditions(model.psd.d_mean_volume / 2, c.glass.density, c.scene.impact_speed(),
                      c.fidelity.dt_fraction, c.fidelity.shear_modulus, c.glass.poisson)
    return _key(c.profile, "pp", contact, cond)


@pytest.fixture
def templates(tmp_path, monkeypatch):
    """A copy of the templates that decks and calibration keys are read from."""
    copy = tmp_path / "templates"
    shutil.copytree(TEMPLATES, copy)
    monkeypatch.setattr(deck_module, "TEMPLATES", copy)
    monkeypatch.setattr(base_module, "TEMPLATES", copy)
    return copy


def edit(path):
    path.write_text(path.read_text() + "{# one more character #}\n")


def test_same_inputs_same_directory(tmp_path):
    assert case().directory(tmp_path) == case().directory(tmp_path)
    assert jring().directory(tmp_path) == jring().directory(tmp_path)


@pytest.mark.parametrize("change", [
    {"mix": load_mix("B1").replace(mu_s_pp=load_mix("B1").mu_s_pp * 1.5)},
    {"mix": load_mix("B2")},
    {"scene": load_scene("slump_small", lift_speed=0.07)},
    {"scene": load_scene("jring_small")},
    {"fidelity": load_preset("test").replace(dt_fraction=0.25)},
    {"seed": 2},
    {"processes": 2},
    {"profile": profile("22 Jul 2025 - Update 4", date(2025, 7, 22))},
    {"profile": profile("29 Sep 2021 - Update 3")},
    {"profile": liggghts_profile()},
], ids=["mu_s_pp", "mix", "scene parameter", "scene", "fidelity", "seed", "processes",
        "engine build", "engine update", "engine"])
def test_any_changed_input_gives_a_new_directory(change, tmp_path):
    assert case(**change).directory(tmp_path) != case().directory(tmp_path)


@pytest.mark.parametrize("change", [{"bar_diameter": 0.011}, {"bars": 9},
                                    {"lift_speed": 0.07}],
                         ids=["bar diameter", "bar count", "base slump parameter"])
def test_any_changed_ring_or_base_parameter_gives_a_new_directory(change, tmp_path):
    changed = jring(scene=load_scene("jring_small", **change))
    assert changed.directory(tmp_path) != jring().directory(tmp_path)


def test_directory_names_the_case(tmp_path):
    d = jring().directory(tmp_path)
    assert d.parent == tmp_path
    assert d.name.startswith("jring_small-B1-test-s1-lammps-20210929u2-")
    assert d.name.endswith(jring().digest[:10])


# --- which templates count ------------------------------------------------------------

def _names(paths):
    return {(p.parent.name, p.name) for p in paths}


def test_sources_are_the_templates_the_deck_loads_and_the_rendering_code():
    slump, ring = _names(case().sources()), _names(jring().sources())
    for engine in ("lammps", "liggghts"):
        loaded = _names(case(profile=profile() if engine == "lammps" else liggghts_profile())
                        .sources())
        assert {(engine, "_lib.j2"), (engine, "_contact.j2"), ("scenes", "slump.in.j2")} <= loaded
        assert not {(engine, "collision.in.j2"), (engine, "pulloff.in.j2")} & loaded
    # The J-Ring's script includes the slump's.
    assert {("scenes", "jring.in.j2"), ("scenes", "slump.in.j2")} <= ring
    assert ("scenes", "jring.in.j2") not in slump
    assert {("engines", "lammps.py"), ("dem_orch", "physics.py"), ("dem_orch", "packing.py"),
            ("dem_orch", "shapes.py")} <= slump
    assert ("scenes", "slump.py") in slump and ("scenes", "jring.py") in ring
    assert all(p.is_file() for p in case().sources() + jring().sources())


def test_jring_sources_hold_the_slump_scene_code_it_builds_on():
    assert ("scenes", "slump.py") in _names(jring().sources())


def test_sources_hold_the_shared_deck_code():
    assert {("engines", "base.py"), ("engines", "deck.py")} <= _names(case().sources())


def test_only_liggghts_cases_hash_the_mesher():
    from dem_orch.engines import template
    assert ("dem_orch", "meshes.py") not in _names(case().sources())
    assert template("liggghts").code_modules() and \
        all(m.__name__ == "dem_orch.meshes" for m in template("liggghts").code_modules())


def test_a_scene_template_character_gives_a_new_directory(templates, tmp_path):
    before = case().directory(tmp_path)
    edit(templates / "scenes" / "slump.in.j2")
    assert case().directory(tmp_path) != before


@pytest.mark.parametrize("engine", ["lammps", "liggghts"])
def test_an_engine_vocabulary_character_gives_a_new_directory(templates, engine):
    prof = profile() if engine == "lammps" else liggghts_profile()
    other = liggghts_profile() if engine == "lammps" else profile()
    before, untouched = case(profile=prof).digest, case(profile=other).digest
    lib = templates / engine / "_lib.j2"
    lib.write_text(lib.read_text().replace("thermo", "Thermo", 1))
    assert case(profile=prof).digest != before
    assert case(profile=other).digest == untouched


@pytest.mark.parametrize("name", ["collision.in.j2", "pulloff.in.j2"])
def test_a_calibration_template_leaves_the_run_directory(templates, name):
    before_slump, before_ring = case().digest, jring().digest
    edit(templates / "lammps" / name)
    assert case().digest == before_slump and jring().digest == before_ring


def test_the_jring_template_leaves_the_slump_directory(templates):
    before_slump, before_ring = case().digest, jring().digest
    edit(templates / "scenes" / "jring.in.j2")
    assert case().digest == before_slump
    assert jring().digest != before_ring


def test_the_slump_template_reaches_the_jring_directory(templates):
    before = jring().digest
    edit(templates / "scenes" / "slump.in.j2")
    assert jring().digest != before


# --- the calibration cache ------------------------------------------------------------

@pytest.mark.parametrize("path", ["scenes/slump.in.j2", "scenes/jring.in.j2",
                                  "lammps/_lib.j2"])
def test_calibration_key_ignores_the_scene_templates(templates, path):
    before = calibration_key(case())
    edit(templates / path)
    assert calibration_key(case()) == before
    assert calibration_key(jring()) == before


@pytest.mark.parametrize("name", ["collision.in.j2", "pulloff.in.j2", "_contact.j2"])
def test_calibration_key_follows_the_calibration_templates(templates, name):
    before = calibration_key(case())
    edit(templates / "lammps" / name)
    assert calibration_key(case()) != before


def test_calibration_key_is_the_same_for_every_scene_of_one_grain_and_impact():
    # The J-Ring's collisions are the slump's: same grains, modulus, timestep and speed.
    assert calibration_key(jring()) == calibration_key(case())


def test_a_case_filled_with_its_own_mix_is_the_ordinary_case():
    own = case()
    assert own.fill_source() is None
    assert case(fill_mix=load_mix("B1")).digest == own.digest
    assert case(fill_mix=load_mix("B1")).directory(TEMPLATES) == own.directory(TEMPLATES)


def test_a_shared_fill_is_part_of_the_state_point_and_names_its_source():
    a1 = case(mix=load_mix("A1"))
    shared = case(mix=load_mix("A1"), fill_mix=load_mix("B1"))
    assert shared.digest != a1.digest
    assert shared.digest != case(mix=load_mix("A1"), fill_mix=load_mix("C3")).digest
    assert "-A1-fillB1-" in shared.directory(TEMPLATES).name
    source = shared.fill_source()
    # The source is the same state point with the fill mix, filling with its own.
    assert source.digest == case().digest
