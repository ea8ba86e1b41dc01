"""The V-funnel scene without an engine: the standards' geometry and its parameters, the size
scales it admits, bad input refused in one line before any engine runs, the plan (walls,
stages, sink, box, packing), the convex solids LAMMPS builds it of, its meshes, the decks of
both engines, and the metrics on synthetic discharges with known answers."""

import math
import re
import shutil
from dataclasses import replace
from datetime import date
from functools import lru_cache
from types import SimpleNamespace

import numpy as np
import pytest

from dem_orch import meshes
from dem_orch import physics as ph
from dem_orch.case import Case
from dem_orch.dumps import Frame
from dem_orch.engines.base import Resume
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.errors import InputError
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.packing import SlotColumn
from dem_orch.paths import CASES
from dem_orch.scenes import load_scene
from dem_orch.scenes.base import End
from dem_orch.scenes.vfunnel import STANDARDS, VFunnelAnalysis, blockage
from dem_orch.shapes import Gate, RectTube, VFunnel

pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")

SCENE_FILE = (CASES / "scenes" / "vfunnel.toml").read_text()
DAMPING = {"pp": 0.12, "pw": 0.2}


# --- geometry and parameters ---------------------------------------------------------

def test_jsce_funnel_by_default_and_en_as_a_variant():
    s = load_scene("vfunnel")
    assert s.standard == "jsce"
    assert (s.top_width, s.taper_height, s.outlet_width, s.outlet_height, s.depth) == \
        pytest.approx((0.490, 0.425, 0.065, 0.150, 0.075))
    assert s.funnel_volume == pytest.approx(9.58e-3, abs=0.01e-3)
    en = load_scene("vfunnel", standard="en")
    assert (en.top_width, en.taper_height) == pytest.approx((0.515, 0.450))
    assert en.funnel_volume == pytest.approx(10.52e-3, abs=0.01e-3)
    # Both standards slope their walls 1:2 (26.57° from vertical) and fill to the top.
    for sc in (s, en):
        assert (sc.top_width - sc.outlet_width) / 2 / sc.taper_height == pytest.approx(0.5)
        assert sc.fill_level == pytest.approx(sc.outlet_height + sc.taper_height)


def test_every_dimension_is_a_parameter(tmp_path):
    s = load_scene("vfunnel", top_width=0.5, outlet_height=0.12, depth=0.08, fill_level=0.4)
    assert (s.top_width, s.outlet_height, s.depth, s.fill_level) == (0.5, 0.12, 0.08, 0.4)
    assert s.taper_height == STANDARDS["jsce"]["taper_height"]
    path = tmp_path / "wide.toml"
    path.write_text(SCENE_FILE.replace('standard = "jsce"',
                                       'standard = "en"\noutlet_width = 0.07'))
    w = load_scene("wide", path)
    assert (w.top_width, w.outlet_width) == (0.515, 0.07)


@pytest.mark.parametrize("old, new, words", [
    ('standard = "jsce"', 'standard = "astm"', ['standard = \'astm\'', '"jsce" or "en"']),
    ("gate_width = 0.085", "gate_width = 0.085\ncolour = 1", ["unknown keys", "colour"]),
    ("sink_diameters = 3.0", "", ["[discharge] is missing sink_diameters"]),
    ("[metrics]", "[metricz]", ["unknown sections"]),
])
def test_bad_scene_files_are_refused(tmp_path, old, new, words):
    assert old in SCENE_FILE
    path = tmp_path / "bad.toml"
    path.write_text(SCENE_FILE.replace(old, new, 1))
    with pytest.raises(InputError) as err:
        load_scene("bad", path)
    for w in words:
        assert w in str(err.value)


@pytest.mark.parametrize("override, words", [
    ({"gate_width": 0.6}, ["gate (0.6 m) is wider than the funnel (0.49 m", "gate_width <="]),
    ({"gate_width": 0.05}, ["gate_width = 0.05", "close the outlet"]),
    ({"fill_level": 0.7}, ["0.575 m high", "cannot hold a fill", "fill_level <= 0.575"]),
    ({"top_width": 0.06}, ["top_width = 0.06", "> outlet_width"]),
    ({"overfill": 0.9}, ["overfill = 0.9", ">= 1"]),
    ({"steady_low": 0.9}, ["steady_low = 0.9", "< steady_high"]),
    ({"depth": -0.075}, ["depth = -0.075", "positive"]),
])
def test_impossible_funnels_are_refused_in_one_line(override, words):
    with pytest.raises(InputError) as err:
        load_scene("vfunnel", **override)
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


# --- admitted size scales -----------------------------------------------------------------

def _model(scene, scale):
    psd = load_psd()
    return SimpleNamespace(psd=psd.scaled(scale), case=SimpleNamespace(
        psd=psd, seed=1, fidelity=SimpleNamespace(size_scale=scale)))


def test_largest_size_scale_keeps_five_grains_across_the_outlet():
    s = load_scene("vfunnel")
    d_max = load_psd().d_max
    assert s.largest_size_scale(d_max) == pytest.approx(0.065 / (5 * 0.010))
    # The real grains leave 6.5 across the 65 mm outlet; ×2 would leave 3.25.
    assert s.outlet_side / d_max == pytest.approx(6.5)


@pytest.mark.parametrize("scene, ok, refused, limit", [
    ("vfunnel", (1.0, 1.3), (1.5, 2.0), "size_scale <= 1.3"),
    ("vfunnel_small", (1.0, 2.0), (2.5,), "size_scale <= 2"),
])
def test_coarse_grains_are_refused_in_one_line_naming_the_limit(scene, ok, refused, limit):
    s = load_scene(scene)
    for scale in ok:
        s.check(_model(s, scale))
    for scale in refused:
        with pytest.raises(InputError) as err:
            s.check(_model(s, scale))
        msg = str(err.value)
        assert "\n" not in msg and limit in msg and "arch" in msg, msg


@pytest.mark.parametrize("outlet, words", [
    (0.008, ["outlet is smaller than the largest grain (10 mm)", "at least 50 mm"]),
    (0.040, ["only 4.00 largest grains wide even at real size", "at least 50 mm"]),
])
def test_an_outlet_too_small_for_the_real_grains_is_refused(outlet, words):
    s = load_scene("vfunnel", outlet_width=outlet, gate_width=0.085)
    with pytest.raises(InputError) as err:
        s.check(_model(s, 1.0))
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


def test_the_plan_refuses_before_placing_grains():
    s = load_scene("vfunnel")
    with pytest.raises(InputError, match="size_scale <= 1.3"):
        s.plan(_model(s, 2.0))


# --- bad input at the command line: one line, no engine -------------------------------

def _fake_profile(engine="lammps", executable="/usr/bin/lmp"):
    return EngineProfile("lammps", executable, "29 Sep 2021 - Update 2", date(2021, 9, 29),
                         {}, CAPABILITIES["lammps"][0][1])


@pytest.mark.parametrize("args, words", [
    (["--set", "scene.gate_width=0.6"], ["is wider than the funnel"]),
    (["--set", "scene.fill_level=0.7"], ["cannot hold a fill"]),
    (["--set", "scene.outlet_width=0.008"], ["smaller than the largest grain"]),
    (["--fidelity", "default", "--size-scale", "2"], ["size_scale 2", "use size_scale <= 1.3"]),
])
def test_bad_input_never_reaches_an_engine(args, words, tmp_path, capsys, monkeypatch):
    from dem_orch import engines, run
    from dem_orch.cli import main

    def no_engine(*a, **k):
        raise AssertionError("an engine was started")
    monkeypatch.setattr(engines, "detect", lambda *a, **k: _fake_profile())
    monkeypatch.setattr(run, "run_engine", no_engine)
    monkeypatch.setattr(run, "calibrate_case", no_engine)
    monkeypatch.setattr(shutil, "which", lambda *a, **k: None)
    with pytest.raises(SystemExit) as exit_:
        main(["run", "--scene", "vfunnel", "--mix", "B1", "--fidelity", "real",
              "--out", str(tmp_path), *args])
    assert exit_.value.code not in (0, None)
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("dem-run: error: ")
    for w in words:
        assert w in line, (w, line)
    assert not list(tmp_path.glob("*/calibration.json"))


# --- the plan ------------------------------------------------------------------------------

def case(scene="vfunnel_small", engine="lammps", seed=1, preset="test"):
    m = load_materials()
    if engine == "lammps":
        prof = _fake_profile()
    else:
        cap = replace(CAPABILITIES["liggghts"][-1][1], cohesion=("sjkr",), rolling=("epsd2",),
                      mesh_walls=True)
        prof = EngineProfile("liggghts", "/usr/bin/liggghts", "LIGGGHTS-PUBLIC 3.8.0", None,
                             {}, cap)
    return Case(mix=load_mix("B1"), scene=load_scene(scene), fidelity=load_preset(preset),
                profile=prof, glass=m["glass"], steel=m["steel"], psd=load_psd(), seed=seed)


@lru_cache(maxsize=None)
def _plan(scene="vfunnel_small", seed=1):
    c = case(scene, seed=seed)
    return c.scene.plan(c.resolve())


def test_walls_stages_and_sink():
    c = case()
    model, plan, s = c.resolve(), _plan(), c.scene
    walls = {w.name: w for w in plan.walls}
    funnel, gate, collar = walls["funnel"].shape, walls["gate"].shape, walls["collar"].shape
    assert isinstance(funnel, VFunnel) and walls["funnel"].removed_after is None
    assert isinstance(gate, Gate) and walls["gate"].removed_after == "strike"
    assert isinstance(collar, RectTube) and walls["collar"].removed_after == "fill"
    d = model.psd.d_max
    # The gate closes the mouth, under the front and back walls' feet; the collar stands on
    # the funnel's top, at least one largest grain high.
    assert gate.z == funnel.z0 and gate.width >= s.outlet_width
    assert gate.depth == pytest.approx(s.depth + 2 * s.wall_thickness)
    assert collar.z0 == pytest.approx(funnel.z1) and collar.z1 - collar.z0 >= d
    assert [st.name for st in plan.stages] == ["fill", "strike", "discharge"]
    assert plan.t0_stage == "discharge" and plan.lost_limit is None
    fill, strike, discharge = plan.stages
    assert fill.end.rule == "rest" and strike.end.rule == "time"
    assert strike.actions[0].level == pytest.approx(funnel.z0 + s.fill_level)
    assert discharge.end.rule == "drained" and discharge.end.cap == s.discharge_max_time
    assert discharge.end.sink == pytest.approx(funnel.z0 - s.sink_diameters * d)
    # Below the sink the box holds a grain's fall, for one check interval, from the top of
    # the fill: the last grains are still there when the stage ends.
    v = math.sqrt(2 * ph.G_EARTH * (funnel.z0 + s.fill_level + d - discharge.end.sink))
    dt = s.check_interval
    assert discharge.end.sink - plan.box[0][2] >= v * dt + ph.G_EARTH * dt ** 2 / 2 + d
    assert plan.box[0][2] == pytest.approx(-d)
    assert plan.box[1][2] > collar.z1


def test_packing_fills_the_funnel_and_collar_by_volume():
    c = case()
    model, plan, s = c.resolve(), _plan(), c.scene
    column, solid = s.filling_column(model.psd)
    p = plan.packing
    assert solid == pytest.approx(s.fill_volume * s.settled_packing * s.overfill)
    vol = float(np.sum(4 / 3 * math.pi * p.radii ** 3))
    assert vol == pytest.approx(solid, rel=0.03)
    x, y, z = p.positions.T
    # Inside, clear of every wall and of the gate, and of each other.
    assert (np.abs(x) < column.half_width_at(z)).all()
    assert (column.wall_distance(x, z) >= p.radii).all()
    assert (np.abs(y) <= s.depth / 2 - p.radii).all()
    assert (z >= column.z_bottom + p.radii).all()
    from scipy.spatial import cKDTree
    pairs = cKDTree(p.positions).query_pairs(2 * p.radii.max(), output_type="ndarray")
    gaps = np.linalg.norm(p.positions[pairs[:, 0]] - p.positions[pairs[:, 1]], axis=1)
    assert (gaps >= p.radii[pairs[:, 0]] + p.radii[pairs[:, 1]]).all()
    for want, got in zip(model.psd.volume_fractions, p.volume_fractions()):
        assert got == pytest.approx(want, abs=0.03)


def test_slot_column_volume_and_levels():
    col = SlotColumn(((0.0, 0.1, 0.02, 0.02), (0.1, 0.3, 0.02, 0.12), (0.3, 0.4, 0.12, 0.12)),
                     0.05)
    assert col.volume() == pytest.approx(0.05 * (0.1 * 0.04 + 0.2 * 0.14 + 0.1 * 0.24))
    assert col.volume_below(0.1) == pytest.approx(0.05 * 0.004)
    assert col.level_of(col.volume_below(0.2)) == pytest.approx(0.2)
    assert col.level_of(col.volume() + 0.05 * 0.24 * 0.1) == pytest.approx(0.5)
    # The nearest wall of a point just above the bend is the bend's corner, not its slope
    # continued into the outlet.
    assert col.wall_distance(np.array([0.0]), np.array([0.1]))[0] == pytest.approx(0.02)
    x = np.array([0.015])
    assert col.wall_distance(x, np.array([0.05]))[0] == pytest.approx(0.005)


def test_uniform_random_placement_is_uniform_in_volume():
    """Candidates are drawn uniformly in volume (the narrow outlet gets no more per litre
    than the wide collar)."""
    col = SlotColumn(((0.0, 0.1, 0.02, 0.02), (0.1, 0.3, 0.02, 0.12)), 0.05)
    rng = np.random.default_rng(3)
    pts = np.vstack([col.candidates(rng, 1e-4, 0.0, 4000) for _ in range(50)])
    low = (pts[:, 2] < 0.1).mean()
    assert low == pytest.approx(col.volume_below(0.1) / col.volume(), abs=0.01)


# --- the LAMMPS construction: convex solids without gaps --------------------------------

def _in_slab(s, p, inset=0.0):
    """Whether point ``p`` lies inside solid ``s`` by more than ``inset`` (m)."""
    x, y, z = p
    (x0, y0, z0), (x1, y1, z1) = s.lo, s.hi
    if not (z0 + inset <= z <= z1 - inset and y0 + inset <= y <= y1 - inset):
        return False
    shift = s.lean * (z - z0) / (z1 - z0)
    cos = (z1 - z0) / math.hypot(z1 - z0, s.lean)
    return x0 + shift + inset / cos <= x <= x1 + shift - inset / cos


def test_the_solids_leave_the_inside_free_and_the_steel_without_gaps():
    f = VFunnel(0.49, 0.425, 0.065, 0.15, 0.075, 0.3, 0.01)
    solids = f.solids
    assert len(solids) == 6 and sum(s.lean != 0 for s in solids) == 2
    rng = np.random.default_rng(1)
    wo, wt, hd = f.outlet_width / 2, f.top_width / 2, f.depth / 2
    zo = f.z0 + f.outlet_height
    col = SlotColumn(((f.z0, zo, wo, wo), (zo, f.z1, wo, wt)), f.depth)
    # Inside the funnel: no solid reaches in.
    pts = np.column_stack([rng.uniform(-wt, wt, 20000), rng.uniform(-hd, hd, 20000),
                           rng.uniform(f.z0, f.z1, 20000)])
    inside = pts[np.abs(pts[:, 0]) < col.half_width_at(pts[:, 2]) - 1e-6]
    assert not any(_in_slab(s, p) for p in inside[:3000] for s in solids)
    # Just behind every inner face (half the thickness): steel, so a grain pressed through a
    # face meets more steel, never a gap between two solids.
    t = f.thickness / 2
    cos_a = f.taper_height / f.slant
    for _ in range(3000):
        z = rng.uniform(f.z0 + 1e-4, f.z1 - 1e-4)
        y = rng.uniform(-hd, hd)
        side = rng.choice([-1, 1])
        w = col.half_width_at(np.array([z]))[0]
        behind_x = (side * (w + t / (cos_a if z > zo else 1.0)), y, z)
        x = rng.uniform(-w, w)
        behind_y = (x, side * (hd + t), z)
        for p in (behind_x, behind_y):
            assert any(_in_slab(s, p) for s in solids), p


def test_tube_and_gate_solids():
    tube = RectTube(0.49, 0.075, 0.875, 1.2, 0.01)
    assert len(tube.solids) == 4
    assert not any(_in_slab(s, (0.244, 0.037, 1.0)) for s in tube.solids)
    assert any(_in_slab(s, (0.25, 0.04, 1.0)) for s in tube.solids)   # the closed corner
    (g,) = Gate(0.085, 0.095, 0.3, 0.01).solids
    assert g.hi[2] == 0.3 and g.lo[2] == pytest.approx(0.29)


# --- meshes (LIGGGHTS) ----------------------------------------------------------------------

SHAPES = {"funnel": VFunnel(0.49, 0.425, 0.065, 0.15, 0.075, 0.3, 0.01),
          "collar": RectTube(0.49, 0.075, 0.875, 1.2, 0.01),
          "gate": Gate(0.085, 0.095, 0.3, 0.01)}


@pytest.mark.parametrize("name, triangles", [("funnel", 16), ("collar", 8), ("gate", 2)])
def test_flat_walls_mesh_exactly_and_pass_the_check(name, triangles, tmp_path):
    shape = SHAPES[name]
    paths = {size: meshes.mesh_shape(shape, size, tmp_path, name) for size in (0.01, 0.02)}
    # Exact polygons: one file whatever the mesh_size, the area and box to rounding.
    assert paths[0.01] == paths[0.02]
    report = meshes.check_stl(paths[0.01], shape.area, shape.bbox)
    assert report.triangles == triangles
    assert report.area == pytest.approx(shape.area, rel=1e-9)


def test_funnel_mesh_is_one_conforming_surface_with_normals_inward():
    points, tri = meshes.mesh_vfunnel(SHAPES["funnel"])
    edges = {}
    for t in tri:
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            edges.setdefault(tuple(sorted((a, b))), 0)
            edges[tuple(sorted((a, b)))] += 1
    assert max(edges.values()) == 2
    # The open edges are the top rim and the outlet's mouth: 4 + 4 of them, all horizontal.
    open_edges = [e for e, n in edges.items() if n == 1]
    assert len(open_edges) == 8
    f = SHAPES["funnel"]
    assert {round(points[a][2], 9) for e in open_edges for a in e} == {f.z0, f.z1}
    p = points[tri]
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    centre = p.mean(axis=1)
    assert (np.einsum("ij,ij->i", normals, -centre * [1, 1, 0]) > 0).all()


def test_an_edited_funnel_mesh_in_the_cache_is_refused(tmp_path):
    shape = SHAPES["funnel"]
    path = meshes.mesh_shape(shape, 0.02, tmp_path, "funnel")
    lines = path.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.split()[:1] == ["vertex"])
    lines[i] = "vertex 0.9 0 0.3"            # one corner dragged 0.65 m off the funnel
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="funnel.*(bounding box|area)"):
        meshes.mesh_shape(shape, 0.02, tmp_path, "funnel")


# --- decks -------------------------------------------------------------------------------

def _deck(engine, resume=None):
    c = case(engine=engine)
    return c.template.render(_plan(), c.resolve(), DAMPING, resume).text


def test_lammps_deck_builds_each_solid_as_its_own_region_and_fix():
    text = _deck("lammps")
    plan = _plan()
    assert "union" not in text and "intersect" not in text
    for w in plan.walls:
        for k, s in enumerate(w.shape.solids, start=1):
            kind = "prism" if s.lean else "block"
            assert re.search(rf"^region\s+r_{w.name}_{k} {kind} .* side out units box$", text,
                             re.M), (w.name, k)
            assert re.search(rf"^fix\s+{w.name}_{k} all wall/gran/region granular .* region "
                             rf"r_{w.name}_{k}$", text, re.M), (w.name, k)
    prism = re.search(r"^region\s+r_funnel_3 prism (.*) side out", text, re.M).group(1).split()
    s = plan.walls[0].shape.solids[2]
    assert [float(v) for v in prism] == pytest.approx([*s.lo[:1], *s.hi[:1], s.lo[1], s.hi[1],
                                                       s.lo[2], s.hi[2], 0, s.lean, 0])
    strike = text.index("DEMORCH_STAGE_START strike")
    discharge = text.index("DEMORCH_STAGE_START discharge")
    assert all(strike < text.index(f"unfix           collar_{k}") < discharge
               for k in range(1, 5))
    assert discharge < text.index("unfix           gate_1")


@pytest.mark.parametrize("engine", ["lammps", "liggghts"])
def test_drained_stage_loops_checks_then_deletes_below_the_sink(engine, mesh_cache):
    text = _deck(engine)
    plan = _plan()
    end = plan.stage("discharge").end
    body = text[text.index("DEMORCH_STAGE_START discharge"):
                text.index("DEMORCH_STAGE_END discharge")]
    sink = f"{end.sink:.10g}"
    assert f"region          held_discharge block INF INF INF INF {sink} INF units box" in body
    assert f"region          gone_discharge block INF INF INF INF INF {sink} units box" in body
    assert (f'count(all,held_discharge) == 0 || ((step-v_s_discharge)*dt > '
            f'{end.min_time:g} && v_vrms < {end.speed:g})') in body
    lines = [line.split()[0] for line in body.splitlines() if line.strip()]
    i = lines.index("label")
    assert lines[i:i + 7] == ["label", "if", "run", "if", "delete_atoms", "jump", "label"]
    run = next(line for line in body.splitlines() if line.startswith("run "))
    assert "pre no" not in run and "post no" in run
    assert "delete_atoms    region gone_discharge compress no" in body


@pytest.mark.parametrize("engine", ["lammps", "liggghts"])
def test_a_resumed_discharge_defines_its_sink_again(engine, mesh_cache):
    starts = {"fill": 0, "strike": 7000, "discharge": 9000}
    text = _deck(engine, Resume("restart-discharge.12000.restart", "discharge", 12000, starts))
    assert "region          held_discharge" in text
    assert "variable        s_discharge equal 9000" in text
    # The gate went before the discharge: it is neither built again nor removed again.
    assert not re.search(r"^(fix|unfix)\s+gate", text, re.M)


def test_liggghts_deck_holds_funnel_gate_and_collar_meshes(mesh_cache):
    text = _deck("liggghts")
    # The models' settings close each wall line (after the meshes, as LIGGGHTS reads them).
    assert "meshes funnel gate collar tangential_reduce on\n" in text
    assert "meshes funnel gate tangential_reduce on\n" in text
    assert "meshes funnel tangential_reduce on\n" in text
    c = case(engine="liggghts")
    files = c.template.wall_files(_plan(), c.resolve())
    assert set(files) == {"funnel", "gate", "collar"}
    assert meshes.check_stl(files["funnel"]).triangles == 16


# --- the end rule ------------------------------------------------------------------------

def test_a_drained_stage_needs_its_sink_and_only_it_takes_one():
    End("drained", 1.0, sink=0.1)
    with pytest.raises(InputError, match="drained stage needs the sink"):
        End("drained", 1.0)
    with pytest.raises(InputError, match="no other rule takes one"):
        End("rest", 1.0, sink=0.1)


# --- metrics on synthetic discharges ---------------------------------------------------------

R = 0.004          # grain radius, m
RHO = 2500.0       # kg/m³
M = ph.sphere_mass(R, RHO)
WO, HD = 0.05, 0.05


#: the outlet's area (m²) and the share of it one grain of radius R hides
OUTLET = 4 * WO * HD
ONE = math.pi * R ** 2 / OUTLET


def _analysis(hold=1.0, clear=ONE / 2):
    """The metrics with the outlet clear only when no grain is over it (``clear`` below one
    grain's share), unless told otherwise."""
    return VFunnelAnalysis(z_exit=0.0, outlet_width=2 * WO, depth=2 * HD, density=RHO,
                           funnel_volume=1e-3, fill_volume=1e-3, blockage_time=hold,
                           clear_share=clear)


def _frames(leave, times, held=(), radius=R):
    """Frames at ``times``: grain k over the outlet (in its column) until ``leave[k]`` s,
    then below the mouth (or deleted after 0.2 s more); ``held`` grains (x, radius) stay
    above the mouth for good (in the column where |x| < WO)."""
    frames = []
    for t in times:
        xs, zs, rs = [], [], []
        for k, tk in enumerate(leave):
            if t >= tk + 0.2:
                continue                      # deleted below the sink
            xs.append(0.0)
            zs.append(0.1 + 0.01 * k if t < tk else -0.05)
            rs.append(radius)
        for x, r in held:
            xs.append(x)
            zs.append(0.2)
            rs.append(r)
        n = len(xs)
        frames.append((t, Frame(0, np.zeros((3, 2)),
                                {"x": np.array(xs), "y": np.zeros(n), "z": np.array(zs),
                                 "radius": np.array(rs), "vz": np.zeros(n)})))
    return frames


TIMES = np.round(np.arange(0, 1.5001, 0.05), 10)
#: 100 grains, one every 10 ms from 5 ms: 5 between two frames, the last at 0.995 s
STEADY = [0.01 * k + 0.005 for k in range(100)]


def test_a_steady_discharge():
    curve, res = _analysis().run(_frames(STEADY, TIMES))
    assert curve["discharged"].iloc[4] == pytest.approx(0.2)
    assert curve["discharged"].is_monotonic_increasing
    assert curve["hidden"].iloc[0] == pytest.approx(100 * ONE)
    assert res["t_v"] == pytest.approx(1.0) and res["t_v_all"] == pytest.approx(1.0)
    assert res["t_v_column_empty"] == pytest.approx(1.0)
    # 95 % at 0.95 s, 100 % at 1.0 s: 99 % interpolated at 0.99 s.
    assert res["t_v_99"] == pytest.approx(0.99)
    assert res["flow_rate"] == pytest.approx(100 * M)       # kg/s: 100 grains a second
    assert res["fill_mass"] == pytest.approx(100 * M) and res["fill_grains"] == 100
    assert res["blockage"] is None and res["blocked_at"] is None
    assert res["flow_time"] == pytest.approx(1.5)


def test_grains_held_on_the_sloped_walls_delay_only_the_last_grain():
    # Three small grains stay on a sloped wall outside the outlet's column.
    held = [(0.08, R / 3)] * 3
    curve, res = _analysis().run(_frames(STEADY, TIMES, held))
    residue = 3 * ph.sphere_mass(R / 3, RHO)
    share = residue / (100 * M + residue)
    assert res["t_v"] == pytest.approx(1.0)                 # the outlet is clear
    assert res["t_v_all"] is None                           # the last grain never goes
    # 99 % of the filled mass: a little later than without the residue.
    target = 0.99 / (1 - share)
    assert res["t_v_99"] == pytest.approx(0.95 + 0.05 * (target - 0.95) / 0.05)
    assert res["blockage"] is None
    assert curve["discharged"].iloc[-1] == pytest.approx(1 - share)


def test_a_residue_over_one_percent_leaves_t_v_99_unreached():
    held = [(0.08, R)] * 2
    _, res = _analysis().run(_frames(STEADY, TIMES, held))
    assert res["t_v"] == pytest.approx(1.0) and res["t_v_99"] is None


def test_an_arch_over_the_outlet_is_a_blockage_with_its_retained_mass():
    # 30 grains leave, then none for the rest of the run while 70 stand over the outlet.
    leave = STEADY[:30] + [math.inf] * 70
    times = np.round(np.arange(0, 2.0001, 0.05), 10)
    _, res = _analysis(hold=1.0).run(_frames(leave, times))
    assert res["blockage"] == pytest.approx(70 * M)
    assert res["blocked_at"] == pytest.approx(0.30)
    assert res["t_v"] is None and res["t_v_99"] is None and res["t_v_all"] is None


def test_a_run_that_ends_at_rest_over_the_outlet_is_blocked_however_short():
    leave = STEADY[:30] + [math.inf] * 70
    times = np.round(np.arange(0, 0.6001, 0.05), 10)
    _, res = _analysis(hold=1.0).run(_frames(leave, times))
    assert res["blockage"] == pytest.approx(70 * M)


def test_a_pause_shorter_than_the_blockage_time_is_no_blockage():
    # The flow stops for 0.5 s after 30 grains, then resumes.
    leave = STEADY[:30] + [t + 0.5 for t in STEADY[30:]]
    times = np.round(np.arange(0, 2.0001, 0.05), 10)
    _, res = _analysis(hold=1.0).run(_frames(leave, times))
    assert res["blockage"] is None
    assert res["t_v"] == pytest.approx(1.5) and res["t_v_all"] == pytest.approx(1.5)
    # The pause lies inside the fitted window, so it lowers the steady rate.
    assert res["flow_rate"] < 100 * M


def test_grains_held_in_the_outlets_corners_leave_it_clear():
    """A few grains clinging in the outlet's corners for good hide a few per cent of it:
    the outlet is clear (one sees through it), the strict reading never is, and it is a
    residue, not a blockage."""
    corner = [(WO - R, R)] * 4           # in the column, against its wall
    curve, res = _analysis(clear=0.1).run(_frames(STEADY, TIMES, corner))
    assert 4 * ONE < 0.1
    assert res["blockage"] is None
    assert res["t_v_column_empty"] is None and res["t_v_all"] is None
    # Clear once fewer than 0.1 / ONE - 4 of the flowing grains are left over the outlet.
    left = math.ceil(0.1 / ONE - 4) - 1
    assert res["t_v"] == pytest.approx(next(t for t in TIMES
                                            if sum(tk > t for tk in STEADY) <= left))
    assert curve["hidden"].iloc[-1] == pytest.approx(4 * ONE)


def test_blockage_of_counts():
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    covered = np.array([True] * 5)
    assert blockage(t, np.array([10, 8, 8, 8, 8]), covered, np.arange(5.0), 1.0) == \
        (0.5, 3.0)
    # The outlet clear: the grains left on the walls are a residue, no blockage.
    assert blockage(t, np.array([10, 8, 8, 8, 8]), ~covered, np.arange(5.0),
                    1.0) == (None, None)


def test_the_column_is_the_outlet_projected_up():
    frame = Frame(0, np.zeros((3, 2)), {
        "x": np.array([0.0, 0.049, 0.051, 0.0]), "y": np.array([0.0, 0.04, 0.0, 0.0]),
        "z": np.array([0.1, 0.3, 0.2, -0.01]), "radius": np.full(4, R), "vz": np.zeros(4)})
    a = _analysis()
    a.prepare()
    row = a.per_frame(0.0, frame)
    assert row["grains_in"] == 3 and row["column_grains"] == 2 and row["grains"] == 4
    assert row["hidden"] == pytest.approx(2 * ONE)
    assert row["mass_in"] == pytest.approx(3 * M) and row["discharged"] == 0.0


def test_metric_specs_name_the_study_quantity():
    s = load_scene("vfunnel")
    assert s.spec("t_v").experiment == "t_v"
    assert [m.experiment for m in s.metrics if m.experiment] == ["t_v"]
    assert s.spec("blockage").show(None) == "none"
    assert s.spec("t_v").show(None) == "not reached"
    assert s.spec("fill_packing").show(0.583) == "58.3 %"
    assert s.curve.column == "discharged"


def test_the_snapshot_shows_the_frame_when_half_the_mass_has_left():
    import pandas as pd
    scene = load_scene("vfunnel")
    curve = pd.DataFrame({"t": [0.0, 0.5, 1.0, 1.5, 2.0],
                          "discharged": [0.0, 0.2, 0.45, 0.7, 1.0]})
    assert scene.snapshot_time(curve) == 1.5
    # A blockage that holds more than half: the final, retained state.
    assert scene.snapshot_time(curve.assign(discharged=curve["discharged"] / 3)) is None
    assert load_scene("slump").snapshot_time(curve) is None


def test_the_curve_is_sampled_at_the_scenes_own_times():
    # The small funnel empties in a quarter of a second: its points fall inside the flow.
    assert load_scene("vfunnel_small").curve.times == (0.05, 0.1, 0.15)
    assert load_scene("vfunnel").curve.point_name(0.5) == "discharged_at_0.5s"
    for bad in ((), (2.0, 1.0), (-1.0,), (True,)):
        with pytest.raises(InputError, match="curve_times"):
            load_scene("vfunnel", curve_times=bad)
