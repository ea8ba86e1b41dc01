"""Fixtures that build real cases on the engines installed here."""

import pytest

from dem_orch.engines.profiles import find_engines, probe
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.case import Case
from dem_orch.scenes import load_scene


def lammps_builds() -> list[str]:
    """Every LAMMPS executable found (Debian `lmp`, and $DEM_ORCH_LMP, e.g. PyPI's)."""
    return find_engines("lammps")


@pytest.fixture(params=lammps_builds() or [None], ids=lambda p: p or "none")
def lammps_profile(request):
    if request.param is None:
        pytest.skip("no LAMMPS executable found")
    return probe("lammps", request.param)


@pytest.fixture(scope="module")
def first_lammps():
    """The first LAMMPS build found (Debian's, the one the goldens belong to), for tests of
    what does not differ between builds."""
    builds = lammps_builds()
    if not builds:
        pytest.skip("no LAMMPS executable found")
    return probe("lammps", builds[0])


def _make_case(profile, mix="B1", scene="slump_small", preset="test", seed=1, **fidelity):
    materials = load_materials()
    fid = load_preset(preset)
    if fidelity:
        fid = fid.replace(**fidelity)
    return Case(mix=load_mix(mix), scene=load_scene(scene), fidelity=fid, profile=profile,
                glass=materials["glass"], steel=materials["steel"], psd=load_psd(), seed=seed)


@pytest.fixture
def make_case():
    """Builds a Case: (profile, mix, scene, preset, seed, **fidelity overrides)."""
    return _make_case


def _check_small_heap(m: dict) -> None:
    """Physical bounds of a finished run on the half-size scene (150 mm cone, 100 mm base):
    a cohesive heap slumps but does not vanish, and spreads beyond the base but not past the
    plate; the strike-off leaves the top within one grain of the cone top; every size class
    is present in about its volume fraction."""
    assert 0.0 < m["slump"] < 0.150
    assert 0.100 < m["slump_flow"] < 0.500
    assert 100 < m["particles"] < 1000
    assert m["lost_grains"] <= 0.01 * m["particles"]
    assert m["initial_top"] == pytest.approx(0.150, abs=0.02)
    for want, got in zip(m["size_fractions_target"], m["size_fractions_achieved"]):
        assert got == pytest.approx(want, abs=0.08)


@pytest.fixture
def check_small_heap():
    """The physical bounds every engine's half-size run must meet (``_check_small_heap``)."""
    return _check_small_heap
