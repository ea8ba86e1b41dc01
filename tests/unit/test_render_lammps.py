"""The LAMMPS slump deck is a pure function of its inputs and holds only what the scene needs."""

from datetime import date

import pytest

from dem_orch.engines import lammps
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.scenes import load_scene

DAMPING = {"pp": 0.134, "pw": 0.126}


def profile(row=0, version="29 Sep 2021 - Update 2", released=date(2021, 9, 29)):
    return EngineProfile("lammps", "/usr/bin/lmp", version, released, {},
                         CAPABILITIES["lammps"][row][1])


def render(mix=None, prof=None, resume=None, seed=1):
    m = load_materials()
    return lammps.render_slump(mix or load_mix("B1"), load_scene("slump_small"),
                               load_preset("test"), prof or profile(), m["glass"], m["steel"],
                               load_psd(), seed, DAMPING, resume)


def test_same_inputs_same_deck():
    a, b = render(), render()
    assert a.text == b.text and a.files == b.files


def test_seed_changes_the_packing_only():
    a, b = render(seed=1), render(seed=2)
    assert a.text == b.text and a.files != b.files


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
    new = render(prof=profile(1, "22 Jul 2025 - Update 4", date(2025, 7, 22))).text
    # 2021: JKR walls crash, so walls are DMT; tsuji damping. 2025 refuses tsuji with JKR.
    assert "wall/gran granular dmt" in old and "damping tsuji" in old
    assert "wall/gran granular jkr" in new and "damping viscoelastic" in new


def test_dumps_carry_only_the_metric_columns():
    text = render().text
    dump = next(line for line in text.splitlines() if line.startswith("dump "))
    assert dump.split()[6:] == list(lammps.DUMP_COLUMNS)


def test_resume_deck_reads_the_restart_and_appends_frames():
    text = render(resume=lammps.Resume("restart-lift.300.restart", "lift", 300, 120)).text
    assert "read_restart    restart-lift.300.restart" in text and "read_data" not in text
    assert "append yes" in text and "delete_atoms" not in text
    assert "variable        s0 equal 120" in text
    assert "cutoff" in next(line for line in text.splitlines() if line.startswith("pair_coeff"))


@pytest.mark.parametrize("word", ["{{", "}}", "{%", "None", "nan"])
def test_no_template_leftovers(word):
    assert word not in render().text
