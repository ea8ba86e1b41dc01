"""The slump scene end to end on the real engine, on the half-size test scene."""

import json
import shutil
import subprocess
import sys

import pandas as pd
import pytest

from dem_orch import run as run_module
from dem_orch.run import run_case

pytestmark = pytest.mark.engine


@pytest.fixture(scope="module")
def small_run(shared_runs):
    out = shared_runs / "lammps"
    proc = subprocess.run([sys.executable, "-m", "dem_orch.cli", "slump", "--mix", "B1",
                           "--scene", "slump_small", "--fidelity", "test", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    (directory,) = out.glob("slump_small-B1-test-s1-*")
    return proc.stdout, directory


def test_cli_prints_the_summary_table(small_run):
    stdout, _ = small_run
    for row in ("slump", "slump flow", "t500", "particles", "simulated", "wall time"):
        assert row in stdout


def test_run_directory_holds_deck_log_dumps_and_results(small_run):
    _, d = small_run
    for name in ("slump.in", "packing.data", "log.lammps", "frames.dump", "curve.csv",
                 "metrics.json", "curve.png", "state.json", "status.json"):
        assert (d / name).is_file(), name
    assert json.loads((d / "status.json").read_text())["state"] == "done"


def test_heap_slumps_and_spreads_within_physical_bounds(small_run, check_small_heap):
    _, d = small_run
    check_small_heap(json.loads((d / "metrics.json").read_text()))


def test_curve_grows_monotonically_within_scatter(small_run):
    _, d = small_run
    curve = pd.read_csv(d / "curve.csv")
    assert curve["t"].is_monotonic_increasing
    flow = curve["slump_flow"].to_numpy()
    # curve.csv keeps 6 significant digits
    assert flow[-1] == pytest.approx(json.loads((d / "metrics.json").read_text())["slump_flow"],
                                     rel=1e-5)
    # A spread does not shrink by more than a grain diameter (8 mm at this scale).
    assert (flow[1:] - pd.Series(flow).cummax().to_numpy()[:-1] > -0.016).all()


def test_second_invocation_reuses_the_finished_run(lammps_profile, make_case, finished_b1,
                                                   tmp_path, monkeypatch):
    case = make_case(lammps_profile)
    # The first invocation's run directory, as it left it.
    first = finished_b1(lammps_profile)
    shutil.copytree(first["run_dir"], case.directory(tmp_path))

    def no_engine(*args, **kwargs):
        raise AssertionError("the engine ran for a finished case")

    monkeypatch.setattr(run_module, "run_engine", no_engine)
    second = run_case(case, tmp_path, progress=False)
    assert second["cached"] is True
    assert second["slump_flow"] == first["slump_flow"]
    assert len(list(tmp_path.iterdir())) == 1


def test_one_case_under_mpi_agrees_with_serial_within_the_seed_scatter(
        lammps_profile, make_case, finished_b1, tmp_path):
    from dataclasses import replace
    serial = finished_b1(lammps_profile)
    parallel = run_case(replace(make_case(lammps_profile), processes=2), tmp_path,
                         progress=False)
    assert parallel["run_dir"] != serial["run_dir"]
    # Two ranks sum forces in another order: the fill settles as with another seed (a few
    # grains more or fewer above the strike-off; the nine mixes' seed-1 fills here hold
    # 326–340 grains where the cone fills, sd 1.2 %), and the flow carries the difference
    # (slump flow sd 4.0 % on this scene, docs/reliability.md). Two draws differ with √2
    # times a draw's sd: 3·√2 sd.
    assert parallel["particles"] == pytest.approx(serial["particles"], rel=0.051)
    for key in ("slump", "slump_flow"):
        assert parallel[key] == pytest.approx(serial[key], rel=0.17), key
