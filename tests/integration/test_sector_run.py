"""A half of the half-size slump between one mirror plane, end to end on both ranks, on
LAMMPS and on LIGGGHTS: the plane holds every grain on its side, both ranks hold grains,
the sector holds about half of the whole cone's grains, and the heap the analysis unfolds
slumps and spreads within the scene's physical bounds."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dem_orch.dumps import read_frames
from dem_orch.engines import detect
from dem_orch.run import run_case

ENGINES = [pytest.param("lammps", marks=pytest.mark.engine("lammps")),
           pytest.param("liggghts", marks=pytest.mark.engine("liggghts"))]
LOGS = {"lammps": "log.lammps", "liggghts": "log.liggghts"}


@pytest.fixture(scope="module", params=ENGINES)
def engine(request):
    return request.param


def _profile(engine, request):
    return request.getfixturevalue("first_lammps") if engine == "lammps" else detect(engine)


@pytest.fixture(scope="module")
def half(engine, request, tmp_path_factory):
    from conftest import _make_case
    # Seed 2: seed 1's half arches over the 60 mm top at these coarse grains (108 mm heap).
    case = replace(_make_case(_profile(engine, request), seed=2, sector=180.0), processes=2)
    return case, run_case(case, tmp_path_factory.mktemp("half"), progress=False)


def test_the_mirror_plane_holds_every_grain_on_its_side(half):
    _, m = half
    frames = list(read_frames(Path(m["run_dir"]) / "frames.dump"))
    assert len(frames) > 10
    for f in frames:
        # No grain presses into the plane by the overlap limit, 10 % of its radius: every
        # centre stays more than 0.9 R on its side.
        assert (f["y"] - 0.9 * f["radius"] > 0).all(), f.step
    assert (frames[-1]["x"] < 0).sum() > 0.3 * len(frames[-1])


def test_both_ranks_hold_grains(half):
    case, m = half
    log = (Path(m["run_dir"]) / LOGS[case.profile.engine]).read_text()
    assert "2 by 1 by 1 MPI processor grid" in log or "1 by 2 by 1 MPI processor grid" in log
    # Each rank's neighbour pairs ("Neighs: ave max min"): with the grains all on one rank
    # the min would be 0.
    mins = [float(line.split()[-2]) for line in log.splitlines() if line.startswith("Neighs:")]
    assert mins and min(mins) > 0


def test_the_half_holds_half_the_grains_and_the_unfolded_heap_is_a_slump(
        half, tmp_path, check_small_heap):
    from conftest import _make_case
    case, m = half
    whole = run_case(_make_case(case.profile, seed=2), tmp_path, progress=False)
    assert m["particles_placed"] == pytest.approx(whole["particles_placed"] / 2, rel=0.01)
    # The plane's wall layer packs looser than the cone's middle (2 % fewer grains at real
    # sizes), and a seed moves the struck-off count by 1.2 % (sd).
    assert 2 * m["particles"] == pytest.approx(whole["particles"], rel=0.1)
    check_small_heap(m | {"particles": 2 * m["particles"]})
    final = next(iter(read_frames(Path(m["run_dir"]) / "final.dump")))
    # The heap is read off the whole: wider than the half's own extent across the plane.
    assert m["slump_flow"] > float(np.max(final["y"] + final["radius"]))


def test_the_snapshot_draws_the_whole_heap_the_analysis_measured(half, monkeypatch):
    import dem_orch.run as run_module
    case, m = half
    drawn = {}

    def capture(frame, path, **options):
        drawn.update(frame=frame, title=options["title"])
        Path(path).write_bytes(b"")
    monkeypatch.setattr(run_module, "snapshot_png", capture)
    run_module.write_pictures(case, Path(m["run_dir"]))
    final = next(iter(read_frames(Path(m["run_dir"]) / "final.dump")))
    assert len(drawn["frame"]) == 2 * len(final)
    assert (drawn["frame"]["y"] < 0).sum() == len(final)
    assert "180° sector unfolded" in drawn["title"]


def test_the_vtk_series_draws_the_whole_heap_too(half, tmp_path):
    import shutil

    import meshio

    import dem_orch.run as run_module
    case, m = half
    run_dir = tmp_path / "run"
    shutil.copytree(m["run_dir"], run_dir)
    shutil.rmtree(run_dir / "vtk", ignore_errors=True)
    run_module.write_pictures(case, run_dir, vtk=True)
    final = next(iter(read_frames(run_dir / "final.dump")))
    grains = sorted((run_dir / "vtk").glob("particles_*.vtu"))
    assert grains
    last = meshio.read(grains[-1])
    assert len(last.points) == 2 * len(final)
    assert (last.points[:, 1] < 0).sum() == len(final)
    # The mirror plane is no apparatus: no mesh of it.
    assert not list((run_dir / "vtk").glob("*mirror*"))
