"""The U-box end to end on each engine, on the small test box (60 mm chambers, one bar, a few
hundred grains at size scale 2): the CLI's table, the first chamber filled and struck off,
the gate lifted clear in the VTK series, grains through the bars into the second chamber,
the levels, and no grain lost. Seconds of CPU a run."""

import json
import subprocess
import sys

import meshio
import numpy as np
import pandas as pd
import pytest

from dem_orch.dumps import read_frames
from dem_orch.mixes import load_psd
from dem_orch.scenes import load_scene

ENGINES = [pytest.param("lammps", marks=pytest.mark.engine("lammps")),
           pytest.param("liggghts", marks=pytest.mark.engine("liggghts"))]
SCENE = load_scene("ubox_small")
D_MAX = load_psd().scaled(2.0).d_max


@pytest.fixture(scope="module", params=ENGINES)
def ubox_run(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"ubox-{request.param}")
    proc = subprocess.run([sys.executable, "-m", "dem_orch.cli", "ubox", "--scene",
                           "ubox_small", "--mix", "B1", "--fidelity", "test", "--vtk",
                           "--engine", request.param, "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    (run,) = out.glob("ubox_small-*")
    return proc.stdout, run, json.loads((run / "metrics.json").read_text())


def test_table_names_every_ubox_result(ubox_run):
    stdout, _, _ = ubox_run
    for label in ("Bh (filling height, H2)", "H1 (filled chamber)", "H1 − H2",
                  "mass passed", "blockage (held back)", "wall time"):
        assert label in stdout, stdout


def test_grains_pass_the_bar_and_stand_higher_behind_it(ubox_run):
    _, run, m = ubox_run
    curve = pd.read_csv(run / "curve.csv")
    # Struck off at the chamber's top: the first chamber's level starts within a grain of it,
    # the second chamber empty.
    assert curve["h1"].iloc[0] == pytest.approx(SCENE.fill_level, abs=D_MAX)
    assert curve["h2"].iloc[0] == 0.0 and curve["mass2"].iloc[0] == 0.0
    # Through the bar once the gate rises: mass in the second chamber, and at rest the
    # heap stands higher in the first (grains do not level as a liquid does). Whether the
    # small box counts as blocked (LIGGGHTS passes less of it than LAMMPS) follows from the
    # share passed, and a blockage holds back what the first chamber keeps.
    assert 0.0 < m["passed_share"] < 1.0
    assert (m["blockage"] is None) == (m["passed_share"] >= SCENE.blockage_share)
    if m["blockage"] is not None:
        assert m["blockage"] == pytest.approx(curve["mass1"].iloc[-1])
    assert m["bh"] > 0.0 and m["h1"] > m["bh"]
    assert m["h1_minus_h2"] == pytest.approx(m["h1"] - m["bh"])
    # Nothing lost: every grain is still in a chamber or in the opening between them.
    assert m["lost_grains"] == 0
    assert curve["grains"].nunique() == 1
    frames = read_frames(run / "frames.dump")
    x = frames[-1]["x"]
    half = SCENE.half_partition + SCENE.chamber_width
    assert np.all(np.abs(x) <= half)


def test_the_vtk_series_shows_the_gate_lifted_clear_of_the_opening(ubox_run):
    _, run, _ = ubox_run
    entries = sorted((run / "vtk").glob("gate_*.vtu"))
    first, last = (meshio.read(p).points[:, 2].min() for p in (entries[0], entries[-1]))
    # From the floor to its travel above it: the opening's height and a largest grain.
    assert last - first == pytest.approx(SCENE.opening_height + D_MAX, rel=1e-6)
    assert (run / "snapshot.png").stat().st_size > 10_000
