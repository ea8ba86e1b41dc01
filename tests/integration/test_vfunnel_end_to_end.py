"""The V-funnel end to end on each engine, on the small test funnel (a 100 × 100 mm outlet,
a few hundred grains at size scale 2): the CLI's table, a fill of the size distribution by
volume, the discharge curve, T_V three ways, the flow rate, the drained end with the last
grains still in the final frame, and no grain outside the funnel at any frame. Seconds of
CPU a run."""

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from dem_orch.dumps import read_frames
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_psd
from dem_orch.packing import SlotColumn
from dem_orch.scenes import load_scene

ENGINES = [pytest.param("lammps", marks=pytest.mark.engine("lammps")),
           pytest.param("liggghts", marks=pytest.mark.engine("liggghts"))]
SCENE = load_scene("vfunnel_small")


@pytest.fixture(scope="module", params=ENGINES)
def vfunnel_run(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"vfunnel-{request.param}")
    proc = subprocess.run([sys.executable, "-m", "dem_orch.cli", "run", "--scene",
                           "vfunnel_small", "--mix", "B1", "--fidelity", "test", "--engine",
                           request.param, "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    (run,) = out.glob("vfunnel_small-*")
    return request.param, proc.stdout, run, json.loads((run / "metrics.json").read_text())


def test_table_names_every_vfunnel_result(vfunnel_run):
    _, stdout, run, _ = vfunnel_run
    for row in ("T_V (outlet clear)", "T_V (99 % out)", "T_V (last grain out)",
                "steady mass flow", "blockage (retained)", "filled mass",
                "fill solid fraction", "funnel volume", "particles", "wall time"):
        assert row in stdout, row
    assert "after the discharge started" in stdout and str(run) in stdout


def test_the_funnel_is_filled_by_volume_and_struck_off(vfunnel_run):
    _, _, _, m = vfunnel_run
    assert 100 < m["particles"] < 1000
    assert m["particles"] == m["fill_grains"] < m["particles_placed"]
    assert m["funnel_volume"] == pytest.approx(SCENE.funnel_volume)
    # A settled random fill of spheres, loosened by cohesion and the walls.
    assert 0.45 < m["fill_packing"] < 0.64
    density = load_materials()["glass"].density
    assert m["fill_mass"] == pytest.approx(density * m["fill_packing"] * SCENE.fill_volume)
    for want, got in zip(m["size_fractions_target"], m["size_fractions_achieved"]):
        assert got == pytest.approx(want, abs=0.08)


def test_the_funnel_empties_and_t_v_reads_three_ways(vfunnel_run):
    _, _, _, m = vfunnel_run
    assert m["blockage"] is None and m["blocked_at"] is None
    # SJKR cohesion holds a few grains at two wall contacts for good: 1.35–1.52 % of the
    # full funnel's mass on LIGGGHTS (docs/results.md), 1.45 % of the small one's since every
    # size class coheres with the study's pull-off force; then the 99 % time is not reached.
    assert m["discharged_final"] >= 0.98
    assert 0 < m["t_v"] <= m["flow_time"]
    assert (m["t_v_99"] is None) == (m["discharged_final"] < 0.99)
    if m["t_v_99"] is not None:
        assert 0 < m["t_v_99"] <= m["flow_time"]
    # Clear before the column is empty, which is before the last grain is out (when they
    # are reached: cohesion may hold a few grains on the walls for good).
    order = [m["t_v"], m["t_v_column_empty"], m["t_v_all"]]
    reached = [t for t in order if t is not None]
    assert reached == sorted(reached)
    if m["t_v_all"] is not None:
        assert m["t_v_all"] >= m["t_v_99"]
    # The steady rate empties the funnel in about the 99 % time (it is fitted on the middle
    # of the outflow; the start and the end are slower).
    assert m["flow_rate"] > 0
    assert 0.5 < m["fill_mass"] / m["flow_rate"] / (m["t_v_99"] or m["t_v"]) < 1.5


def test_the_curve_rises_from_nothing_to_all(vfunnel_run):
    _, _, run, m = vfunnel_run
    curve = pd.read_csv(run / "curve.csv")
    assert curve["t"].iloc[0] == 0 and curve["discharged"].iloc[0] == 0
    assert (np.diff(curve["discharged"]) >= -1e-9).all()
    assert curve["discharged"].iloc[-1] == pytest.approx(m["discharged_final"])


def test_the_drained_rule_ended_the_run_with_its_last_grains_in_the_frame(vfunnel_run):
    _, _, run, m = vfunnel_run
    stages = m["stages"]
    assert stages["discharge"]["end"] - stages["discharge"]["start"] < \
        math.ceil(SCENE.discharge_max_time / m["dt"])
    final = read_frames(run / "final.dump")[-1]
    assert 0 < len(final) < m["particles"]
    assert (run / "snapshot.png").read_bytes()[:4] == b"\x89PNG"


def test_no_grain_is_ever_outside_the_funnel(vfunnel_run):
    _, _, run, m = vfunnel_run
    f = SCENE.funnel()
    wo, wt = SCENE.outlet_width / 2, SCENE.top_width / 2
    frames = read_frames(run / "frames.dump")
    _, z0 = SCENE.levels(load_psd().scaled(load_preset("test").size_scale))
    col = SlotColumn(((z0, z0 + f.outlet_height, wo, wo),
                      (z0 + f.outlet_height, z0 + f.height, wo, wt)), f.depth)
    for fr in frames:
        x, y, z, r = fr["x"], fr["y"], fr["z"], fr["radius"]
        above = z > z0 + r
        x, y, z, r = x[above], y[above], z[above], r[above]
        # A grain above the mouth is inside the walls, overlapping them by under 10 % of R.
        hw = col.half_width_at(np.minimum(z, z0 + f.height))
        assert (np.abs(x) <= hw - 0.9 * r).all(), fr.step
        assert (np.abs(y) <= f.depth / 2 - 0.9 * r).all(), fr.step


def test_deck_builds_the_funnel_the_engine_way(vfunnel_run):
    engine, _, run, _ = vfunnel_run
    deck = (run / "vfunnel.in").read_text()
    if engine == "lammps":
        assert "union" not in deck and "intersect" not in deck
        regions = [ln for ln in deck.splitlines() if ln.startswith("region          r_funnel_")]
        assert len(regions) == 6
        assert deck.count(" prism ") == 2
    else:
        for name in ("funnel", "gate", "collar"):
            assert (run / f"wall-{name}.stl").is_file()
        assert "meshes funnel gate collar" in deck
        assert "meshes funnel tangential_reduce on\n" in deck


@pytest.mark.parametrize("engine", ENGINES)
def test_a_discharge_resumed_from_its_restart_drains_to_the_end(engine, tmp_path, monkeypatch):
    """A run killed mid-discharge, after grains were deleted below the sink (atom IDs with
    gaps), resumes from its restart: the sink and the loop are set up again and the stage
    ends by its rule."""
    from dem_orch.case import Case
    from dem_orch.engines.base import Resume, stage_marker
    from dem_orch.engines.profiles import find_engines, probe
    from dem_orch.execute import run_engine
    from dem_orch.mixes import load_mix

    monkeypatch.setenv("DEM_ORCH_MESHES", str(tmp_path / "meshes"))
    m = load_materials()
    c = Case(mix=load_mix("B1"), scene=load_scene("vfunnel_small", checkpoint_interval=0.05),
             fidelity=load_preset("test"), profile=probe(engine, find_engines(engine)[0]),
             glass=m["glass"], steel=m["steel"], psd=load_psd())
    model = c.resolve()
    plan = c.scene.plan(model)
    damping = {"pp": 0.12, "pw": 0.2}
    text, _ = run_engine(c.profile, c.template.render(plan, model, damping).write(tmp_path))
    starts = {}
    for line in text.splitlines():
        mark = stage_marker(line)
        if mark and mark[0] == "start":
            starts[mark[1]] = mark[2]
    restarts = sorted(tmp_path.glob("restart-discharge.*.restart"),
                      key=lambda p: int(p.name.split(".")[1]))
    frames = read_frames(tmp_path / "frames.dump")
    count = {f.step: len(f) for f in frames}
    # The first restart after grains were deleted below the sink.
    point = next(p for p in restarts if count.get(int(p.name.split(".")[1]), len(frames[0]))
                 < len(frames[0]))
    step = int(point.name.split(".")[1])
    deleted_before = [f for f in frames if f.step <= step][-1]
    resume = Resume(point.name, "discharge", step, starts)
    deck = c.template.render(plan, model, damping, resume)
    again, _ = run_engine(c.profile, deck.write(tmp_path), log=c.template.log_name(resume))
    marks = [stage_marker(line) for line in again.splitlines() if stage_marker(line)]
    assert [mk[:2] for mk in marks] == [("end", "discharge")]
    assert marks[0][2] - starts["discharge"] < model.cap_steps(c.scene.discharge_max_time)
    final = read_frames(tmp_path / "final.dump")[-1]
    assert 0 < len(final) < len(deleted_before)
