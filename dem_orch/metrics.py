"""Measures of a granular heap that the scenes' analyses build on: the main body, spread
diameters, slump flow and level crossings. Lengths m, times s."""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree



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


def spread_widths(xy: np.ndarray, radii: np.ndarray, directions: int) -> np.ndarray:
    """Width (m) of a set of discs in the plane, edges included, along each of
    ``directions`` angles k·π/directions from the x axis."""
    theta = np.arange(directions) * math.pi / directions
    u = np.column_stack([np.cos(theta), np.sin(theta)])
    proj = xy @ u.T
    return (proj + radii[:, None]).max(axis=0) - (proj - radii[:, None]).min(axis=0)


def spread_diameters(xy: np.ndarray, radii: np.ndarray, directions: int) -> tuple[float, float]:
    """(largest diameter, diameter perpendicular to it), m, of a set of discs in the plane:
    the width of their projection over ``directions`` angles in [0, π)."""
    width = spread_widths(xy, radii, directions)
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


def heights_at(positions: np.ndarray, radii: np.ndarray, points: np.ndarray,
               window: float) -> np.ndarray:
    """Height (m) of the grains' top surface above each (x, y) of ``points``: the highest
    top z + r among grains whose centres lie within ``window`` (m) of the point; 0 where
    there is none (the plate)."""
    out = np.zeros(len(points))
    top = positions[:, 2] + radii
    for k, (x, y) in enumerate(points):
        near = np.hypot(positions[:, 0] - x, positions[:, 1] - y) < window
        if near.any():
            out[k] = float(top[near].max())
    return out
