"""A sector of the slump between mirror planes: the grain–image contact, the placement in
the sector, the frames unfolded into the whole heap, the deck's mirror planes and rank cut,
and the refusals of a sector where the symmetry is not there."""

import math
from dataclasses import replace

import numpy as np
import pytest

from dem_orch import physics as ph
from dem_orch.dumps import Frame
from dem_orch.engines import lammps
from dem_orch.errors import EngineNotFound, InputError
from dem_orch.fidelity import Fidelity, load_preset
from dem_orch.metrics import slump_flow
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.packing import Column, place
from dem_orch.scenes import load_scene

from test_render_lammps import (DAMPING, NEW_BUILD, _model_string, case, lines_starting,
                                profile)

E_PAIR, R, GAMMA = 1.2e7, 3e-3, 0.2


def hertz(e_eff, r_eff, overlap):
    """Hertz's normal force (N)."""
    return 4 / 3 * e_eff * math.sqrt(r_eff) * overlap ** 1.5


# --- the grain–image contact -------------------------------------------------------------

@pytest.mark.parametrize("overlap", [1e-6, 3e-5, 1e-4])
def test_the_plane_pushes_as_the_image_does(overlap):
    """The grain δ into the plane overlaps its image by 2δ, at R* = R/2."""
    assert hertz(ph.mirror_modulus(E_PAIR), R, overlap) == pytest.approx(
        hertz(E_PAIR, R / 2, 2 * overlap), rel=1e-12)


@pytest.mark.parametrize("law", ["study", "jkr", "dmt"])
def test_the_plane_pulls_off_as_the_image_does(law):
    assert ph.pulloff_force(ph.mirror_surface_energy(GAMMA), R, law) == pytest.approx(
        ph.pulloff_force(GAMMA, R / 2, law), rel=1e-12)


def test_the_jkr_neck_breaks_at_half_the_pair_separation():
    """The grain is half as far from the plane as from its image: its neck must break at
    half the pair's separation, which follows from E*, R* and γ, not from the force."""
    pair = ph.jkr_pulloff_distance(GAMMA, R / 2, E_PAIR)
    plane = ph.jkr_pulloff_distance(ph.mirror_surface_energy(GAMMA), R, ph.mirror_modulus(E_PAIR))
    assert plane == pytest.approx(pair / 2, rel=1e-12)


def test_the_rolling_torque_cap_is_the_pairs():
    """The cap R*·μ_roll·F_n: μ_roll = μ_r·R/R* on each."""
    mu_r = 0.086
    mu_pair = ph.rolling_friction_input(mu_r, R, R / 2)
    mu_plane, _, _ = ph.mirror_rolling_inputs(mu_pair, 1.0, 1.0)
    assert R * mu_plane == pytest.approx(R / 2 * mu_pair, rel=1e-12)
    assert mu_plane == pytest.approx(mu_r, rel=1e-12)


def _contacts(build):
    m = load_materials()
    fid = load_preset("test")
    psd = load_psd().scaled(fid.size_scale)
    return lammps.contacts(load_mix("B1"), m["glass"], m["steel"], fid, psd,
                           profile(**build), DAMPING), psd


@pytest.mark.parametrize("build", [{}, NEW_BUILD], ids=["2021", "2025"])
def test_the_mirror_contact_is_the_grain_pair_seen_from_the_plane(build):
    c, psd = _contacts(build)
    pp, pm = c["pp"], c["pm"]
    assert pm.mu_s == 0.0
    assert pm.damping_input == pp.damping_input == DAMPING["pp"]
    assert pm.restitution == pp.restitution
    assert pm.e_eff == pytest.approx(2 * pp.e_eff, rel=1e-12)
    assert (pm.mu_roll, pm.k_roll, pm.gamma_roll) == pytest.approx(
        (pp.mu_roll / 2, pp.k_roll / 2, pp.gamma_roll / 2), rel=1e-12)
    r = psd.d_mean_volume / 2
    law = pm.cohesion
    assert ph.pulloff_force(pm.gamma, r, law) == pytest.approx(
        ph.pulloff_force(load_mix("B1").gamma, r / 2, "study"), rel=1e-12)
    # The wall fix turns E into the pair modulus by its build's formula, as for the steel.
    assert pm.E / pm.e_eff == pytest.approx(c["pw"].E / c["pw"].e_eff, rel=1e-12)


# --- placement and frames ----------------------------------------------------------------

CONE = ((0.0, 0.3, 0.1, 0.05),)


def test_a_quarter_is_placed_in_its_quarter_and_clear_of_both_planes():
    psd = load_psd()
    full = place(Column(CONE), psd, 2e-3, seed=3)
    quarter = place(Column(CONE, ("x", "y")), psd, 2e-3 / 4, seed=3)
    gap = quarter.positions[:, :2] - quarter.radii[:, None]
    assert (gap >= 0).all()
    assert len(quarter.radii) == pytest.approx(len(full.radii) / 4, rel=0.02)
    # Uniform over the sector: the mean angle from the x plane is 45°.
    phi = np.degrees(np.arctan2(quarter.positions[:, 1], quarter.positions[:, 0]))
    assert phi.mean() == pytest.approx(45, abs=3)


def test_a_half_is_placed_on_its_side_of_the_plane_only():
    half = place(Column(CONE, ("y",)), load_psd(), 1e-3, seed=2)
    assert (half.positions[:, 1] >= half.radii).all()
    assert (half.positions[:, 0] < 0).any() and (half.positions[:, 0] > 0).any()


def _frame(pos, r, vz=None):
    cols = {"x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2], "radius": r,
            "vz": np.zeros(len(r)) if vz is None else vz}
    box = np.array([[-0.01, 0.45], [-0.01, 0.45], [-0.01, 0.6]])
    return Frame(100, box, cols, 0.5)


def test_a_frame_unfolds_into_its_mirror_images():
    pos = np.array([[0.1, 0.2, 0.01], [0.3, 0.05, 0.02]])
    f = _frame(pos, np.array([0.004, 0.005])).unfolded(("x", "y"))
    assert len(f) == 8
    got = {tuple(np.round(p, 6)) for p in f.positions}
    want = {(sx * x, sy * y, z) for x, y, z in pos for sx in (1, -1) for sy in (1, -1)}
    assert got == want
    assert f.box[0].tolist() == [-0.45, 0.45] and f.box[2].tolist() == [-0.01, 0.6]
    assert f.unfolded(()) is f


def test_a_quarter_heap_measures_as_the_whole_it_stands_for():
    """A disc of grains on a ring of radius 0.2 m: the quarter's unfolded slump flow is the
    ring's diameter plus a grain, 2·(0.2 + 0.005) m, as the whole disc's is."""
    sc = load_scene("slump")
    angles = np.radians(np.arange(0.5, 90, 1.0))
    ring = np.column_stack([0.2 * np.cos(angles), 0.2 * np.sin(angles), np.full_like(angles,
                                                                                       0.005)])
    # Along the diagonal to 0.184 m from the axis, joining the ring to the centre.
    inner = np.column_stack([np.linspace(0.006, 0.13, 40), np.linspace(0.006, 0.13, 40),
                             np.full(40, 0.005)])
    pos = np.vstack([ring, inner])
    r = np.full(len(pos), 0.005)
    whole = _frame(pos, r).unfolded(("x", "y"))
    assert slump_flow(whole.positions[:, :2], whole["radius"], 180) == pytest.approx(
        0.41, abs=2e-4)
    from dem_orch.scenes.slump import SlumpAnalysis
    base = dict(cone_height=sc.cone_height, gap=0.02, axis_radius=sc.axis_radius,
                rising_speed=0.03, directions=180)
    row = SlumpAnalysis(**base, mirrors=("x", "y")).per_frame(0.5, _frame(pos, r))
    assert row["slump_flow"] == pytest.approx(0.41, abs=2e-4)
    assert row["grains"] == len(r) and row["body_grains"] == len(r)
    # Without the unfolding the quarter would read as a heap a quarter the width.
    lone = SlumpAnalysis(**base).per_frame(0.5, _frame(pos, r))
    assert lone["slump_flow"] < 0.3


# --- the deck ------------------------------------------------------------------------------

def _case(sector, scene="slump_small"):
    c = case(scene=scene)
    return replace(c, fidelity=c.fidelity.replace(sector=sector))


def test_a_quarter_deck_has_two_mirror_planes_with_the_image_contact_and_a_moving_cut():
    c = _case(90.0)
    model = c.resolve()
    plan = c.scene.plan(model)
    assert plan.mirrors == ("x", "y")
    lo, hi = plan.box
    assert lo[0] == lo[1] == -model.psd.d_max and hi[0] == hi[1] > 0.2
    text = c.template.render(plan, model, DAMPING).text
    pm = c.template.contacts(model, DAMPING)["pm"]
    for axis in "xy":
        assert (f"fix             mirror_{axis} all wall/gran granular {_model_string(pm)} "
                f"{axis}plane 0.0 NULL") in text.splitlines()
    assert lines_starting(text, "processors") == ["processors      * * 1"]
    assert text.index("processors") < text.index("read_data")
    (balance,) = lines_starting(text, "fix             balance")
    assert balance.split()[4] == str(model.check_every)


@pytest.mark.parametrize("build", ["2021", "2025", "liggghts"])
def test_a_sector_run_is_told_how_far_its_slump_flow_is_from_the_whole_cones(build):
    from test_render_liggghts import profile as liggghts_profile
    prof = {"2021": profile(), "2025": profile(**NEW_BUILD), "liggghts": liggghts_profile()}[build]
    c = replace(_case(90.0), profile=prof)
    (line,) = c.template.cautions(c.scene.plan(c.resolve()), prof)
    # Measured on all three builds: the quarter runs ahead along its planes on each.
    assert "7 mm" in line and "--sector 360" in line and "along the mirror planes" in line
    whole = replace(_case(360.0), profile=prof)
    assert whole.template.cautions(whole.scene.plan(whole.resolve()), prof) == []
    # A half was measured against the whole cone on LIGGGHTS and on LAMMPS 2021.
    half = replace(_case(180.0), profile=prof)
    (line,) = half.template.cautions(half.scene.plan(half.resolve()), prof)
    assert "--sector 360" in line
    assert ("within its seed scatter of the whole cone's" in line) == (build != "2025")
    assert ("a half was not measured" in line) == (build == "2025")


def test_the_whole_deck_has_no_mirror_and_keeps_the_engines_own_cut():
    c = _case(360.0)
    model = c.resolve()
    text = c.template.render(c.scene.plan(model), model, DAMPING).text
    assert "mirror" not in text and "balance" not in text and "processors" not in text


def test_a_sector_holds_its_share_of_the_grains_and_the_whole_collar():
    whole, quarter = (_case(s, "slump") for s in (360.0, 90.0))
    pw, pq = (c.scene.plan(c.resolve()) for c in (whole, quarter))
    assert len(pq.packing.radii) == pytest.approx(len(pw.packing.radii) / 4, rel=0.01)
    collar = {w.name: w.shape for w in pw.walls}["collar"]
    assert {w.name: w.shape for w in pq.walls}["collar"] == collar


def test_the_sector_is_part_of_the_state_point_and_the_run_name():
    from dem_orch.cli import _fidelity
    whole, half = _case(360.0), _case(180.0)
    assert whole.digest != half.digest
    assert _fidelity("real", {"sector": 90.0}, "slump").name == "real+sector90"
    assert _fidelity("real", {"sector": 360.0}, "slump").name == "real"


# --- refusals --------------------------------------------------------------------------------

@pytest.mark.parametrize("sector", [45.0, 120.0, 0.0, 720.0])
def test_a_sector_the_planes_cannot_cut_is_refused(sector):
    with pytest.raises(InputError, match=r"sector = .*360 or 180 or 90 degrees"):
        Fidelity("x", 2.0, 1e7, 0.3, 0.05, sector=sector)


@pytest.mark.parametrize("scene", ["jring_small", "vfunnel_small", "ubox_small"])
def test_a_scene_without_the_symmetry_refuses_a_sector(scene):
    with pytest.raises(InputError, match=r"cannot be modelled as a 90° sector.*--sector 360"):
        _case(90.0, scene).resolve()


def test_liggghts_runs_the_mirror_planes_but_cannot_move_them():
    from dem_orch.engines import template
    from dem_orch.scenes.base import Motion, Wall
    from test_render_liggghts import profile as liggghts_profile
    c = _case(90.0)
    plan = c.scene.plan(c.resolve())
    prof = liggghts_profile()
    template("liggghts").supports(plan, prof)
    moving = replace(plan, walls=plan.walls + (Wall("mirror_z", plan.walls[-1].shape,
                                                    Motion("lift", (0, 0, 1), 1.0)),))
    with pytest.raises(EngineNotFound, match=r"cannot move mirror walls .*--engine lammps"):
        template("liggghts").supports(moving, prof)


def test_a_preset_may_leave_the_sector_out():
    assert load_preset("real").sector == 360.0


def test_a_resumed_sector_deck_lays_out_its_ranks_before_the_restart_and_rebalances():
    from test_render_lammps import lift_resume
    c = _case(90.0)
    model = c.resolve()
    text = c.template.render(c.scene.plan(model), model, DAMPING, lift_resume()).text
    assert text.index("processors      * * 1") < text.index("read_restart")
    assert "read_data" not in text
    assert len(lines_starting(text, "fix             balance")) == 1
    assert len(lines_starting(text, "fix             mirror_")) == 2


def test_a_grain_pressed_into_the_plane_overlaps_its_image_by_twice_as_much():
    """The overlap check sees the unfolded frame: 6 % of R into the plane is 12 % of R into
    the image, as the whole heap's check would see the pair."""
    from dem_orch.stability import max_overlap_fraction
    r = 0.004
    f = _frame(np.array([[0.94 * r, 0.1, 0.01], [0.05, 0.2, 0.01]]), np.array([r, r]))
    assert max_overlap_fraction(f) == 0.0
    assert max_overlap_fraction(f.unfolded(("x",))) == pytest.approx(0.12, rel=1e-6)


def test_the_jring_refuses_a_sector_before_its_paired_slump_runs(tmp_path):
    """The J-Ring's slump could take the quarter; the J-Ring cannot, and says so first."""
    from dem_orch.run import run_case
    with pytest.raises(InputError, match="scene jring_small cannot be modelled"):
        run_case(_case(90.0, "jring_small"), tmp_path, progress=False)
    assert not any(tmp_path.iterdir())
