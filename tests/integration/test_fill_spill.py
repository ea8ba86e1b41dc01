"""A grain the fill throws out of its container, on every engine found: it neither holds the
fill's rest rule up nor stays on the plate past the strike-off.

A few grains rest on the plate inside the cone; one more falls from the collar's height
outside the funnel, onto the plate, where the fill's container does not reach. The fill ends
when the grains inside are at rest, before the stray has landed; with the rule read over
every grain (the control), it waits for the stray. The strike-off keeps the cone's grains
and takes the stray."""

import math
from dataclasses import replace

import numpy as np
import pytest

from dem_orch import physics as ph
from dem_orch.dumps import read_frames
from dem_orch.engines import detect
from dem_orch.packing import Packing

from conftest import _make_case, lammps_builds, run_plan

ENGINES = ([pytest.param(("lammps", p), id=p, marks=pytest.mark.engine("lammps"))
            for p in lammps_builds()]
           + [pytest.param(("liggghts", None), id="liggghts",
                           marks=pytest.mark.engine("liggghts"))])
#: the fill may end this long (s) after it starts: the grains inside fall a quarter of their
#: radius and are at rest well before it; the stray takes 0.2 s to reach the plate
MIN_TIME = 0.05
#: the grains inside the cone, on the plate: their centres' x (share of the room the cone's
#: bottom leaves a grain)
INSIDE_X = (-0.6, -0.2, 0.2, 0.6)
#: room between a grain and the plate, a share of its radius
GAP = 0.25


def _spill_run(engine, path, directory, container_rule):
    case = _make_case(detect(engine, path))
    model = case.resolve()
    scene, psd = case.scene, model.psd
    plan = scene.plan(model)
    r = psd.d_max / 2
    column, _ = scene.filling_column(psd)
    room = scene.r_bottom - r * (1 + GAP)
    inside = [(f * room, 0.0, r * (1 + GAP)) for f in INSIDE_X]
    # Outside the funnel's and collar's reach, at the collar's top.
    stray_x = (scene.r_funnel + scene.plate_size / 2) / 2
    stray = (stray_x, 0.0, column.z_top - r)
    packing = Packing(np.array(inside + [stray]), np.full(len(inside) + 1, r), psd)
    fill, strike, lift = plan.stages
    end = replace(fill.end, min_time=MIN_TIME,
                  within=fill.end.within if container_rule else ())
    short = replace(lift.end, rule="time", cap=2 * model.check_every * model.dt,
                    min_time=0.0, speed=0.0)
    plan = replace(plan, packing=packing,
                   stages=(replace(fill, end=end), strike, replace(lift, end=short)))
    _, steps = run_plan(case, model, plan, directory)
    fill_time = (steps[("end", "fill")] - steps[("start", "fill")]) * model.dt
    t_fall = math.sqrt(2 * (stray[2] - r) / ph.G_EARTH)
    first = read_frames(directory / "frames.dump")[0]
    return scene, fill_time, t_fall, first, len(inside)


@pytest.fixture(params=ENGINES)
def engine(request, tmp_path_factory, monkeypatch):
    monkeypatch.setenv("DEM_ORCH_MESHES", str(tmp_path_factory.getbasetemp() / "meshes"))
    return request.param


def test_a_spilled_grain_neither_holds_the_fill_up_nor_outlasts_the_strike(engine, tmp_path):
    scene, fill_time, t_fall, first, n_inside = _spill_run(*engine, tmp_path / "rule", True)
    assert fill_time < t_fall
    # The frames begin after the strike-off: the cone's grains only.
    rho = np.hypot(first["x"], first["y"])
    assert len(rho) == n_inside
    assert (rho < scene.r_bottom).all()


def test_read_over_every_grain_the_rule_waits_for_the_stray(engine, tmp_path):
    _, fill_time, t_fall, _, _ = _spill_run(*engine, tmp_path / "all", False)
    assert fill_time > t_fall
