import shutil

import pytest

from dem_orch.engines.profiles import INSTALL_HINT, find_engines
from dem_orch.paths import MESHES


#: modules whose tests are each one independent engine run, with no module fixture worth
#: sharing: pytest-xdist deals them out one test at a time. Every other module stays on one
#: worker, so that its module-scoped runs happen once (``--dist loadgroup``). The stability
#: matrix's runs add up to some 400 s, which one worker would otherwise run alone.
DEALT_SINGLY = {"test_stability_matrix.py"}
#: the longest of those (about 50 s each, twice most other tests): they and the rest of the
#: singly dealt tests are collected first, so that no worker is left running one of them
#: alone while the other has finished
LONGEST = ("G 1e9]", "dt 0.05 T_R]")


def pytest_collection_modifyitems(config, items):
    """Skip ``@pytest.mark.engine(name)`` tests (name defaults to "lammps") on machines
    without that engine; group each module's tests on one xdist worker but those of
    ``DEALT_SINGLY``, which go first, ``LONGEST`` at their head."""
    items.sort(key=lambda item: (item.path.name not in DEALT_SINGLY,
                                 not item.nodeid.endswith(LONGEST)))
    present: dict[str, bool] = {}
    for item in items:
        if item.path.name not in DEALT_SINGLY:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
        mark = item.get_closest_marker("engine")
        if mark is None:
            continue
        engine = mark.args[0] if mark.args else "lammps"
        if engine not in present:
            present[engine] = bool(find_engines(engine))
        if not present[engine]:
            item.add_marker(pytest.mark.skip(
                reason=f"no {engine} executable found: {INSTALL_HINT[engine]}"))


@pytest.fixture(scope="module")
def mesh_cache(tmp_path_factory):
    """The wall meshes come from a copy of the project's cache, for the module's tests: meshes
    it lacks are made there, never in the project tree."""
    directory = tmp_path_factory.mktemp("meshes")
    for path in MESHES.glob("*.stl"):
        shutil.copy(path, directory)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DEM_ORCH_MESHES", str(directory))
        yield directory
