"""Slump metrics on synthetic spreads whose answer is known."""

import math

import numpy as np
import pandas as pd
import pytest

from dem_orch.dumps import Frame
from dem_orch.metrics import first_crossing, main_body, slump_flow, spread_widths
from dem_orch.scenes import load_scene
from dem_orch.scenes.slump import SlumpAnalysis


def hex_disc(diameter, grain_d, ellipse=(1.0, 1.0)):
    """Touching grains on a hexagonal grid filling an ellipse of axes diameter·ellipse."""
    a, b = diameter / 2 * ellipse[0], diameter / 2 * ellipse[1]
    r = grain_d / 2
    pts = []
    for j, y in enumerate(np.arange(-b, b + grain_d, grain_d * math.sqrt(3) / 2)):
        for x in np.arange(-a, a + grain_d, grain_d) + (r if j % 2 else 0):
            # the grain lies wholly inside the ellipse
            if (x / (a - r)) ** 2 + (y / (b - r)) ** 2 <= 1:
                pts.append((x, y, r))
    return np.array(pts), np.full(len(pts), r)


def test_disc_of_known_diameter():
    pos, r = hex_disc(0.45, 0.01)
    # The extreme grains sit within one grain of the edge: the answer is D − (0..d).
    assert slump_flow(pos[:, :2], r) == pytest.approx(0.45, abs=0.01)


def test_ellipse_gives_mean_of_axes():
    pos, r = hex_disc(0.4, 0.008, ellipse=(1.25, 0.75))
    # largest diameter 0.5 m, perpendicular 0.3 m, mean 0.4 m
    assert slump_flow(pos[:, :2], r) == pytest.approx(0.4, abs=0.008)


def test_the_width_of_two_discs_along_each_direction():
    # Discs of radius r at (±a, 0): the width along angle θ is 2a·|cos θ| + 2r.
    a, r = 0.1, 0.01
    w = spread_widths(np.array([[a, 0.0], [-a, 0.0]]), np.array([r, r]), 8)
    theta = np.arange(8) * math.pi / 8
    assert w == pytest.approx(2 * a * np.abs(np.cos(theta)) + 2 * r)


def test_runaway_grains_are_not_part_of_the_spread():
    pos, r = hex_disc(0.45, 0.01)
    runaways = np.array([[0.40, 0.0, 0.005], [-0.1, 0.38, 0.005], [0.0, -0.42, 0.005]])
    pos = np.vstack([pos, runaways])
    r = np.concatenate([r, np.full(3, 0.005)])
    body = main_body(pos, r, gap=0.005)
    assert body.sum() == len(r) - 3
    assert slump_flow(pos[body, :2], r[body]) == pytest.approx(0.45, abs=0.01)
    # With every grain counted the spread would be far larger: the exclusion matters.
    assert slump_flow(pos[:, :2], r) > 0.7


def test_main_body_keeps_a_grain_touching_the_edge():
    pos, r = hex_disc(0.3, 0.01)
    last = pos[np.argmax(pos[:, 0])]
    edge = np.array([[last[0] + 0.01 + 0.001, last[1], 0.005]])  # 1 mm from the last grain
    body = main_body(np.vstack([pos, edge]), np.append(r, 0.005), gap=0.005)
    assert body.all()


def test_first_crossing_interpolates():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([0.2, 0.4, 0.6, 0.7])
    assert first_crossing(t, y, 0.5) == pytest.approx(1.5)
    assert first_crossing(t, y, 0.8) is None


def _frame(pos, r, vz):
    return Frame(0, np.zeros((3, 2)), {"x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2],
                                       "radius": r, "vz": vz})


def test_slump_ignores_grains_riding_up_on_the_cone():
    # A resting heap: a column of grains on the axis, top at 0.1 m, plus one grain at
    # 0.25 m, touching the heap through a chain, rising with the cone at 0.06 m/s.
    r = 0.005
    zs = np.arange(r, 0.1, 2 * r)
    heap = np.column_stack([np.zeros_like(zs), np.zeros_like(zs), zs])
    chain = np.array([[0, 0, z] for z in np.arange(zs[-1] + 2 * r, 0.25, 2 * r)])
    pos = np.vstack([heap, chain])
    vz = np.concatenate([np.zeros(len(heap)), np.full(len(chain), 0.06)])
    m = SlumpAnalysis(cone_height=0.3, gap=0.002, axis_radius=0.05, rising_speed=0.03)
    row = m.per_frame(1.0, _frame(pos, np.full(len(pos), r), vz))
    assert row["top"] == pytest.approx(zs[-1] + r)
    assert row["slump"] == pytest.approx(0.3 - (zs[-1] + r))


@pytest.mark.parametrize("top0, full", [(0.148, True), (0.130, True), (0.129, False),
                                        (0.107, False)])
def test_a_fill_whose_top_stands_more_than_a_largest_grain_low_is_not_complete(top0, full):
    """The strike-off leaves the heap's top at the cone's (0.150 m) give or take a grain; a
    top more than a largest grain (0.020 m) lower means the fill arched over the cone's top
    and left a void, and the slump then counts the void."""
    m = SlumpAnalysis(cone_height=0.150, gap=0.002, axis_radius=0.03, rising_speed=0.03,
                      fill_tolerance=0.020)
    curve = pd.DataFrame({"t": [0.0, 1.0], "slump_flow": [0.10, 0.20], "slump": [0.0, 0.05],
                          "top": [top0, top0 - 0.05], "grains": [300, 300],
                          "body_grains": [300, 300]})
    assert m.conclude(curve)["fill_complete"] is full
    scene = load_scene("slump_small")
    told = scene.caveats(m.conclude(curve))
    assert bool(told) is not full
    if told:
        assert f"heap top {1e3 * top0:.0f} mm, cone 150 mm" in told[0]
        assert "arched over the cone's 60 mm top" in told[0]
