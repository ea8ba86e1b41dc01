"""Wall shapes of the flow tests, engine-neutral: what a wall is, not how an engine says it.

A scene places its walls with these; each engine template turns them into its own walls
(analytic regions on LAMMPS, gmsh STL meshes on LIGGGHTS), and ``dem_orch.meshes`` meshes
them for LIGGGHTS and for the VTK output. Lengths m, areas m²; z is up, the plate is z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

Box = tuple[tuple[float, float, float], tuple[float, float, float]]


def centred_box(width: float, depth: float, z0: float, z1: float) -> Box:
    """The box ``width`` (x) by ``depth`` (y) centred on the z axis, from ``z0`` to ``z1`` (m)."""
    return (-width / 2, -depth / 2, z0), (width / 2, depth / 2, z1)


def frustum_lateral_area(r1: float, r2: float, h: float) -> float:
    """Lateral area (m²) of a conical frustum with end radii r1, r2 (m) and height h (m):
    π(r1 + r2)·√(h² + (r1 − r2)²)."""
    return math.pi * (r1 + r2) * math.hypot(h, r1 - r2)


def _cut_fraction(mirrors: tuple[str, ...]) -> float:
    """The share of an axisymmetric wall the mirror planes normal to ``mirrors`` keep."""
    return 0.5 ** len(mirrors)


def _cut_box(box: Box, mirrors: tuple[str, ...]) -> Box:
    """``box`` cut at 0 on each axis of ``mirrors``: the positive side kept."""
    lo, hi = box
    return tuple(0.0 if a in mirrors else v for a, v in zip("xyz", lo)), hi


@dataclass(frozen=True)
class Plate:
    """Square plate of side ``size`` (m) in the plane z = 0, centred on the z axis; grains
    stand on its upper side. ``mirrors``: the axes normal to a sector's mirror planes
    (``SECTOR_MIRRORS``), where only the plate's part on their positive side is a wall (a
    mesh must lie in the engine's box, which ends a grain behind each plane)."""

    size: float
    mirrors: tuple[str, ...] = ()

    kind = "plate"

    @property
    def area(self) -> float:
        return self.size ** 2 * _cut_fraction(self.mirrors)

    @property
    def bbox(self) -> Box:
        return _cut_box(centred_box(self.size, self.size, 0.0, 0.0), self.mirrors)


@dataclass(frozen=True)
class Frustum:
    """Lateral surface of a conical frustum about the z axis, open at both ends: radius
    ``r0`` at height ``z0`` to ``r1`` at ``z1`` (m). Equal radii make a cylinder. Grains are
    inside it. ``mirrors``: as the plate's, the part on the planes' positive side."""

    r0: float
    z0: float
    r1: float
    z1: float
    mirrors: tuple[str, ...] = ()

    kind = "frustum"

    @property
    def area(self) -> float:
        return frustum_lateral_area(self.r0, self.r1, self.z1 - self.z0) * \
            _cut_fraction(self.mirrors)

    @property
    def bbox(self) -> Box:
        r = max(self.r0, self.r1)
        return _cut_box(((-r, -r, self.z0), (r, r, self.z1)), self.mirrors)

    @property
    def arc(self) -> tuple[float, float]:
        """The angles (rad, about z from the x axis) the sector's part runs between."""
        if "x" in self.mirrors and "y" not in self.mirrors:
            return -math.pi / 2, math.pi / 2
        return 0.0, 2 * math.pi * _cut_fraction(self.mirrors)

    @property
    def min_radius(self) -> float:
        return min(self.r0, self.r1)


@dataclass(frozen=True)
class Bars:
    """Vertical round bars of radius ``radius`` (m) standing from ``z0`` to ``z1`` (m), with
    their axes at ``centres`` ((x, y) pairs, m); closed at the top, grains outside them."""

    centres: tuple[tuple[float, float], ...]
    radius: float
    z0: float
    z1: float

    kind = "bars"

    @property
    def area(self) -> float:
        """Side and top cap of every bar, m² (the foot stands on the plate)."""
        one = 2 * math.pi * self.radius * (self.z1 - self.z0) + math.pi * self.radius ** 2
        return len(self.centres) * one

    @property
    def bbox(self) -> Box:
        xs = [c[0] for c in self.centres]
        ys = [c[1] for c in self.centres]
        r = self.radius
        return (min(xs) - r, min(ys) - r, self.z0), (max(xs) + r, max(ys) + r, self.z1)

    @property
    def min_radius(self) -> float:
        return self.radius

    def clear_gap(self) -> float:
        """Smallest surface-to-surface distance between two bars, m."""
        n = len(self.centres)
        if n < 2:
            return math.inf
        d = min(math.dist(self.centres[i], self.centres[j])
                for i in range(n) for j in range(i + 1, n))
        return d - 2 * self.radius


def ring_of_bars(count: int, circle_diameter: float, bar_diameter: float, z0: float,
                 z1: float, phase: float = 0.0) -> Bars:
    """``count`` bars evenly on a circle of centres ``circle_diameter`` (m) about the z axis,
    the first at ``phase`` pitches (a fraction of 2π/count) from the +x axis."""
    rc = circle_diameter / 2
    angles = [2 * math.pi * (k + phase) / count for k in range(count)]
    centres = tuple((rc * math.cos(a), rc * math.sin(a)) for a in angles)
    return Bars(centres, bar_diameter / 2, z0, z1)



@dataclass(frozen=True)
class Plane:
    """The planes ``axis`` = ``lo`` and, unless None, ``axis`` = ``hi`` (m), grains between
    them: a container's faces that no grain can pass round the edges of (a closed box), so
    that a solid wall and an unbounded plane give the same contacts and the plane costs the
    engine less (LAMMPS: fix wall/gran, no region to search)."""

    axis: str
    lo: float
    hi: float | None = None


#: the mirror planes that cut a sector (degrees) out of a scene symmetric about the z axis:
#: the planes through the axis normal to each named axis, the grains on their positive side.
#: Only planes normal to x and y: the engines' flat walls stand along the box's axes.
SECTOR_MIRRORS = {360.0: (), 180.0: ("y",), 90.0: ("x", "y")}


@dataclass(frozen=True)
class Mirror:
    """The plane ``axis`` = 0 (m) standing for the grains' mirror images beyond it: not
    steel, but the modelled part's own grains reflected (``dem_orch.physics``, mirror
    planes). Grains are on its positive side. Never drawn or meshed."""

    axis: str

    kind = "mirror"


def cut_to_sector(shape, mirrors: tuple[str, ...]):
    """The part of an axisymmetric wall on the positive side of the mirror planes normal to
    ``mirrors``; the wall itself without planes. Only the plate and frustums can be cut: the
    scenes that can be modelled as a sector (``Scene.sectors``) have no other walls."""
    if not mirrors or shape.kind == "mirror":
        return shape
    if not isinstance(shape, (Plate, Frustum)):
        raise TypeError(f"a {shape.kind} wall cannot be cut to a sector")
    return replace(shape, mirrors=tuple(mirrors))


@dataclass(frozen=True)
class Slab:
    """A convex steel solid that grains stay outside of: the box ``lo``–``hi`` (m) whose
    extent in x shifts by ``lean`` (m) from its bottom face (z = lo[2]) to its top face, so
    that its two x faces lean from vertical by atan(lean / height) (0: a rectangular block).
    Walls that LAMMPS can only build from analytic regions are made of these, each a region
    of its own: a single convex solid finds the nearest point of its own faces, edges and
    corners exactly, which a union or intersection of regions does not at convex edges."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    lean: float = 0.0


@dataclass(frozen=True)
class VFunnel:
    """The inner surface of a V-funnel, open at the top and at the outlet: a vertical funnel of
    constant ``depth`` along y, symmetric about x = 0, whose outlet ``outlet_width`` wide (x)
    rises ``outlet_height`` from ``z0`` (the outlet's mouth, where the gate closes it), above
    which both x walls slope out to ``top_width`` over ``taper_height``. Grains are inside
    it. ``thickness`` (m) is the steel behind every face: the outlet's mouth and the top have
    rims that thick. Lengths m."""

    top_width: float
    taper_height: float
    outlet_width: float
    outlet_height: float
    depth: float
    z0: float
    thickness: float

    kind = "vfunnel"

    @property
    def height(self) -> float:
        return self.outlet_height + self.taper_height

    @property
    def z1(self) -> float:
        """The top of the funnel, m."""
        return self.z0 + self.height

    @property
    def slant(self) -> float:
        """Length (m) of a sloped wall from the outlet's top to the funnel's top."""
        return math.hypot(self.taper_height, (self.top_width - self.outlet_width) / 2)

    @property
    def profile_area(self) -> float:
        """Area (m²) of the funnel's x–z profile (the front face)."""
        return (self.outlet_width * self.outlet_height
                + (self.outlet_width + self.top_width) / 2 * self.taper_height)

    @property
    def area(self) -> float:
        """The inner faces, m²: two outlet walls, two sloped walls, front and back."""
        return 2 * self.depth * (self.outlet_height + self.slant) + 2 * self.profile_area

    @property
    def volume(self) -> float:
        """Inner volume, m³ (9.58 L for the JSCE funnel, 10.52 L for EN 12350-9)."""
        return self.profile_area * self.depth

    def width_at(self, z: float) -> float:
        """Inner width (m, along x) at height ``z`` (m) inside the funnel."""
        s = min(max(z - self.z0 - self.outlet_height, 0.0), self.taper_height)
        return self.outlet_width + (self.top_width - self.outlet_width) * s / self.taper_height

    def volume_below(self, z: float) -> float:
        """Inner volume (m³) from the outlet's mouth up to height ``z`` (m)."""
        h = min(max(z - self.z0, 0.0), self.height)
        low = min(h, self.outlet_height)
        s = h - low
        return self.depth * (self.outlet_width * low
                             + (self.outlet_width + self.width_at(self.z0 + h)) / 2 * s)

    @property
    def bbox(self) -> Box:
        return centred_box(self.top_width, self.depth, self.z0, self.z1)

    @property
    def min_radius(self) -> float:
        return math.inf

    @property
    def solids(self) -> tuple[Slab, ...]:
        """The steel as convex solids: each outlet wall a block below each sloped wall, a
        leaning slab; the front and back a block across the whole profile. Solids overlap
        only inside the steel, and every face a grain can reach is a face of one solid, so
        the only seams between two solids that a grain touches are the concave corners (where
        two real faces meet), the convex bend from a sloped wall to its outlet wall and,
        under the mouth, its four corners: there a grain within about √(2Rδ) of the edge
        touches both solids' edges, a stiffer contact, never a gap."""
        t, d = self.thickness, self.depth / 2
        wo, wt = self.outlet_width / 2, self.top_width / 2
        z0, zo, z1 = self.z0, self.z0 + self.outlet_height, self.z1
        lean = wt - wo
        return (Slab((wo, -d - t, z0), (wo + t, d + t, zo)),
                Slab((-wo - t, -d - t, z0), (-wo, d + t, zo)),
                Slab((wo, -d - t, zo), (wo + t, d + t, z1), lean),
                Slab((-wo - t, -d - t, zo), (-wo, d + t, z1), -lean),
                Slab((-wt - t, d, z0), (wt + t, d + t, z1)),
                Slab((-wt - t, -d - t, z0), (wt + t, -d, z1)))


@dataclass(frozen=True)
class RectTube:
    """The four vertical walls of a rectangular tube ``width`` (x) by ``depth`` (y) about the
    z axis, from ``z0`` to ``z1`` (m), open at both ends; grains inside, ``thickness`` (m)
    of steel behind each wall."""

    width: float
    depth: float
    z0: float
    z1: float
    thickness: float

    kind = "tube"

    @property
    def area(self) -> float:
        return 2 * (self.width + self.depth) * (self.z1 - self.z0)

    @property
    def bbox(self) -> Box:
        return centred_box(self.width, self.depth, self.z0, self.z1)

    @property
    def min_radius(self) -> float:
        return math.inf

    @property
    def solids(self) -> tuple[Slab, ...]:
        """The x walls span the full depth plus the y walls' thickness, so the corners are
        closed concave corners inside."""
        t, w, d = self.thickness, self.width / 2, self.depth / 2
        return (Slab((w, -d - t, self.z0), (w + t, d + t, self.z1)),
                Slab((-w - t, -d - t, self.z0), (-w, d + t, self.z1)),
                Slab((-w, d, self.z0), (w, d + t, self.z1)),
                Slab((-w, -d - t, self.z0), (w, -d, self.z1)))


@dataclass(frozen=True)
class Gate:
    """A horizontal plate, ``width`` (x) by ``depth`` (y) centred on the z axis, whose upper
    face is at height ``z`` (m); grains stand on it, ``thickness`` (m) of steel below."""

    width: float
    depth: float
    z: float
    thickness: float

    kind = "gate"

    @property
    def area(self) -> float:
        return self.width * self.depth

    @property
    def bbox(self) -> Box:
        return centred_box(self.width, self.depth, self.z, self.z)

    @property
    def z1(self) -> float:
        return self.z

    @property
    def min_radius(self) -> float:
        return math.inf

    @property
    def solids(self) -> tuple[Slab, ...]:
        return (Slab(*centred_box(self.width, self.depth, self.z - self.thickness, self.z)),)


@dataclass(frozen=True)
class Panel:
    """A rectangular steel plate, the box ``lo``–``hi`` (m): the U-box's gate, standing in
    the partition's plane; grains stay outside it. Its top and its ends (normal ±y) stand
    inside other steel (the partition, the front and back walls), so grains meet only its
    two large faces and its bottom."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    kind = "panel"

    @property
    def area(self) -> float:
        """The faces grains meet, m²: the two large ones (normal ±x) and the bottom."""
        dx, dy, dz = (h - lo for lo, h in zip(self.lo, self.hi))
        return 2 * dy * dz + dx * dy

    @property
    def bbox(self) -> Box:
        return self.lo, self.hi

    @property
    def z1(self) -> float:
        return self.hi[2]

    @property
    def min_radius(self) -> float:
        return math.inf

    @property
    def solids(self) -> tuple[Slab, ...]:
        return (Slab(self.lo, self.hi),)

    def moved(self, dz: float) -> "Panel":
        """The panel ``dz`` (m) higher."""
        return Panel((*self.lo[:2], self.lo[2] + dz), (*self.hi[:2], self.hi[2] + dz))


@dataclass(frozen=True)
class UBox:
    """The inside of a U-box: two chambers ``chamber_width`` (x) by ``depth`` (y) either side
    of a partition ``partition`` thick centred on x = 0, on a floor at ``z0``, with walls up
    to ``z1`` (m); the partition's bottom ``opening`` is open. ``thickness`` (m) of steel
    behind the floor and the outer walls. ``closed_y`` False: a periodic slice ``depth``
    deep of a wider box, without front and back walls (the engine's box repeats along y).
    Lengths m."""

    chamber_width: float
    depth: float
    z1: float
    partition: float
    opening: float
    z0: float
    thickness: float
    closed_y: bool = True

    kind = "ubox"

    @property
    def half_width(self) -> float:
        """Half the inner width (m): from x = 0 to an outer wall's inner face."""
        return self.partition / 2 + self.chamber_width

    @property
    def area(self) -> float:
        """The inner faces, m²: floor, the outer walls (two without front and back), the
        partition's two faces and its bottom."""
        xo, d, h = self.half_width, self.depth, self.z1 - self.z0
        above = h - self.opening
        walls = 2 * d * h + (2 * 2 * xo * h if self.closed_y else 0.0)
        return 2 * xo * d + walls + 2 * d * above + self.partition * d

    @property
    def bbox(self) -> Box:
        xo, d = self.half_width, self.depth / 2
        return (-xo, -d, self.z0), (xo, d, self.z1)

    @property
    def min_radius(self) -> float:
        return math.inf

    @property
    def solids(self) -> tuple[Slab, ...]:
        """Floor, left and right walls spanning the full depth and thickness, front and back
        between them (when closed), the partition above the opening: solids meet only inside
        the steel or in concave corners, and the partition's bottom edge, the one convex
        edge grains pass, belongs to one solid."""
        return self.outer_solids + self.inner_solids

    @property
    def outer_solids(self) -> tuple[Slab, ...]:
        """The floor and the outer walls: the solids ``planes`` stand for."""
        t, xo, d = self.thickness, self.half_width, self.depth / 2
        z0, z1 = self.z0, self.z1
        outer = (Slab((-xo - t, -d - t, z0 - t), (xo + t, d + t, z0)),
                 Slab((-xo - t, -d - t, z0), (-xo, d + t, z1)),
                 Slab((xo, -d - t, z0), (xo + t, d + t, z1)))
        if not self.closed_y:
            return outer
        return outer + (Slab((-xo, d, z0), (xo, d + t, z1)),
                        Slab((-xo, -d - t, z0), (xo, -d, z1)))

    @property
    def planes(self) -> tuple[Plane, ...]:
        """The floor and the outer walls as planes: the box is closed below and around (or
        repeats along y), and its grains stay below the walls' top ``z1`` (the fill is
        struck off lower), so no grain reaches an edge of ``outer_solids``."""
        xo, d = self.half_width, self.depth / 2
        planes = (Plane("z", self.z0), Plane("x", -xo, xo))
        return planes + ((Plane("y", -d, d),) if self.closed_y else ())

    @property
    def inner_solids(self) -> tuple[Slab, ...]:
        """The solids that are not ``planes``: the partition, whose bottom edge grains pass.
        In a periodic slice it reaches past the box's y faces by the steel's thickness, so
        that no edge of it lies where grains cross the box's face."""
        h, d = self.partition / 2, self.depth / 2 + (0.0 if self.closed_y else self.thickness)
        return (Slab((-h, -d, self.z0 + self.opening), (h, d, self.z1)),)


Shape = Plate | Frustum | Bars | VFunnel | RectTube | Gate | Panel | UBox
