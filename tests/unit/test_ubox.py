"""The U-box scene: its standards and parameters, the refusals before any engine, the walls
as convex solids, the fill of the first chamber, the gate's lift, and the level metric on
synthetic beds whose levels are known."""

import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from dem_orch import meshes
from dem_orch.case import Case
from dem_orch.dumps import Frame
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.errors import EngineNotFound, InputError
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.scenes import load_scene
from dem_orch.scenes.ubox import STANDARDS, UBoxAnalysis, level
from dem_orch.shapes import Panel, UBox


def _model(scene, scale):
    psd = load_psd()
    return SimpleNamespace(psd=psd.scaled(scale), case=SimpleNamespace(
        psd=psd, seed=1, fidelity=SimpleNamespace(size_scale=scale)))


def _in(s, p):
    return all(lo <= v <= hi for lo, v, hi in zip(s.lo, p, s.hi))


# --- parameters -------------------------------------------------------------------------

def test_jsce_type_1_by_default_and_the_other_rows_as_variants():
    s = load_scene("ubox")
    assert (s.standard, s.bar_count, s.bar_diameter, s.bar_pitch) == ("jsce1", 5, 0.010, 0.045)
    assert s.clear_gap() == pytest.approx(0.035)
    assert s.fill_level == s.height == 0.680
    # 280 × 200 overall: two 140 mm chambers, 200 deep.
    assert 2 * s.chamber_width == pytest.approx(0.280) and s.depth == 0.200
    two = load_scene("ubox", standard="jsce2")
    assert (two.bar_count, two.bar_diameter) == (3, 0.013)
    assert two.clear_gap() == pytest.approx(0.037)
    assert load_scene("ubox", standard="efnarc").bar_pitch == 0.050
    assert STANDARDS["jsce2"] == STANDARDS["efnarc"]


@pytest.mark.parametrize("override, words", [
    ({"standard": "astm"}, ['standard = \'astm\'', '"jsce1"']),
    ({"bar_count": 6}, ["6 bars of 10 mm at 45 mm centres span 235 mm, more than the 200 mm"]),
    ({"bar_count": 2.5}, ["bar_count = 2.5", "whole number"]),
    ({"bar_pitch": 0.008}, ["bar_pitch = 0.008", "> bar_diameter"]),
    ({"opening_height": 0.7}, ["opening_height = 0.7", "< height (0.68 m)"]),
    ({"fill_level": 0.9}, ["cannot hold a fill to fill_level = 0.9 m", "fill_level <= 0.68"]),
    ({"fill_level": 0.1}, ["fill_level = 0.1", "> opening_height"]),
    ({"gate_speed": 0.0}, ["gate_speed = 0.0", "positive"]),
    ({"depth": "wide"}, ["depth = 'wide'", "positive"]),
    ({"gate_thickness": 0.010}, ["gate_thickness = 0.01", "< partition_thickness"]),
    ({"slice_depth": 0.25}, ["slice_depth = 0.25", "<= depth (0.2 m)"]),
    ({"slice_depth": 0.05}, ["periodic slice of 50 mm", "whole bar pitches (45 mm)"]),
    ({"slice_depth": 0.045, "bar_count": 1}, ["two or more bars"]),
])
def test_impossible_boxes_are_refused_in_one_line(override, words):
    with pytest.raises(InputError) as err:
        load_scene("ubox", **override)
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("scene, ok, refused, limit", [
    ("ubox", (1.0, 1.3, 1.75), (1.8, 2.0), "size_scale <= 1.75"),
    ("ubox_small", (1.0, 2.0, 2.6), (2.7,), "size_scale <= 2.6"),
])
def test_grains_that_wedge_between_the_bars_are_refused_naming_the_limit(scene, ok, refused,
                                                                         limit):
    s = load_scene(scene)
    for scale in ok:
        s.check(_model(s, scale))
    for scale in refused:
        with pytest.raises(InputError) as err:
            s.check(_model(s, scale))
        assert limit in str(err.value) and "between the bars" in str(err.value)


def test_bars_no_real_grain_passes_are_refused():
    s = load_scene("ubox", bar_pitch=0.025)    # 15 mm gaps: 1.5 real grains
    with pytest.raises(InputError, match=r"15 mm gaps, 1\.50 largest grains wide even at real "
                                         r"size \(needs 2\)"):
        s.check(_model(s, 1.0))


# --- walls ------------------------------------------------------------------------------

def test_the_solids_leave_both_chambers_and_the_opening_free():
    box = UBox(0.14, 0.2, 0.68, 0.01, 0.19, 0.0, 0.01)
    assert len(box.solids) == 6
    rng = np.random.default_rng(2)
    n = 5000
    pts = np.column_stack([rng.uniform(-0.145, 0.145, n), rng.uniform(-0.1, 0.1, n),
                           rng.uniform(0.0, 0.68, n)])
    free = pts[(np.abs(pts[:, 0]) > 0.005 + 1e-6) | (pts[:, 2] < 0.19 - 1e-6)]
    assert not any(_in(s, p) for p in free[:2000] for s in box.solids)
    # Steel just behind each face, and in the partition above the opening.
    for p in [(0.0, 0.0, -0.005), (-0.15, 0.0, 0.3), (0.15, 0.0, 0.3), (0.0, 0.105, 0.3),
              (0.0, -0.105, 0.3), (0.0, 0.0, 0.3), (-0.151, 0.101, 0.3)]:
        assert any(_in(s, p) for s in box.solids), p
    assert not any(_in(s, (0.0, 0.0, 0.1)) for s in box.solids)     # under the partition


@pytest.mark.parametrize("shape", [UBox(0.14, 0.2, 0.68, 0.01, 0.19, 0.02, 0.01),
                                   UBox(0.14, 0.045, 0.68, 0.01, 0.19, 0.02, 0.01, False),
                                   Panel((-0.005, -0.1, 0.02), (0.005, 0.1, 0.23))])
def test_flat_walls_mesh_to_their_analytic_area(shape, tmp_path):
    path = meshes.mesh_shape(shape, 0.02, tmp_path)
    report = meshes.check_stl(path, shape.area, shape.bbox)
    assert report.area == pytest.approx(shape.area, rel=1e-9)


def _case(scene="ubox_small", engine="lammps", fidelity=None):
    m = load_materials()
    cap = CAPABILITIES[engine][0][1] if engine == "lammps" else replace(
        CAPABILITIES["liggghts"][-1][1], cohesion=("sjkr",), rolling=("epsd2",),
        mesh_walls=True)
    prof = EngineProfile(engine, f"/usr/bin/{'lmp' if engine == 'lammps' else engine}",
                         "29 Sep 2021 - Update 2" if engine == "lammps" else
                         "LIGGGHTS-PUBLIC 3.8.0", None, {}, cap)
    scene = load_scene(scene) if isinstance(scene, str) else scene
    return Case(mix=load_mix("B1"), scene=scene, fidelity=fidelity or load_preset("test"),
                profile=prof, glass=m["glass"], steel=m["steel"], psd=load_psd(), seed=1)


@pytest.fixture(scope="module")
def planned():
    c = _case()
    model = c.resolve()
    return c, model, c.scene.plan(model)


def test_the_plan_fills_the_first_chamber_and_lifts_the_gate_clear(planned):
    c, model, plan = planned
    s = c.scene
    names = [w.name for w in plan.walls]
    assert names == ["box", "gate", "bars"]
    assert [st.name for st in plan.stages] == ["fill", "strike", "flow"]
    assert plan.t0_stage == "flow"
    gate = plan.walls[1]
    z0 = s.z_floor(model.psd)
    # Lifted from the flow's start until its bottom clears the opening by a largest grain.
    assert gate.motion.stage == "flow" and gate.motion.velocity == (0.0, 0.0, s.gate_speed)
    assert gate.motion.offset(1e9)[2] == pytest.approx(s.opening_height + model.psd.d_max)
    assert gate.shape.lo[2] == z0
    # Every grain in the first chamber, keeping its radius from the walls.
    x, r = plan.packing.positions[:, 0], plan.packing.radii
    lo, hi = s.chamber_x(1)
    assert np.all(x - r >= lo) and np.all(x + r <= hi)
    assert np.all(plan.packing.positions[:, 2] - r >= z0)
    # The bars stand in the opening against the partition's downstream face.
    bars = plan.walls[2].shape
    assert bars.centres[0][0] == pytest.approx(s.half_partition + s.bar_diameter / 2)
    assert (bars.z0, bars.z1) == pytest.approx((z0, z0 + s.opening_height))


def test_lammps_builds_the_box_of_planes_and_the_partition_and_moves_the_gate(planned,
                                                                             mesh_cache):
    c, model, plan = planned
    tpl = c.template
    tpl.supports(plan, c.profile)
    deck = tpl.render(plan, model, {"pp": 0.1, "pw": 0.1}, None)
    text = deck.text
    (box,) = [w.shape for w in plan.walls if w.name == "box"]
    # The floor and the four outer walls are planes at the box's inner faces; only the
    # partition, whose bottom edge grains pass, is a solid.
    planes = re.findall(r"^fix\s+box_\d+ all wall/gran granular .* ([xyz])plane (\S+) (\S+)$",
                        text, re.M)
    assert [a for a, _, _ in planes] == ["z", "x", "y"]
    assert planes[0][2] == "NULL"
    assert [float(v) for _, lo, hi in planes for v in (lo, hi) if v != "NULL"] == \
        pytest.approx([box.z0, -box.half_width, box.half_width, -box.depth / 2, box.depth / 2])
    (partition,) = re.findall(r"^region\s+r_box_\d+ block (.*) side out units box$", text,
                              re.M)
    (solid,) = box.inner_solids
    assert [float(v) for v in partition.split()] == \
        pytest.approx([v for lo_hi in zip(solid.lo, solid.hi) for v in lo_hi])
    assert "region          r_gate_1 block" in text and "move NULL NULL v_dz_gate" in text
    assert "variable        dz_gate equal" in text


def test_a_removed_box_unfixes_each_plane_and_solid_it_made(planned, mesh_cache):
    # No U-box scene removes its box; a plan that did must take away every fix the box made.
    c, model, plan = planned
    walls = tuple(replace(w, removed_after="fill") if w.name == "box" else w
                  for w in plan.walls)
    text = c.template.render(replace(plan, walls=walls), model, {"pp": 0.1, "pw": 0.1},
                             None).text
    made = re.findall(r"^fix\s+(box_\d+)\s", text, re.M)
    gone = re.findall(r"^unfix\s+(box_\d+)$", text, re.M)
    assert len(made) == 4 and sorted(gone) == sorted(made)
    assert text.index("unfix           box_") > text.rindex("fix             box_")


def test_the_lifted_gate_slides_inside_the_partition(planned):
    # Coplanar faces of the gate and the partition would each push a grain touching the
    # partition above the opening: twice the contact's stiffness, friction and cohesion.
    c, model, plan = planned
    gate = plan.walls[1].shape.moved(c.scene.gate_travel(model.psd))
    (partition,) = plan.walls[0].shape.inner_solids
    assert partition.lo[0] < gate.lo[0] < gate.hi[0] < partition.hi[0]
    assert gate.lo[2] >= partition.lo[2]            # lifted clear: wholly inside it
    assert plan.walls[1].shape.hi[2] > partition.lo[2]  # closed: no gap below the partition


def test_liggghts_meshes_every_wall_and_moves_the_gate(mesh_cache):
    lig = _case(engine="liggghts")
    model = lig.resolve()
    plan = lig.scene.plan(model)
    lig.template.supports(plan, lig.profile)
    deck = lig.template.render(plan, model, {"pp": 0.1, "pw": 0.1}, None, mesh_cache)
    text = deck.text
    for name in ("box", "gate", "bars"):
        assert f"fix             {name} all mesh/surface file wall-{name}.stl" in text
        assert f"wall-{name}.stl" in deck.files
    assert "meshes box gate bars" in text
    assert "move/mesh mesh gate linear/variable" in text
    # The gate's mesh: both large faces and the bottom grains pass under, 2 triangles each.
    gate = plan.walls[1].shape
    path = meshes.mesh_shape(gate, 0.01, mesh_cache, "gate")
    report = meshes.check_stl(path, gate.area, gate.bbox)
    assert report.triangles == 6


# --- a periodic slice ------------------------------------------------------------------

@pytest.fixture(scope="module")
def sliced():
    # The standard box's interior bar pitch, 300 mm high to keep the packing small.
    scene = load_scene("ubox", slice_depth=0.045, height=0.3)
    c = _case(scene, fidelity=load_preset("test").replace(size_scale=1.75))
    model = c.resolve()
    return c, model, scene.plan(model)


def test_a_slice_repeats_along_y_with_one_bar_a_pitch_and_no_front_or_back(sliced):
    c, model, plan = sliced
    s = c.scene
    assert plan.periodic == "y" and plan.boundary == "f p f"
    (lo, hi) = plan.box
    assert (lo[1], hi[1]) == pytest.approx((-0.0225, 0.0225))
    box, gate, bars = (w.shape for w in plan.walls)
    assert not box.closed_y and box.depth == pytest.approx(0.045)
    assert [p.axis for p in box.planes] == ["z", "x"]
    # The partition runs through the box's y faces: no edge of it where grains cross them.
    (partition,) = box.inner_solids
    assert partition.lo[1] < lo[1] and partition.hi[1] > hi[1]
    # One bar in the middle of its pitch: its gaps to its images are the row's 35 mm.
    assert bars.centres == (pytest.approx((s.half_partition + 0.005, 0.0)),)
    assert s.clear_gap() == pytest.approx(0.035)
    assert (gate.lo[1], gate.hi[1]) == pytest.approx((-0.0225, 0.0225))
    # The fill is the slice's share of the box's: every grain inside the slice, clear of
    # the faces it repeats across (no grain overlaps another's image).
    y, r = plan.packing.positions[:, 1], plan.packing.radii
    assert np.all(np.abs(y) + r <= 0.0225 + 1e-12)
    whole = load_scene("ubox", height=0.3)
    assert s.filling_column(model.psd)[2] == pytest.approx(
        whole.filling_column(model.psd)[2] * 0.045 / 0.2)
    assert c.scene.analysis(model, plan).depth == pytest.approx(0.045)


def test_lammps_renders_the_slice_periodic_and_the_whole_box_closed(sliced, planned,
                                                                  mesh_cache):
    c, model, plan = sliced
    text = c.template.render(plan, model, {"pp": 0.1, "pw": 0.1}, None).text
    assert "boundary        f p f" in text and "yplane" not in text
    c, model, plan = planned
    text = c.template.render(plan, model, {"pp": 0.1, "pw": 0.1}, None).text
    assert "boundary        f f f" in text and "yplane" in text


def test_liggghts_refuses_a_slice_in_one_line(sliced):
    _, _, plan = sliced
    lig = _case(engine="liggghts")
    with pytest.raises(EngineNotFound, match="periodic box .*--engine lammps") as err:
        lig.template.supports(plan, lig.profile)
    assert "\n" not in str(err.value)


# --- levels -----------------------------------------------------------------------------

def _bed(x_range, depth, r, top, rng):
    """One layer of grains of radius ``r`` over the chamber, their tops at ``top`` (m): a
    callable of (x, y) or a number."""
    xs = np.arange(x_range[0] + r, x_range[1] - r + 1e-12, 2 * r)
    ys = np.arange(-depth / 2 + r, depth / 2 - r + 1e-12, 2 * r)
    xx, yy = np.meshgrid(xs, ys)
    xx, yy = xx.ravel(), yy.ravel()
    tops = np.asarray(top(xx, yy) if callable(top) else np.full(len(xx), top), dtype=float)
    return xx, yy, tops


def test_a_flat_bed_has_its_level_and_no_spread():
    rng = np.random.default_rng(0)
    x, y, tops = _bed((0.005, 0.145), 0.2, 0.005, 0.25, rng)
    h, spread = level(x, y, tops, (0.005, 0.145), 0.2, 0.02, floor=0.02)
    assert h == pytest.approx(0.23) and spread == pytest.approx(0.0)


def test_a_sloped_bed_has_its_middle_as_level_and_its_slope_as_spread():
    # Tops rise linearly across x from 0.10 to 0.30 m: the median is the middle, 0.20 m,
    # and the interquartile range half the rise, 0.10 m (to a cell).
    x, y, tops = _bed((0.0, 0.14), 0.2, 0.002, lambda x, y: 0.10 + 0.2 * x / 0.14, None)
    h, spread = level(x, y, tops, (0.0, 0.14), 0.2, 0.01, floor=0.0)
    assert h == pytest.approx(0.20, abs=0.01) and spread == pytest.approx(0.10, abs=0.015)


def test_an_empty_chamber_stands_at_the_floor_and_grains_outside_it_do_not_count():
    x, y, tops = _bed((-0.145, -0.005), 0.2, 0.005, 0.4, None)
    assert level(x, y, tops, (0.005, 0.145), 0.2, 0.02, floor=0.02) == (0.0, 0.0)


def test_the_analysis_reports_bh_the_difference_and_a_blockage():
    def frame(h1, h2, n2=True):
        # One layer of grains in each chamber, or two layers in the first one (the same
        # grains before they pass): the mass is conserved.
        parts = [_bed((-0.145, -0.005), 0.2, 0.005, h1, None)]
        parts.append(_bed((0.005, 0.145), 0.2, 0.005, h2, None) if n2 else
                     _bed((-0.145, -0.005), 0.2, 0.005, h1 - 0.01, None))
        x = np.concatenate([p[0] for p in parts])
        y = np.concatenate([p[1] for p in parts])
        top = np.concatenate([p[2] for p in parts])
        cols = {"x": x, "y": y, "z": top - 0.005, "radius": np.full(len(x), 0.005)}
        return Frame(0, np.zeros((3, 2)), cols)
    a = UBoxAnalysis(z_floor=0.0, chambers=((-0.145, -0.005), (0.005, 0.145)), depth=0.2,
                     cell=0.02, density=2530.0, fill_volume=0.14 * 0.2 * 0.68,
                     blockage_share=0.1)
    curve, out = a.run([(0.0, frame(0.68, 0.0, n2=False)), (1.0, frame(0.5, 0.2)),
                        (2.0, frame(0.43, 0.25))])
    assert list(curve["h2"]) == pytest.approx([0.0, 0.2, 0.25])
    assert out["bh"] == pytest.approx(0.25) and out["h1"] == pytest.approx(0.43)
    assert out["h1_minus_h2"] == pytest.approx(0.18)
    # One layer of two passed: half the mass, no blockage.
    assert out["passed_share"] == pytest.approx(0.5) and out["blockage"] is None
    _, held = a.run([(0.0, frame(0.68, 0.0, n2=False)), (1.0, frame(0.68, 0.0, n2=False))])
    assert held["passed_share"] == 0.0 and held["blockage"] == pytest.approx(held["fill_mass"])


def test_the_curve_is_sampled_at_the_scenes_own_times():
    assert load_scene("ubox").curve.times == (1.0, 2.0, 4.0)
    small = load_scene("ubox_small").curve
    assert small.times == (0.25, 0.5, 1.0) and small.point_name(0.25) == "h2_at_0.25s"
    for bad in ((), (1.0, 0.5), (0.0,), ("1",)):
        with pytest.raises(InputError, match="curve_times"):
            load_scene("ubox", curve_times=bad)
