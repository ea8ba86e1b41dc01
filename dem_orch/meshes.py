"""Wall meshes: the shapes of :mod:`dem_orch.shapes` triangulated, written as ASCII STL in
metres, cached by content and checked before use.

LIGGGHTS takes its walls as triangle meshes (``fix mesh/surface``) and reads only ASCII STL,
whose coordinates it takes as metres. This module meshes one shape at a time and knows
nothing of scenes: a scene names its walls and gives their shapes (:func:`wall_meshes`), so
every dimension stays a scene parameter.

Element size and area. A chord of length h on a circle of radius r is shorter than its arc
by the fraction 1 − sin(θ/2)/(θ/2) ≈ θ²/24, θ = h/r. A mesh of element size h on a wall whose
smallest radius is r therefore falls short of the curved area by at most about h²/(24 r²)
(gmsh's meshes measure a third to a half of that, since most edges do not run around the
axis), and the 1 % area check holds for h ≤ r·√0.24 ≈ 0.49 r; see :func:`max_mesh_size`.
For the standard cone (r = 50 mm at the top) that is 24 mm, for the half-size test cone
(30 mm) 14 mm.

Bars. A J-Ring bar (Ø18 mm) meshed by gmsh like the cone would need elements of 4.4 mm or
less for the area check: 747 triangles a bar there (0.86 % short), 12,000 for a ring of 16,
and the wall contacts cost in proportion to the triangles. A bar's side is straight along its axis,
so it needs resolution only around its circumference: each bar is a prism on a regular
N-gon (:func:`bar_sides`), each side face two triangles spanning the full height (more rows
only where a triangle would become thinner than BAR_MIN_ANGLE), the top cap a fan of N − 2
triangles, no bottom (the foot stands on the plate). That is N·(2·rows + 1) − 2 triangles a
bar (:func:`bar_triangles`): 55 for a J-Ring bar, 880 for the ring. The prism is built
directly with numpy, not with gmsh: its vertices are placed off the circle (see
:func:`bar_apothem`), so gmsh would only connect points computed here, and a structured gmsh
mesh of a cylinder puts its nodes on the circle and splits the cap's cocircular nodes by
arbitrary ties; the numpy prism is exact and the same on every machine.

Flat walls. The V-funnel, its gate and its collar have only flat faces, which any
triangulation of their polygons reproduces exactly: each is meshed directly with numpy, one
polygon a face cut into the fewest triangles, whatever the mesh_size (16 triangles for the
funnel, 2 for the gate, 8 for the collar). The funnel is one conforming mesh (neighbouring
faces share their edge's vertices), so LIGGGHTS treats each bend as one edge of one wall:
no seam between the sloped walls and the outlet counts a contact twice.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import warnings
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterator

import meshio
import numpy as np

from .errors import InputError
from .paths import MESHES
from .shapes import (Bars, Frustum, Gate, Panel, Plate, RectTube, Shape, UBox, VFunnel,
                     frustum_lateral_area)

__all__ = ["AREA_TOLERANCE", "BAR_AREA_SHARE", "BAR_MIN_ANGLE", "BBOX_TOLERANCE", "Bars",
           "DEGENERATE_TOLERANCE", "EXACT", "FLAT_SHAPES", "Frustum", "Gate", "MAX_EXTENT",
           "MESHER_VERSION", "MeshReport", "PLATE_DIVISIONS", "Plate", "RectTube", "Shape",
           "VFunnel", "bar_apothem", "bar_rows", "bar_sides",
           "bar_triangles", "check_stl", "default_cache", "element_size",
           "frustum_lateral_area", "max_mesh_size", "mesh_bars", "mesh_frustum", "mesh_gate",
           "mesh_panel", "mesh_plate", "mesh_shape", "mesh_tube", "mesh_ubox", "mesh_vfunnel",
           "polygon_sides",
           "wall_meshes", "write_stl"]

#: Part of every cache key: bump it whenever a change here changes the triangles written.
MESHER_VERSION = 1
#: Largest relative difference between a mesh's area and the analytic surface area.
AREA_TOLERANCE = 0.01
#: A triangle whose area is below this × (its longest edge)² is degenerate: its smallest
#: angle is then under about 2e-6 rad, far below any a mesher produces on purpose, and its
#: normal is mostly rounding noise.
DEGENERATE_TOLERANCE = 1e-6
#: No apparatus of these tests is larger than this (m); a mesh that is, is not in metres.
MAX_EXTENT = 10.0
#: Allowed difference between a mesh's bounding box and the expected one, as a fraction of
#: the expected largest extent. Facets cut inside a curved wall by their sagitta, about three
#: times the relative area deficit (θ²/8 against θ²/24), so a mesh that passes the area check
#: stays within 1.5 % of its diameter; a millimetre file is off by a factor of 1000.
BBOX_TOLERANCE = 0.02
#: The plate is flat, so its facets are exact at any size and only cost contact checks (a
#: 3,459-triangle cone made the walls 60-69 % of a LIGGGHTS run, 914 triangles about 40 %).
#: It is meshed no finer than this many elements along a side.
PLATE_DIVISIONS = 16
#: Share of AREA_TOLERANCE a bar's polygon may take by its perimeter deficit
#: 1 − sin(π/N)/(π/N). Half, so that a bar passes the area check with room to spare: the
#: side's area errs by about that fraction whichever way the polygon is placed (short of the
#: circle when inscribed, as far over it when placed by mean distance, both ≈ (π/N)²/6).
BAR_AREA_SHARE = 0.5
#: Smallest angle (degrees) of a bar's side triangle: twice the 0.5° under which LIGGGHTS
#: 3.8.0 reports a mesh element as highly skewed. A J-Ring bar's full-height triangles
#: (3.0 mm by 100 mm) have 1.7°, so one row up the side does.
BAR_MIN_ANGLE = 1.0
#: Walls with flat faces only, meshed exactly by their polygons (see "Flat walls" above).
FLAT_SHAPES = (VFunnel, RectTube, Gate, Panel, UBox)
#: The element size a flat wall's cache file is named with: no element size, the polygons'
#: own edges.
EXACT = 0.0


@dataclass(frozen=True)
class MeshReport:
    """What :func:`check_stl` found: triangle count, total area (m²) and the bounding box
    as (lowest, highest) corners (m)."""

    path: Path
    triangles: int
    area: float
    bbox: tuple[tuple[float, float, float], tuple[float, float, float]]


def max_mesh_size(radius: float, tolerance: float = AREA_TOLERANCE) -> float:
    """Element size (m) at which the chord bound h²/(24 r²) on the area deficit of a curved
    wall of radius ``radius`` (m) equals ``tolerance``."""
    return radius * math.sqrt(24 * tolerance)


def element_size(shape: Shape, mesh_size: float) -> float:
    """The element size (m) a wall is meshed with, and that names its cache file:
    ``mesh_size``, except that the flat plate is never cut finer than PLATE_DIVISIONS
    elements a side, that bars are cut into the arc (m) of one of their
    :func:`bar_sides`, so every mesh_size that gives the same polygon shares one file, and
    that flat walls (FLAT_SHAPES) are cut exactly along their edges: EXACT, one file for
    every mesh_size."""
    if isinstance(shape, Plate):
        return max(mesh_size, shape.size / PLATE_DIVISIONS)
    if isinstance(shape, Bars):
        return 2 * math.pi * shape.radius / bar_sides(shape.radius, mesh_size)
    if isinstance(shape, FLAT_SHAPES):
        return EXACT
    return mesh_size


# --- bars ---

def polygon_sides(tolerance: float = BAR_AREA_SHARE * AREA_TOLERANCE) -> int:
    """Smallest N whose regular N-gon's perimeter falls short of its circumscribed circle's
    by at most the fraction ``tolerance``: 1 − sin(π/N)/(π/N) ≤ tolerance (19 for 0.5 %).
    The fraction does not depend on the radius."""
    n = 3
    while 1 - math.sin(math.pi / n) / (math.pi / n) > tolerance:
        n += 1
    return n


def bar_sides(radius: float, mesh_size: float) -> int:
    """Sides of the polygon a bar of radius ``radius`` (m) is meshed on: enough for the area
    check (:func:`polygon_sides`), more only if ``mesh_size`` (m) is shorter than the arc
    per side."""
    # The small allowance keeps an exact arc (2πr/N, from element_size) at N sides.
    return max(polygon_sides(), math.ceil(2 * math.pi * radius / mesh_size - 1e-9))


def bar_apothem(radius: float, sides: int) -> float:
    """Distance (m) from the axis to the middle of each side face of a bar's polygon, chosen
    so that the mean distance of the face's area from the axis equals ``radius`` (m).

    A face at apothem a spans t ∈ [−a·tan α, a·tan α] across, α = π/N; its points lie
    √(a² + t²) from the axis, whose mean over the face is a·(sec α + asinh(tan α)/tan α)/2.
    A grain touches the face anywhere between its middle (a) and its edges (a·sec α), so
    this puts the true radius inside that range at the face's average; the vertices lie
    about r·α²/3 outside the circle (0.08 mm on a Ø18 mm bar at 19 sides) and the face
    middles r·α²/6 inside it.
    """
    alpha = math.pi / sides
    t = math.tan(alpha)
    return 2 * radius / (1 / math.cos(alpha) + math.asinh(t) / t)


def bar_rows(height: float, face_width: float) -> int:
    """Rows of triangles up a bar's side face of ``height`` by ``face_width`` (m): one,
    unless a full-height triangle's smallest angle would be under BAR_MIN_ANGLE."""
    rows = math.ceil(height * math.tan(math.radians(BAR_MIN_ANGLE)) / face_width - 1e-9)
    return max(1, rows)


def _bar_layout(shape: Bars, size: float) -> tuple[int, int, float]:
    """Sides, rows and apothem (m) of every bar of ``shape`` at element size ``size`` (m)."""
    sides = bar_sides(shape.radius, size)
    apothem = bar_apothem(shape.radius, sides)
    rows = bar_rows(shape.z1 - shape.z0, 2 * apothem * math.tan(math.pi / sides))
    return sides, rows, apothem


def bar_triangles(shape: Bars, mesh_size: float) -> int:
    """Triangles in the mesh of ``shape`` at ``mesh_size`` (m): per bar 2·N·rows on the side
    and N − 2 on the cap."""
    sides, rows, _ = _bar_layout(shape, element_size(shape, mesh_size))
    return len(shape.centres) * (sides * (2 * rows + 1) - 2)


def _check_bars(shape: Bars) -> None:
    if not shape.centres:
        raise InputError("bars without centres; give at least one (x, y) axis, m")
    if not (math.isfinite(shape.radius) and shape.radius > 0):
        raise InputError(f"bar radius = {shape.radius!r} is out of range; allowed: > 0 m")
    if not (math.isfinite(shape.z0) and math.isfinite(shape.z1) and shape.z1 > shape.z0):
        raise InputError(f"bars from z0 = {shape.z0!r} to z1 = {shape.z1!r} m: the top must "
                         "be above the foot")
    gap = shape.clear_gap()
    if gap <= 0:
        raise InputError(f"bars of radius {shape.radius:g} m overlap (clear gap {gap:.4g} m); "
                         "their mesh would intersect itself")


def mesh_bars(shape: Bars, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (n×3, m) and triangles (k×3 point indices) of every bar of ``shape``, each a
    prism on a regular polygon with ``bar_sides(radius, size)`` sides, closed on top and
    open at the foot, normals out of the bar (towards the grains)."""
    _check_bars(shape)
    sides, rows, apothem = _bar_layout(shape, size)
    vertex_radius = apothem / math.cos(math.pi / sides)
    z = np.linspace(shape.z0, shape.z1, rows + 1)
    k = np.arange(sides)
    # Point (row j, corner k) of a bar is number j·sides + k.
    j0, k0 = np.meshgrid(np.arange(rows), k, indexing="ij")
    k1 = (k0 + 1) % sides
    lower, upper = j0 * sides, (j0 + 1) * sides
    side = np.concatenate([np.stack([lower + k0, lower + k1, upper + k1], -1).reshape(-1, 3),
                           np.stack([lower + k0, upper + k1, upper + k0], -1).reshape(-1, 3)])
    top = rows * sides
    cap = np.stack([np.full(sides - 2, top), top + k[1:-1], top + k[2:]], -1)
    points, triangles, towards = [], [], []
    for cx, cy in shape.centres:
        # Each polygon turned with its bar's bearing from the z axis: every bar of a ring
        # then meets grains flowing out from the axis alike.
        theta = math.atan2(cy, cx) + 2 * math.pi * k / sides
        corners = np.column_stack([cx + vertex_radius * np.cos(theta),
                                   cy + vertex_radius * np.sin(theta)])
        p = np.column_stack([np.tile(corners, (rows + 1, 1)), np.repeat(z, sides)])
        offset = len(points) * (rows + 1) * sides
        triangles += [side + offset, cap + offset]
        outward = p[side].mean(axis=1) - [cx, cy, 0.0]
        outward[:, 2] = 0.0
        towards += [outward, np.tile([0.0, 0.0, 1.0], (len(cap), 1))]
        points.append(p)
    towards = np.concatenate(towards)
    points = np.concatenate(points)
    triangles = np.concatenate(triangles)
    return points, _orient(points, triangles, towards)


# --- cone and plate (gmsh) ---

@contextmanager
def _gmsh_model(name: str) -> Iterator:
    import gmsh  # imported here so that reading cached meshes never loads the mesher

    # Not interruptible: gmsh's SIGINT handler can only be installed from the main thread.
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add(name)
        yield gmsh
    finally:
        gmsh.finalize()


def _mesh_current_model(gmsh, size: float) -> tuple[np.ndarray, np.ndarray]:
    gmsh.model.occ.synchronize()
    # One size everywhere: sizes from curvature would refine where the area is already good.
    gmsh.option.setNumber("Mesh.MeshSizeMin", size)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.model.mesh.generate(2)
    tags, coords, _ = gmsh.model.mesh.getNodes()
    _, node_tags = gmsh.model.mesh.getElementsByType(2)  # 2 = 3-node triangle
    index = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(len(tags))
    return coords.reshape(-1, 3), index[node_tags.astype(np.int64)].reshape(-1, 3)


def mesh_frustum(shape: Frustum, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (n×3, m) and triangles (k×3 point indices) of a frustum's lateral surface with
    elements of about ``size`` (m), normals towards the axis (where the grains are)."""
    with _gmsh_model("frustum") as gmsh:
        occ = gmsh.model.occ
        start, end = shape.arc
        c, s = math.cos(start), math.sin(start)
        line = occ.addLine(occ.addPoint(shape.r0 * c, shape.r0 * s, shape.z0),
                           occ.addPoint(shape.r1 * c, shape.r1 * s, shape.z1))
        occ.revolve([(1, line)], 0, 0, 0, 0, 0, 1, end - start)
        points, triangles = _mesh_current_model(gmsh, size)
    outward = np.column_stack([points[:, 0], points[:, 1], np.zeros(len(points))])
    return points, _orient(points, triangles, -outward[triangles].mean(axis=1))


def mesh_plate(shape: Plate, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and triangles of the square plate with elements of about ``size`` (m), normals
    up."""
    with _gmsh_model("plate") as gmsh:
        (x0, y0, _), (x1, y1, _) = shape.bbox
        gmsh.model.occ.addRectangle(x0, y0, 0, x1 - x0, y1 - y0)
        points, triangles = _mesh_current_model(gmsh, size)
    points[:, 2] = 0.0  # exactly on the plane: the engine's plate sits at z = 0
    return points, _orient(points, triangles, np.array([0.0, 0.0, 1.0]))


# --- flat walls (numpy) ---

def _check_flat(shape, sizes: dict[str, float]) -> None:
    for name, v in sizes.items():
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{shape.kind} {name} = {v!r} is out of range; allowed: > 0 m")


def _inward(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Per triangle, a direction from its centroid towards the z axis (where the grains of a
    funnel or tube are)."""
    c = points[triangles].mean(axis=1)
    return np.column_stack([-c[:, 0], -c[:, 1], np.zeros(len(c))])


def mesh_vfunnel(shape: VFunnel) -> tuple[np.ndarray, np.ndarray]:
    """Points (12×3, m) and triangles (16×3) of the funnel's inner faces, conforming: the
    front and back profiles (a rectangle and a trapezoid, two triangles each), and each
    outlet and sloped wall a quadrilateral of two triangles between them. Normals inward."""
    _check_flat(shape, {"top_width": shape.top_width, "taper_height": shape.taper_height,
                        "outlet_width": shape.outlet_width,
                        "outlet_height": shape.outlet_height, "depth": shape.depth})
    if shape.top_width <= shape.outlet_width:
        raise InputError(f"vfunnel top_width {shape.top_width:g} m must exceed its "
                         f"outlet_width {shape.outlet_width:g} m")
    wo, wt, d = shape.outlet_width / 2, shape.top_width / 2, shape.depth / 2
    zo = shape.z0 + shape.outlet_height
    # The profile, counter-clockwise from the outlet's mouth: 0..5 at y = -d, 6..11 at +d.
    profile = [(-wo, shape.z0), (wo, shape.z0), (wo, zo), (wt, shape.z1), (-wt, shape.z1),
               (-wo, zo)]
    points = np.array([(x, y, z) for y in (-d, d) for x, z in profile])
    face = [(0, 1, 2), (0, 2, 5), (5, 2, 3), (5, 3, 4)]
    triangles = [t for side in (0, 6) for t in [tuple(side + i for i in f) for f in face]]
    for a, b in ((1, 2), (2, 3), (4, 5), (5, 0)):
        triangles += [(a, b, b + 6), (a, b + 6, a + 6)]
    triangles = np.array(triangles)
    return points, _orient(points, triangles, _inward(points, triangles))


def mesh_tube(shape: RectTube) -> tuple[np.ndarray, np.ndarray]:
    """Points (8×3, m) and triangles (8×3) of the tube's four walls, two triangles each,
    normals inward."""
    _check_flat(shape, {"width": shape.width, "depth": shape.depth,
                        "height": shape.z1 - shape.z0})
    w, d = shape.width / 2, shape.depth / 2
    corners = [(-w, -d), (w, -d), (w, d), (-w, d)]
    points = np.array([(x, y, z) for z in (shape.z0, shape.z1) for x, y in corners])
    triangles = []
    for k in range(4):
        a, b = k, (k + 1) % 4
        triangles += [(a, b, b + 4), (a, b + 4, a + 4)]
    triangles = np.array(triangles)
    return points, _orient(points, triangles, _inward(points, triangles))


def mesh_gate(shape: Gate) -> tuple[np.ndarray, np.ndarray]:
    """Points (4×3, m) and triangles (2×3) of the gate's upper face, normals up."""
    _check_flat(shape, {"width": shape.width, "depth": shape.depth})
    w, d = shape.width / 2, shape.depth / 2
    points = np.array([(-w, -d, shape.z), (w, -d, shape.z), (w, d, shape.z), (-w, d, shape.z)])
    triangles = np.array([(0, 1, 2), (0, 2, 3)])
    return points, _orient(points, triangles, np.array([0.0, 0.0, 1.0]))


def _rectangles(quads: list[tuple[tuple, tuple, tuple, tuple]],
                normals: list[tuple[float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Points and triangles (two a rectangle, given by its four corners in order, m), each
    rectangle's triangles facing along its normal."""
    points = np.array([c for q in quads for c in q], dtype=float)
    triangles, towards = [], []
    for k, n in enumerate(normals):
        a = 4 * k
        triangles += [(a, a + 1, a + 2), (a, a + 2, a + 3)]
        towards += [n, n]
    triangles = np.array(triangles)
    return points, _orient(points, triangles, np.array(towards, dtype=float))


def _x_face(x, y0, y1, z0, z1):
    return ((x, y0, z0), (x, y1, z0), (x, y1, z1), (x, y0, z1))


def _y_face(y, x0, x1, z0, z1):
    return ((x0, y, z0), (x1, y, z0), (x1, y, z1), (x0, y, z1))


def _z_face(z, x0, x1, y0, y1):
    return ((x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z))


def mesh_panel(shape: Panel) -> tuple[np.ndarray, np.ndarray]:
    """Points and triangles of the faces grains meet, normals outward: the two large ones
    (±x) and the bottom, which shares their lower edges (a conforming mesh, so a grain
    passing under the lifted gate meets each bottom edge as one edge)."""
    (x0, y0, z0), (x1, y1, z1) = shape.lo, shape.hi
    _check_flat(shape, {"thickness": x1 - x0, "width": y1 - y0, "height": z1 - z0})
    return _rectangles([_x_face(x0, y0, y1, z0, z1), _x_face(x1, y0, y1, z0, z1),
                        _z_face(z0, x0, x1, y0, y1)],
                       [(-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)])


def mesh_ubox(shape: UBox) -> tuple[np.ndarray, np.ndarray]:
    """Points and triangles of the U-box's inner faces (floor, outer walls, the partition's
    faces and bottom; no front and back in a periodic slice), normals towards the grains;
    each face two triangles. The partition's
    faces and bottom share their edges' vertices (its bottom edges are the convex edges
    grains pass); the other faces meet in concave corners."""
    _check_flat(shape, {"chamber_width": shape.chamber_width, "depth": shape.depth,
                        "partition": shape.partition, "height": shape.z1 - shape.z0})
    xo, d, h = shape.half_width, shape.depth / 2, shape.partition / 2
    z0, z1, zp = shape.z0, shape.z1, shape.z0 + shape.opening
    quads = [_z_face(z0, -xo, xo, -d, d), _x_face(-xo, -d, d, z0, z1), _x_face(xo, -d, d, z0, z1),
             _x_face(-h, -d, d, zp, z1), _x_face(h, -d, d, zp, z1), _z_face(zp, -h, h, -d, d)]
    normals = [(0, 0, 1), (1, 0, 0), (-1, 0, 0), (-1, 0, 0), (1, 0, 0), (0, 0, -1)]
    if shape.closed_y:
        quads += [_y_face(-d, -xo, xo, z0, z1), _y_face(d, -xo, xo, z0, z1)]
        normals += [(0, 1, 0), (0, -1, 0)]
    return _rectangles(quads, normals)


def _orient(points: np.ndarray, triangles: np.ndarray, towards: np.ndarray) -> np.ndarray:
    """Triangles reordered so that each normal points along ``towards`` (one vector or one per
    triangle)."""
    p = points[triangles]
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("ij,ij->i", normals, np.broadcast_to(towards, normals.shape)) < 0
    out = triangles.copy()
    out[flip] = out[flip][:, [0, 2, 1]]
    return out


def _generate(shape: Shape, size: float) -> tuple[np.ndarray, np.ndarray]:
    """The one entry to the meshers: every mesh written is made here."""
    if isinstance(shape, Plate):
        return mesh_plate(shape, size)
    if isinstance(shape, Frustum):
        return mesh_frustum(shape, size)
    if isinstance(shape, Bars):
        return mesh_bars(shape, size)
    if isinstance(shape, VFunnel):
        return mesh_vfunnel(shape)
    if isinstance(shape, RectTube):
        return mesh_tube(shape)
    if isinstance(shape, Gate):
        return mesh_gate(shape)
    if isinstance(shape, Panel):
        return mesh_panel(shape)
    if isinstance(shape, UBox):
        return mesh_ubox(shape)
    raise InputError(f"cannot mesh {shape!r}: not a wall shape (Plate, Frustum, Bars, "
                     "VFunnel, RectTube, Gate, Panel or UBox)")


def write_stl(points: np.ndarray, triangles: np.ndarray, path: Path) -> Path:
    """Write an ASCII STL (coordinates as given, m). Written to a temporary file and renamed,
    so a killed run never leaves half a mesh in the cache."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    mesh = meshio.Mesh(points, [("triangle", triangles)])
    meshio.write(tmp, mesh, file_format="stl", binary=False)
    os.replace(tmp, path)
    return path


# --- cache ---

def _digest(shape: Shape, size: float) -> str:
    fields = asdict(shape)
    if not fields.get("mirrors", True):
        # A whole wall keeps the name it had before walls could be cut to a sector.
        del fields["mirrors"]
    key = {"kind": shape.kind, "shape": fields, "size": size, "mesher": MESHER_VERSION}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def default_cache() -> Path:
    """Directory the wall meshes are kept in: the project's ``meshes/`` ($DEM_ORCH_MESHES
    overrides it). Meshing is deterministic and takes seconds, so all runs of one geometry
    and element size share one set of files, each checked again whenever it is used."""
    override = os.environ.get("DEM_ORCH_MESHES")
    return Path(override) if override else MESHES


def _check_mesh_size(mesh_size) -> None:
    if not (isinstance(mesh_size, (int, float)) and math.isfinite(mesh_size) and mesh_size > 0):
        raise InputError(f"mesh_size = {mesh_size!r} is out of range; allowed: > 0 m")


def mesh_shape(shape: Shape, mesh_size: float, directory: Path,
               name: str | None = None) -> Path:
    """The ASCII STL file (m) of one wall shape, meshed with element size ``mesh_size`` (m)
    (see :func:`element_size`) into ``directory``.

    The file is named ``<name>-<hash>.stl``, the hash of the shape, element size and
    MESHER_VERSION (``name`` only labels it, default the shape's kind), so a second call
    with the same inputs reuses it without meshing. The file, new or reused, passes
    :func:`check_stl` against the shape's analytic area and bounding box, or InputError is
    raised and the file left as it is.
    """
    _check_mesh_size(mesh_size)
    label = shape.kind if name is None else name
    if not label or Path(label).name != label:
        raise InputError(f"wall name {name!r} cannot name a file; use letters, digits, - or _")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    size = element_size(shape, mesh_size)
    path = directory / f"{label}-{_digest(shape, size)}.stl"
    if not path.exists():
        write_stl(*_generate(shape, size), path)
    check_stl(path, expected_area=shape.area, bbox=shape.bbox)
    return path


def wall_meshes(shapes: Mapping[str, Shape], mesh_size: float,
                directory: Path) -> dict[str, Path]:
    """ASCII STL files (m) of several named walls, by name, each from :func:`mesh_shape`
    with element size ``mesh_size`` (m), cached and checked in ``directory``."""
    _check_mesh_size(mesh_size)
    return {name: mesh_shape(shape, mesh_size, directory, name)
            for name, shape in shapes.items()}


# --- checking ---

def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read mesh {path}: {exc.strerror}") from None


def _check_ascii(path: Path, data: bytes) -> None:
    """Refuse anything but ASCII STL, judged by content: a binary STL may have any name and
    may even begin with "solid"."""
    n_binary = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
    sized_as_binary = len(data) == 84 + 50 * n_binary
    text = data.isascii() and b"\0" not in data
    if sized_as_binary or not text:
        raise InputError(f"{path}: binary STL; the engine reads ASCII STL only "
                         "(write it as ASCII, e.g. meshio binary=False)")
    if not data.lstrip().startswith(b"solid"):
        raise InputError(f"{path}: not an ASCII STL file (it does not start with 'solid')")


def _read_triangles(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        with warnings.catch_warnings():
            # meshio first probes every STL as binary; on ASCII text that overflows harmlessly.
            warnings.simplefilter("ignore", RuntimeWarning)
            mesh = meshio.read(path, file_format="stl")
    except (meshio.ReadError, ValueError) as exc:
        raise InputError(f"{path}: malformed ASCII STL ({exc or 'unreadable facets'})") from None
    triangles = mesh.get_cells_type("triangle")
    if len(triangles) == 0:
        raise InputError(f"{path}: STL without triangles")
    return np.asarray(mesh.points, dtype=float), triangles


def _check_facets(path: Path, points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Triangle areas (m²), after refusing degenerate and duplicate triangles."""
    p = points[triangles]
    areas = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    edges = np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2).max(axis=1)
    degenerate = np.flatnonzero(areas <= DEGENERATE_TOLERANCE * edges ** 2)
    if len(degenerate):
        raise InputError(f"{path}: {len(degenerate)} degenerate (zero-area) triangle(s), the "
                         f"first is facet {degenerate[0] + 1}; re-mesh the wall")
    # meshio has merged equal vertices, so equal index sets are the same triangle.
    _, first, counts = np.unique(np.sort(triangles, axis=1), axis=0, return_index=True,
                                 return_counts=True)
    if (counts > 1).any():
        repeated = np.sort(first[counts > 1])
        raise InputError(f"{path}: {int((counts - 1).sum())} duplicate triangle(s), the first "
                         f"repeats facet {repeated[0] + 1}; remove the copies")
    return areas


def _check_bbox(path: Path, lo: np.ndarray, hi: np.ndarray, expected) -> None:
    extent = float((hi - lo).max())
    if extent > MAX_EXTENT:
        raise InputError(f"{path}: mesh spans {extent:.4g} m, more than {MAX_EXTENT:g} m; "
                         "STL coordinates must be metres (was it written in mm?)")
    if expected is None:
        return
    e_lo, e_hi = (np.asarray(c, dtype=float) for c in expected)
    tol = BBOX_TOLERANCE * float((e_hi - e_lo).max())
    if np.abs(lo - e_lo).max() > tol or np.abs(hi - e_hi).max() > tol:
        raise InputError(f"{path}: bounding box {_box(lo, hi)} m does not match the expected "
                         f"{_box(e_lo, e_hi)} m; wrong units or placement")


def _box(lo, hi) -> str:
    return "[" + ", ".join(f"{a:.4g}..{b:.4g}" for a, b in zip(lo, hi)) + "]"


def check_stl(path: Path, expected_area: float | None = None,
              bbox=None) -> MeshReport:
    """Read an STL back and check that the engine can use it.

    Refused with :class:`InputError`: a binary STL, a degenerate or duplicate triangle, a mesh
    more than MAX_EXTENT across (not in metres), a bounding box off ``bbox`` (the (lowest,
    highest) corners, m) by more than BBOX_TOLERANCE of its extent, and an area off
    ``expected_area`` (m²) by more than AREA_TOLERANCE.
    """
    path = Path(path)
    _check_ascii(path, _read_bytes(path))
    points, triangles = _read_triangles(path)
    areas = _check_facets(path, points, triangles)
    used = points[np.unique(triangles)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    _check_bbox(path, lo, hi, bbox)
    area = float(areas.sum())
    if expected_area is not None:
        off = area / expected_area - 1
        if abs(off) > AREA_TOLERANCE:
            raise InputError(f"{path}: area {area:.5g} m² is {100 * off:+.2f} % off the analytic "
                             f"{expected_area:.5g} m² (limit {100 * AREA_TOLERANCE:g} %); a "
                             "curved gmsh wall needs a finer mesh_size (deficit ≈ h²/(24 r²)), "
                             "an edited file deleting so that it is meshed again")
    return MeshReport(path, len(triangles), area,
                      (tuple(map(float, lo)), tuple(map(float, hi))))
