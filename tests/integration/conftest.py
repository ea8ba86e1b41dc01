"""Fixtures that build real cases on the engines installed here."""

import pytest

from dem_orch.engines.profiles import find_engines, probe
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.run import Case
from dem_orch.scenes import load_scene


def lammps_builds() -> list[str]:
    """Every LAMMPS executable found (Debian `lmp`, and $DEM_ORCH_LMP, e.g. PyPI's)."""
    return find_engines("lammps")


@pytest.fixture(params=lammps_builds() or [None], ids=lambda p: p or "none")
def lammps_profile(request):
    if request.param is None:
        pytest.skip("no LAMMPS executable found")
    return probe("lammps", request.param)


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
