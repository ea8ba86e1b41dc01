"""The slump scene end to end on LIGGGHTS, on the half-size test scene: the same scene, mix,
packing, metrics and run code as LAMMPS; STL walls, SJKR cohesion."""

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from dem_orch import run as run_module
from dem_orch.engines import detect
from dem_orch.run import run_case

pytestmark = pytest.mark.engine("liggghts")

CLI = [sys.executable, "-m", "dem_orch.cli", "slump", "--mix", "B1", "--scene", "slump_small",
       "--fidelity", "test", "--engine", "liggghts"]


@pytest.fixture(scope="module")
def small_run(shared_runs):
    out = shared_runs / "liggghts"
    proc = subprocess.run(CLI + ["--out", str(out), "--vtk"], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr
    (directory,) = out.glob("slump_small-B1-test-s1-*")
    return proc.stdout, directory


@pytest.fixture(scope="module")
def profile():
    return detect("liggghts")


def test_cli_prints_the_summary_table(small_run):
    stdout, _ = small_run
    assert "liggghts LIGGGHTS-" in stdout
    for row in ("slump", "slump flow", "t500", "particles", "simulated", "wall time"):
        assert row in stdout


def test_run_directory_holds_deck_meshes_log_dumps_and_results(small_run):
    _, d = small_run
    assert "-liggghts-" in d.name
    for name in ("slump.in", "packing.data", "log.liggghts", "frames.dump", "final.dump",
                 "curve.csv", "metrics.json", "curve.png", "snapshot.png", "state.json",
                 "status.json", "wall-cone.stl", "wall-plate.stl", "wall-funnel.stl"):
        assert (d / name).is_file(), name
    assert (d / "snapshot.png").read_bytes()[:4] == b"\x89PNG"
    # --vtk: the series index and one grain file per frame
    assert (d / "vtk" / "series.pvd").is_file()
    assert len(list((d / "vtk").glob("particles_*.vtu"))) == len(
        pd.read_csv(d / "curve.csv"))
    assert json.loads((d / "status.json").read_text())["state"] == "done"
    # A finished run keeps no restart files.
    assert not list(d.glob("restart-*"))
    # Every stage of the plan started and ended, in order, as the engine announced it.
    stages = json.loads((d / "stages.json").read_text())
    assert list(stages) == ["fill", "strike", "lift"]
    assert stages["fill"]["start"] == 0
    assert stages["fill"]["end"] == stages["strike"]["start"] <= stages["strike"]["end"] \
        == stages["lift"]["start"] < stages["lift"]["end"]


def test_deck_is_the_liggghts_one(small_run):
    _, d = small_run
    deck = (d / "slump.in").read_text()
    assert "pair_style      gran model hertz tangential history cohesion sjkr " \
           "rolling_friction epsd2" in deck
    assert "fix             move_cone all move/mesh mesh cone linear/variable" in deck
    state = json.loads((d / "state.json").read_text())
    assert state["engine"]["key"] == "liggghts-3.8.0"


def test_heap_slumps_and_spreads_within_physical_bounds(small_run, check_small_heap):
    _, d = small_run
    m = json.loads((d / "metrics.json").read_text())
    check_small_heap(m, full=False)
    # The heap came to rest before the cap: the run ended on the rest criterion.
    assert m["flow_time"] < 3.0
    # Calibrated restitution with SJKR on, as for LAMMPS.
    assert m["restitution_measured"]["pp"] == pytest.approx(0.249, abs=0.02)


def test_the_fill_fills_the_cone(small_run):
    # With friction capped at μ times the Hertz force (LIGGGHTS' default), SJKR's attraction
    # held the grains on the funnel's walls and the fill arched over the half-size cone's
    # 60 mm top for every seed tried (1–4); capped on the net force, seeds 1–3 fill it.
    _, d = small_run
    m = json.loads((d / "metrics.json").read_text())
    assert m["fill_complete"]
    assert m["initial_top"] == pytest.approx(0.150, abs=0.02)


def test_an_arched_fill_is_told(small_run):
    _, d = small_run
    m = json.loads((d / "metrics.json").read_text())
    if m["fill_complete"]:
        pytest.skip("the fill filled the cone")
    proc = subprocess.run(CLI + ["--out", str(d.parent)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and "(cached)" in proc.stdout, proc.stderr
    assert "the cone was not full when the lift started" in proc.stderr
    assert "the fill arched over the cone's 60 mm top" in proc.stderr


def test_curve_grows_monotonically_within_scatter(small_run):
    _, d = small_run
    curve = pd.read_csv(d / "curve.csv")
    assert curve["t"].is_monotonic_increasing and curve["t"].iloc[0] == 0.0
    flow = curve["slump_flow"].to_numpy()
    # curve.csv keeps 6 significant digits
    assert flow[-1] == pytest.approx(json.loads((d / "metrics.json").read_text())["slump_flow"],
                                     rel=1e-5)
    assert (flow[1:] - pd.Series(flow).cummax().to_numpy()[:-1] > -0.016).all()


def test_second_invocation_reuses_the_finished_run(small_run, profile, make_case,
                                                   monkeypatch):
    _, d = small_run
    case = make_case(profile)
    assert case.directory(d.parent) == d

    def no_engine(*args, **kwargs):
        raise AssertionError("the engine ran for a finished case")

    monkeypatch.setattr(run_module, "run_engine", no_engine)
    again = run_case(case, d.parent, progress=False)
    assert again["cached"] is True


def _wait_for(pattern, out, proc, count=2, timeout=600):
    t0 = time.time()
    while time.time() - t0 < timeout:
        found = list(out.glob(f"*/{pattern}"))
        if len({p.name for p in found}) >= count:
            time.sleep(0.2)     # let the newest file finish being written
            return next(out.iterdir())
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f"no {pattern} written")


def test_sigkill_in_the_lift_then_resume(small_run, profile, make_case, tmp_path,
                                         check_resumed_past):
    _, d = small_run
    whole = json.loads((d / "metrics.json").read_text())
    proc = subprocess.Popen(CLI + ["--out", str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    directory = _wait_for("restart-lift.*.restart", tmp_path, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (directory / "metrics.json").exists()
    resumed = run_case(make_case(profile), tmp_path, progress=False)
    assert resumed["resumed_from"]["stage"] == "lift"
    # LIGGGHTS restarts keep the mesh position and contact histories; the chaotic flow still
    # drifts from the uninterrupted run, within the seed-to-seed scatter (as for LAMMPS).
    for key in ("slump", "slump_flow"):
        assert resumed[key] == pytest.approx(whole[key], rel=0.10), key
    assert resumed["particles"] == whole["particles"]
    check_resumed_past(resumed, whole, "liggghts")
    assert not list(directory.glob("restart-*"))
