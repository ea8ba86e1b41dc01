"""The V-funnel's seams on the real engines: single grains, the largest and the smallest of
the test fidelity, dropped where two wall faces (or two walls) meet, with the deck the scene's
stage script renders: the filling collar standing, then the gate closed, then the gate gone
and the drained rule ending the run. A grain must never pass into a wall (leak), must reach
the gate and rest on it (not stick at a seam), must not gain energy at a seam (a wrong wall
force), and must fall out of the outlet once the gate is gone, still in the frame the
drained stage ends on.

The seams: on LAMMPS every face is a face of one convex solid (a block or a leaning prism,
its own region and wall fix); the sloped walls meet the outlet walls at a convex bend, the
front and back walls meet them in concave corners, and the collar stands on the funnel's
top. On LIGGGHTS the funnel is one conforming mesh, the gate and the collar meshes of their
own.

Held by cohesion: on LIGGGHTS (SJKR cohesion, epsd2 rolling) the smallest grain (6 mm at
size scale 2) may stay on the walls. Its pull-off force on the steel, the study's 1.5·π·γ·R
(5.2 mN for B1), is twice its weight (2.8 mN), and since each size class coheres with its own
pull-off force a single adhesive contact holds it on a wall face; with one energy density for
all classes (0.38 times that force for this class) it took two contacts, in a concave corner.
LAMMPS (DMT walls on 2021, JKR on 2025; sds rolling) lets it slide. Such a grain must be at
rest and touching a wall, not floating off one."""

import math

import numpy as np
import pytest

from dem_orch.case import Case
from dem_orch.dumps import read_frames
from dem_orch.engines.profiles import find_engines, probe
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.packing import Packing, SlotColumn
from dem_orch.scenes import load_scene
from dem_orch.scenes.base import End, Plan, Stage, StrikeOff

from conftest import run_plan

pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")

ENGINES = [pytest.param("lammps", marks=pytest.mark.engine("lammps")),
           pytest.param("liggghts", marks=pytest.mark.engine("liggghts"))]
#: frames every 5 ms: a grain crossing a seam at 0.5 m/s moves 2.5 mm between two
DUMP_INTERVAL = 0.005
#: the gate closed this long (s): every grain has reached it and come to rest
CLOSED = 0.8
#: a grain's surface may enter a wall by this share of its radius (a Hertz overlap under
#: its weight and the walls' adhesion is far smaller; a leak is the whole radius)
OVERLAP = 0.05
#: room (share of the radius) between a grain and the walls it falls onto
GAP = 0.25
#: a grain that starts on a vertical wall is pressed into it by this share of its radius,
#: so that it slides down the wall in contact (a grain falling beside it would never touch)
PRESSED = 0.005
COLUMNS = ("x", "y", "z", "radius", "vx", "vy", "vz")


#: The timestep the held-by-cohesion state was characterised at: at the test preset's 0.45
#: T_R the smallest grain on LIGGGHTS creeps down its corner instead (1.9 mm/s when the gate
#: opens, 0.5 mm lower by the end), two adhesive contacts at the edge of holding it; the
#: seams, not that edge, are what these runs check.
DT_FRACTION = 0.3


def _case(engine):
    m = load_materials()
    fid = load_preset("test").replace(dump_interval=DUMP_INTERVAL, dt_fraction=DT_FRACTION)
    return Case(mix=load_mix("B1"), scene=load_scene("vfunnel_small"), fidelity=fid,
                profile=probe(engine, find_engines(engine)[0]), glass=m["glass"],
                steel=m["steel"], psd=load_psd())


def starts(funnel, r):
    """Where a grain of radius ``r`` starts for each seam, at rest."""
    g = GAP * r
    wo, wt, hd = funnel.outlet_width / 2, funnel.top_width / 2, funnel.depth / 2
    zo, z1 = funnel.z0 + funnel.outlet_height, funnel.z1
    tan_a = (wt - wo) / funnel.taper_height
    cos_a = 1 / math.hypot(1, tan_a)

    def on_slope(z, y, side=1):
        return (side * (wo + (z - zo) * tan_a - (r + g) / cos_a), y, z)

    # On the front or back wall, pressed into it.
    y_wall = hd - r * (1 - PRESSED)
    return {
        # slides down a sloped wall over its convex bend into the outlet
        "bend": on_slope(zo + 2 * r, 0.0),
        # the same along the back wall: the bend's end in the corner of three faces
        "bend_at_back": on_slope(zo + 2 * r, -y_wall, -1),
        # the concave corner of a sloped wall and the front wall, down to the bend
        "slope_front_corner": on_slope(zo + funnel.taper_height / 2, y_wall),
        # down the vertical concave corner of an outlet wall and the front wall
        "outlet_front_corner": (-(wo - r * (1 - PRESSED)), y_wall, zo - r),
        # onto the gate in the corner of two outlet walls
        "gate_corner": (wo - r * (1 - PRESSED), -y_wall, funnel.z0 + r + g),
        # down the front wall across the seam between the collar and the funnel, then down
        # the funnel's front wall to the gate
        "collar_front_seam": (0.0, y_wall, z1 + 2 * r),
        # down the collar's wall onto the sloped wall below it (a concave bend)
        "collar_slope_corner": (wt - r * (1 - PRESSED), 0.0, z1 + 2 * r),
    }


SEAMS = tuple(starts(load_scene("vfunnel_small").funnel(), 0.01))
_RUNS: dict = {}


def seam_run(engine, seam, size, tmp_path_factory):
    """Run one grain on ``engine`` from ``seam`` (the largest or smallest grain), once;
    returns (scene, model, funnel, collar, start, radius, frames, stage steps, screen
    text)."""
    key = (engine, seam, size)
    if key in _RUNS:
        return _RUNS[key]
    directory = tmp_path_factory.mktemp(f"{engine}-{seam}-{size}")
    c = _case(engine)
    model = c.resolve()
    scene, psd = c.scene, model.psd
    walls = scene.walls(psd)
    funnel = walls[0].shape
    collar = walls[2].shape
    r = (psd.d_max if size == "largest" else psd.d_min) / 2
    start = starts(funnel, r)[seam]
    sink, _ = scene.levels(psd)
    above_all = collar.z1 + psd.d_max
    plan = Plan(box=scene.box(psd, collar.z1), packing=Packing(np.array([start]),
                                                                 np.array([r]), psd),
                walls=walls,
                stages=(Stage("fill", End("time", CLOSED / 2)),
                        Stage("strike", End("time", CLOSED / 2), (StrikeOff(above_all),)),
                        Stage("discharge", End("drained", 1.0, 0.5, scene.rest_speed,
                                               sink=sink))),
                t0_stage="fill", dump_columns=COLUMNS, lost_limit=None,
                script=scene.script)
    # The build's own calibrated damping: LAMMPS 2025's viscoelastic input of 0.2 would
    # leave the grain bouncing.
    text, steps = run_plan(c, model, plan, directory)
    frames = read_frames(directory / "frames.dump")
    final = read_frames(directory / "final.dump")[-1]
    if final.step > frames[-1].step:
        frames.append(final)
    _RUNS[key] = (scene, model, funnel, collar, start, r, frames, steps, text)
    return _RUNS[key]


@pytest.fixture(params=ENGINES)
def engine(request):
    return request.param


@pytest.fixture(params=SEAMS)
def run(request, engine, tmp_path_factory, monkeypatch):
    monkeypatch.setenv("DEM_ORCH_MESHES", str(tmp_path_factory.getbasetemp() / "meshes"))
    return {size: seam_run(engine, request.param, size, tmp_path_factory)
            for size in ("largest", "smallest")}


def _inside(funnel, collar, frame):
    """(inside the funnel or collar, distance (m) from the centre to the nearest wall face)
    of the one grain of ``frame``, the gate counted while it stands."""
    x, y, z = (frame[k][0] for k in ("x", "y", "z"))
    wo, wt = funnel.outlet_width / 2, funnel.top_width / 2
    zo = funnel.z0 + funnel.outlet_height
    column = SlotColumn(((funnel.z0, zo, wo, wo), (zo, funnel.z1, wo, wt),
                         (funnel.z1, collar.z1, wt, wt)), funnel.depth)
    xs, zs = np.array([x]), np.array([z])
    inside = abs(x) <= column.half_width_at(zs)[0] and abs(y) <= funnel.depth / 2
    gap = min(column.wall_distance(xs, zs)[0], funnel.depth / 2 - abs(y))
    return inside, gap


def test_the_deck_builds_the_funnel_without_a_union(run, engine):
    _, _, _, _, _, _, _, _, text = run["largest"]
    assert "ERROR" not in text
    if engine == "lammps":
        assert "union" not in text and "intersect" not in text


def test_no_grain_passes_into_a_wall(run):
    for size, (scene, model, funnel, collar, start, r, frames, steps, _) in run.items():
        gate_gone = steps[("start", "discharge")]
        for f in frames:
            z = f["z"][0]
            if z < funnel.z0 + r:
                # On the gate, or below the outlet's mouth once it is gone.
                if f.step <= gate_gone:
                    assert z >= funnel.z0 + r * (1 - OVERLAP), (size, f.step, z)
                continue
            inside, gap = _inside(funnel, collar, f)
            assert inside, (size, f.step)
            assert gap >= r * (1 - OVERLAP), (size, f.step, gap / r)


def test_every_grain_touches_the_walls_it_is_meant_to_test(run):
    """Against a grain that never reaches its seam the other tests would prove nothing."""
    for size, (scene, model, funnel, collar, start, r, frames, steps, _) in run.items():
        gaps = [_inside(funnel, collar, f)[1] for f in frames if f["z"][0] >= funnel.z0 + r]
        assert min(gaps) < r, size


#: (engine, grain) that adhesive wall contacts may hold on the walls (see above)
HELD_BY_COHESION = {("liggghts", "smallest")}


def _walls_touched(funnel, collar, frame, r):
    """How many of the faces (the x walls, the front or back wall) the grain touches."""
    x, y, z = (frame[k][0] for k in ("x", "y", "z"))
    wo, wt = funnel.outlet_width / 2, funnel.top_width / 2
    zo = funnel.z0 + funnel.outlet_height
    column = SlotColumn(((funnel.z0, zo, wo, wo), (zo, funnel.z1, wo, wt),
                         (funnel.z1, collar.z1, wt, wt)), funnel.depth)
    gaps = (column.wall_distance(np.array([x]), np.array([z]))[0], funnel.depth / 2 - abs(y))
    return sum(g < r * (1 + OVERLAP) for g in gaps)


def _closed_frame(frames, steps):
    """The last frame before the gate is removed."""
    return [f for f in frames if f.step <= steps[("start", "discharge")]][-1]


def test_grain_passes_the_seam_and_rests_on_the_closed_gate(run, engine):
    for size, (scene, model, funnel, collar, start, r, frames, steps, _) in run.items():
        f = _closed_frame(frames, steps)
        x, y, z = (f[k][0] for k in ("x", "y", "z"))
        speed = math.sqrt(sum(f[k][0] ** 2 for k in ("vx", "vy", "vz")))
        assert speed < 1e-3, size
        if (engine, size) in HELD_BY_COHESION and z > funnel.z0 + r * (1 + OVERLAP):
            assert _walls_touched(funnel, collar, f, r) >= 1, (size, "held off the walls")
            continue
        assert z == pytest.approx(funnel.z0 + r, abs=OVERLAP * r), size
        assert abs(x) < funnel.outlet_width / 2 and abs(y) < funnel.depth / 2, size


def test_grain_gains_no_energy_at_a_seam(run):
    """Translational kinetic energy never exceeds the potential energy released since the
    start (friction, damping and the spin only take from it)."""
    for size, (scene, model, funnel, collar, start, r, frames, steps, _) in run.items():
        opened = steps[("start", "discharge")]
        for f in frames:
            if f.step > opened:
                break
            v2 = sum(f[k][0] ** 2 for k in ("vx", "vy", "vz"))
            drop = start[2] - f["z"][0]
            # Allowance: the wall's adhesion pulls a resting grain in by a Hertz overlap.
            assert v2 / 2 <= 9.81 * (drop + OVERLAP * r), (size, f.step, v2, drop)


def test_grain_falls_out_once_the_gate_is_gone_and_is_in_the_last_frame(run, engine):
    for size, (scene, model, funnel, collar, start, r, frames, steps, _) in run.items():
        last = frames[-1]
        # The drained rule ended the stage before its cap (the grain gone, or at rest where
        # the walls hold it), and had not yet deleted the grain that crossed the sink.
        assert steps[("end", "discharge")] - steps[("start", "discharge")] < \
            model.cap_steps(1.0), size
        assert len(last) == 1, size
        held = _closed_frame(frames, steps)["z"][0] > funnel.z0 + r * (1 + OVERLAP)
        if held:
            assert (engine, size) in HELD_BY_COHESION
            assert last["z"][0] == pytest.approx(_closed_frame(frames, steps)["z"][0],
                                                 abs=OVERLAP * r), size
            continue
        sink, _ = scene.levels(model.psd)
        assert last["z"][0] < sink < funnel.z0 - r, size
