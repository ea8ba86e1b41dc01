"""A run directory is named by a hash of everything that determines its result."""

import shutil
from datetime import date

import pytest

from dem_orch.engines import deck as deck_module
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.run import Case
from dem_orch.scenes import load_scene


def profile(version="29 Sep 2021 - Update 2", released=date(2021, 9, 29)):
    return EngineProfile("lammps", "/usr/bin/lmp", version, released, {},
                         CAPABILITIES["lammps"][0][1])


def case(**changes):
    m = load_materials()
    base = dict(mix=load_mix("B1"), scene=load_scene("slump_small"),
                fidelity=load_preset("test"), profile=profile(), glass=m["glass"],
                steel=m["steel"], psd=load_psd(), seed=1)
    return Case(**(base | changes))


def test_same_inputs_same_directory(tmp_path):
    assert case().directory(tmp_path) == case().directory(tmp_path)


@pytest.mark.parametrize("change", [
    {"mix": load_mix("B1").replace(mu_s_pp=load_mix("B1").mu_s_pp * 1.5)},
    {"mix": load_mix("B2")},
    {"scene": load_scene("slump_small", lift_speed=0.07)},
    {"fidelity": load_preset("test").replace(dt_fraction=0.25)},
    {"seed": 2},
    {"profile": profile("22 Jul 2025 - Update 4", date(2025, 7, 22))},
    {"profile": profile("29 Sep 2021 - Update 3")},
], ids=["mu_s_pp", "mix", "scene", "fidelity", "seed", "engine build", "engine update"])
def test_any_changed_input_gives_a_new_directory(change, tmp_path):
    assert case(**change).directory(tmp_path) != case().directory(tmp_path)


def test_one_template_character_gives_a_new_directory(tmp_path, monkeypatch):
    before = case().directory(tmp_path)
    copy = tmp_path / "templates"
    shutil.copytree(deck_module.TEMPLATES, copy)
    deck = copy / "lammps" / "slump.in.j2"
    text = deck.read_text()
    deck.write_text(text.replace("units", "Units", 1))
    monkeypatch.setattr(deck_module, "TEMPLATES", copy)
    assert case().directory(tmp_path) != before
