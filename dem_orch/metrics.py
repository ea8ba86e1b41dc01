"""Slump metrics over frames: slump flow, slump, t500 and the slump-flow–time curve.

One small protocol: a metric is prepared once, called per frame, and concluded over the
rows it returned, so other scenes' metrics share the frame loop and the dump reader.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Protocol

import numpy as np
import pandas as pd
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .dumps import Frame


class FrameMetric(Protocol):
    def per_frame(self, t: float, frame: Frame) -> dict: ...
    def conclude(self, curve: pd.DataFrame) -> dict: ...


def main_body(positions: np.ndarray, radii: np.ndarray, gap: float) -> np.ndarray:
    """Boolean mask of the grains in the largest connected body (by volume).

    Two grains belong together when their surfaces are closer than ``gap`` (m); grains that
    rolled away from the heap, or ride up on the cone, form their own small bodies.
    """
    n = len(radii)
    if n == 0:
        return np.zeros(0, bool)
    tree = cKDTree(positions)
    pairs = tree.query_pairs(2 * radii.max() + gap, output_type="ndarray")
    if len(pairs):
        d = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
        pairs = pairs[d < radii[pairs[:, 0]] + radii[pairs[:, 1]] + gap]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    volume = np.bincount(labels, weights=radii ** 3)
    return labels == volume.argmax()


def spread_diameters(xy: np.ndarray, radii: np.ndarray, directions: int) -> tuple[float, float]:
    """(largest diameter, diameter perpendicular to it), m, of a set of discs in the plane:
    the width of their projection, edges included, over ``directions`` angles in [0, π)."""
    theta = np.arange(directions) * math.pi / directions
    u = np.column_stack([np.cos(theta), np.sin(theta)])
    proj = xy @ u.T
    width = (proj + radii[:, None]).max(axis=0) - (proj - radii[:, None]).min(axis=0)
    k = int(width.argmax())
    return float(width[k]), float(width[(k + directions // 2) % directions])


def slump_flow(xy: np.ndarray, radii: np.ndarray, directions: int = 180) -> float:
    """Slump flow (m): the mean of the largest spread diameter and the one perpendicular to
    it, as a tape across the spread reads them."""
    d_max, d_perp = spread_diameters(xy, radii, directions)
    return 0.5 * (d_max + d_perp)


def first_crossing(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """First time (s) at which ``y`` reaches ``level``, linearly interpolated; None if never."""
    above = np.nonzero(y >= level)[0]
    if not len(above):
        return None
    k = above[0]
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


@dataclass
class SlumpMetrics:
    """Slump-test metrics; lengths m, times s from the start of the lift.

    cone_height    the strike-off level the slump is measured from
    gap            surface distance (m) beyond which a grain is no longer part of the heap
    axis_radius    slump is read from grains within this distance of the cone axis
    rising_speed   grains rising faster than this (m/s) ride on the lifted cone
    spread_level   t500's spread diameter (0.5 m by EN 12350-8)
    """

    cone_height: float
    gap: float
    axis_radius: float
    rising_speed: float
    directions: int = 180
    spread_level: float = 0.5

    def per_frame(self, t: float, frame: Frame) -> dict:
        pos, r = frame.positions, frame["radius"]
        body = main_body(pos, r, self.gap)
        grounded = body & (frame["vz"] < self.rising_speed)
        on_axis = grounded & (np.hypot(pos[:, 0], pos[:, 1]) < self.axis_radius)
        top = float((pos[on_axis, 2] + r[on_axis]).max()) if on_axis.any() else float("nan")
        return {"t": t, "slump_flow": slump_flow(pos[grounded, :2], r[grounded],
                                                 self.directions),
                "slump": self.cone_height - top, "top": top, "grains": len(r),
                "body_grains": int(grounded.sum())}

    def conclude(self, curve: pd.DataFrame) -> dict:
        last = curve.iloc[-1]
        t500 = first_crossing(curve["t"].to_numpy(), curve["slump_flow"].to_numpy(),
                              self.spread_level)
        return {"slump": float(last["slump"]), "slump_flow": float(last["slump_flow"]),
                "t500": t500, "flow_time": float(last["t"]),
                "runaway_grains": int(last["grains"] - last["body_grains"])}


def analyse(frames: Iterable[tuple[float, Frame]], metric: FrameMetric) -> tuple[pd.DataFrame, dict]:
    """Run ``metric`` over (time, frame) pairs; returns the curve and the concluded metrics."""
    curve = pd.DataFrame([metric.per_frame(t, f) for t, f in frames])
    return curve, metric.conclude(curve)
