"""Random loose placement of spheres that honours a size distribution by volume.

The engines' own inserters either take number fractions (LAMMPS ``fix pour``) or skew the
distribution in a confined space, so grains are placed here, largest first, overlap-checked
against a cell grid, and handed to the engine as a data file. A container gives the random
candidate centres where a grain of a radius fits (:class:`Column`, round; :class:`SlotColumn`,
of constant depth and a width that varies with height, as the V-funnel).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .mixes import SizeDistribution
from .paths import user_cache


@dataclass(frozen=True)
class Column:
    """An axisymmetric container about the z axis: stacked sections (z0, z1, r0, r1) whose
    radius varies linearly from r0 at z0 to r1 at z1, cut by mirror planes through the axis
    normal to each of ``mirrors`` (grains on their positive side). Lengths m."""

    sections: tuple[tuple[float, float, float, float], ...]
    mirrors: tuple[str, ...] = ()

    @property
    def z_top(self) -> float:
        return self.sections[-1][1]

    def radius_at(self, z: np.ndarray) -> np.ndarray:
        out = np.full_like(z, -1.0)
        for z0, z1, r0, r1 in self.sections:
            inside = (z >= z0) & (z <= z1)
            out[inside] = r0 + (r1 - r0) * (z[inside] - z0) / (z1 - z0)
        return out

    def slope_cos(self, z: np.ndarray) -> np.ndarray:
        """cos of the wall's angle from vertical: a centre at horizontal distance g from a
        slanted wall is g·cos α from it."""
        out = np.ones_like(z)
        for z0, z1, r0, r1 in self.sections:
            inside = (z >= z0) & (z <= z1)
            out[inside] = math.cos(math.atan2(abs(r1 - r0), z1 - z0))
        return out

    @property
    def r_max(self) -> float:
        return max(max(s[2], s[3]) for s in self.sections)

    @property
    def bounds(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Lowest and highest corner (m) of the space candidates are drawn from."""
        r = self.r_max
        lo = tuple(0.0 if axis in self.mirrors else -r for axis in "xy")
        return (*lo, self.sections[0][0]), (r, r, self.z_top)

    def candidates(self, rng: np.random.Generator, r: float, clearance: float,
                   batch: int) -> np.ndarray:
        """Up to ``batch`` random centres (k×3, m) where a grain of radius ``r`` (m) keeps
        ``clearance``·r from the wall, the bottom, the top and the mirror planes."""
        z_lo = self.sections[0][0]
        z = rng.uniform(z_lo + r * (1 + clearance), self.z_top - r, batch)
        room = (self.radius_at(z) * 1.0) - r * (1 + clearance) / self.slope_cos(z)
        ok = room > 0
        if not ok.any():
            return np.empty((0, 3))
        z, room = z[ok], room[ok]
        rho = room * np.sqrt(rng.uniform(0, 1, len(z)))
        phi = rng.uniform(0, 2 * math.pi, len(z))
        xyz = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])
        # Folded across the mirror planes, the draw stays uniform over the sector.
        gap = r * (1 + clearance)
        keep = np.ones(len(xyz), bool)
        for axis in self.mirrors:
            k = "xy".index(axis)
            xyz[:, k] = np.abs(xyz[:, k])
            keep &= xyz[:, k] >= gap
        return xyz[keep]


@dataclass(frozen=True)
class SlotColumn:
    """A container between the vertical walls y = ±``depth``/2 whose x walls, symmetric about
    x = 0, run through stacked sections (z0, z1, w0, w1): half-width w0 at z0 to w1 at z1,
    linearly (the V-funnel's outlet, taper and a collar above it). Open at the top; the
    bottom of the first section is a floor. Lengths m."""

    sections: tuple[tuple[float, float, float, float], ...]
    depth: float

    @property
    def z_bottom(self) -> float:
        return self.sections[0][0]

    @property
    def z_top(self) -> float:
        return self.sections[-1][1]

    @property
    def half_width_max(self) -> float:
        return max(max(s[2], s[3]) for s in self.sections)

    @property
    def bounds(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Lowest and highest corner (m) of the space candidates are drawn from."""
        w, d = self.half_width_max, self.depth / 2
        return (-w, -d, self.z_bottom), (w, d, self.z_top)

    def volume(self) -> float:
        """Inner volume, m³."""
        return self.depth * sum((z1 - z0) * (w0 + w1) for z0, z1, w0, w1 in self.sections)

    def volume_below(self, z: float) -> float:
        """Inner volume (m³) from the floor up to height ``z`` (m)."""
        total = 0.0
        for z0, z1, w0, w1 in self.sections:
            top = min(max(z, z0), z1)
            w = w0 + (w1 - w0) * (top - z0) / (z1 - z0)
            total += (top - z0) * (w0 + w)
        return self.depth * total

    def level_of(self, volume: float) -> float:
        """The height (m) below which the container holds ``volume`` (m³); above the top,
        the top section continued upward."""
        z0, z1, w0, w1 = self.sections[-1]
        if volume >= self.volume():
            return z1 + (volume - self.volume()) / (2 * w1 * self.depth)
        lo, hi = self.z_bottom, self.z_top
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if self.volume_below(mid) < volume else (lo, mid)
        return (lo + hi) / 2

    def half_width_at(self, z: np.ndarray) -> np.ndarray:
        """Half-width (m) at heights ``z`` (m); -1 outside the sections."""
        out = np.full_like(z, -1.0)
        for z0, z1, w0, w1 in self.sections:
            inside = (z >= z0) & (z <= z1)
            out[inside] = w0 + (w1 - w0) * (z[inside] - z0) / (z1 - z0)
        return out

    def wall_distance(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Distance (m) in the x–z plane from points (|x|, z) to the nearest x wall, every
        section's segment counted: near a bend between sections the nearest wall is not
        always the one of the section the point is in."""
        ax = np.abs(x)[:, None]
        zz = z[:, None]
        a = np.array([(w0, z0) for z0, _, w0, _ in self.sections])
        b = np.array([(w1, z1) for _, z1, _, w1 in self.sections])
        e = b - a
        t = ((ax - a[:, 0]) * e[:, 0] + (zz - a[:, 1]) * e[:, 1]) / (e ** 2).sum(axis=1)
        t = np.clip(t, 0.0, 1.0)
        return np.hypot(ax - (a[:, 0] + t * e[:, 0]), zz - (a[:, 1] + t * e[:, 1])).min(axis=1)

    def candidates(self, rng: np.random.Generator, r: float, clearance: float,
                   batch: int) -> np.ndarray:
        """Up to ``batch`` centres (k×3, m), uniform in volume, where a grain of radius ``r``
        (m) keeps ``clearance``·r from every wall and the floor and does not reach above the
        top: drawn in the bounding box, those outside the container or too near a wall
        rejected."""
        gap = r * (1 + clearance)
        w = self.half_width_max - gap
        d = self.depth / 2 - gap
        if w <= 0 or d <= 0:
            return np.empty((0, 3))
        x = rng.uniform(-w, w, batch)
        y = rng.uniform(-d, d, batch)
        z = rng.uniform(self.z_bottom + gap, self.z_top - r, batch)
        ok = (np.abs(x) < self.half_width_at(z)) & (self.wall_distance(x, z) >= gap)
        return np.column_stack([x[ok], y[ok], z[ok]])


@dataclass(frozen=True)
class Packing:
    """Sphere centres (N×3, m) and radii (N, m) with the fractions asked for and got."""

    positions: np.ndarray
    radii: np.ndarray
    psd: SizeDistribution

    def volume_fractions(self, radii: np.ndarray | None = None) -> list[float]:
        """Achieved fraction by volume of each class of ``psd`` (nearest diameter)."""
        radii = self.radii if radii is None else radii
        return class_volume_fractions(radii, self.psd)

    def size_classes(self) -> np.ndarray:
        """Each grain's class of ``psd`` (0-based index of the nearest diameter)."""
        return class_of(self.radii, self.psd)

    def class_types(self) -> tuple[list[int], np.ndarray]:
        """The size classes this packing holds (indices into its distribution, smallest
        first) and each grain's atom type, 1 for the first of them: one type per class held,
        numbered from 1, as both engines number atom types (LIGGGHTS refuses a granular run
        whose types do not start at 1, which a fill without a grain of the smallest class
        would otherwise make)."""
        classes = self.size_classes()
        present = sorted(set(int(c) for c in classes))
        return present, np.searchsorted(present, classes) + 1

    def lammps_data(self, density: float, lo: tuple, hi: tuple, types: int = 1,
                    grain_types: np.ndarray | None = None) -> str:
        """A LAMMPS ``atom_style sphere`` data file in the box ``lo``–``hi`` (m); LIGGGHTS'
        ``atom_style granular`` reads the same layout. Every grain is type 1, or as
        ``grain_types`` gives (one per grain, from 1); ``types`` is the number of types the
        box declares (LIGGGHTS gives the walls' material a type of its own)."""
        n = len(self.radii)
        kinds = np.ones(n, dtype=int) if grain_types is None else np.asarray(grain_types)
        lines = [f"dem_orch packing: {n} spheres", "", f"{n} atoms", f"{types} atom types",
                 f"{lo[0]:.9g} {hi[0]:.9g} xlo xhi", f"{lo[1]:.9g} {hi[1]:.9g} ylo yhi",
                 f"{lo[2]:.9g} {hi[2]:.9g} zlo zhi", "", "Atoms # sphere", ""]
        lines += [f"{i + 1} {t} {2 * r:.9g} {density:.9g} {x:.9g} {y:.9g} {z:.9g}"
                  for i, (t, r, (x, y, z)) in enumerate(zip(kinds, self.radii,
                                                            self.positions))]
        return "\n".join(lines) + "\n"


def class_of(radii: np.ndarray, psd: SizeDistribution) -> np.ndarray:
    """The class of ``psd`` (0-based index of the nearest diameter) of each radius (m)."""
    d = np.asarray(psd.diameters)
    return np.abs(2 * np.asarray(radii)[:, None] - d[None, :]).argmin(axis=1)


def class_volume_fractions(radii: np.ndarray, psd: SizeDistribution) -> list[float]:
    cls = class_of(radii, psd)
    d = np.asarray(psd.diameters)
    vol = np.asarray(radii) ** 3
    total = vol.sum()
    return [float(vol[cls == k].sum() / total) if total > 0 else 0.0 for k in range(len(d))]


def class_counts(psd: SizeDistribution, solid_volume: float) -> list[int]:
    """Grains per class so that class k holds fraction f_k of ``solid_volume`` (m³)."""
    return [int(round(f * solid_volume / (math.pi / 6 * d ** 3)))
            for d, f in zip(psd.diameters, psd.volume_fractions)]


class _Grid:
    """Grain indices by cubic cell (edge ``cell``, m, at least a largest diameter, so a grain
    can only touch grains of its own and the 26 cells around it) over ``bounds`` with a cell
    of margin all round; -1 marks an empty slot. A cell's slots grow as needed."""

    OFFSETS = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                        for dz in (-1, 0, 1)])

    def __init__(self, bounds, cell: float) -> None:
        lo, hi = (np.asarray(b, dtype=float) for b in bounds)
        self.cell = cell
        self.origin = np.floor(lo / cell).astype(int) - 1
        shape = np.floor(hi / cell).astype(int) - self.origin + 2
        self.slots = np.full((*shape, 4), -1, dtype=np.int64)
        self.filled = np.zeros(tuple(shape), dtype=np.int64)

    def cells(self, points: np.ndarray) -> np.ndarray:
        return (points // self.cell).astype(int) - self.origin

    def neighbours(self, cells: np.ndarray) -> np.ndarray:
        """For each cell (k×3) the grains of it and its 26 neighbours, -1 padded (k×m)."""
        around = cells[:, None, :] + self.OFFSETS[None, :, :]
        found = self.slots[around[..., 0], around[..., 1], around[..., 2]]
        return found.reshape(len(cells), -1)

    def add(self, cell: np.ndarray, index: int) -> None:
        c = tuple(cell)
        n = self.filled[c]
        if n == self.slots.shape[3]:
            wider = np.full((*self.slots.shape[:3], 2 * n), -1, dtype=np.int64)
            wider[..., :n] = self.slots
            self.slots = wider
        self.slots[c + (n,)] = index
        self.filled[c] = n + 1


def _first_fit(cand: np.ndarray, r: float, clearance: float, grid: _Grid, pos: np.ndarray,
               radii: np.ndarray) -> int | None:
    """Index of the first centre of ``cand`` where a grain of radius ``r`` keeps
    ``clearance``·r from every grain placed, or None."""
    if not len(cand):
        return None
    near = grid.neighbours(grid.cells(cand))
    j = np.maximum(near, 0)
    d = pos[j] - cand[:, None, :]
    dist = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])
    fits = ~(((dist - radii[j] - r) < clearance * r) & (near >= 0)).any(axis=1)
    return int(np.argmax(fits)) if fits.any() else None


def place(column: Column | SlotColumn, psd: SizeDistribution, solid_volume: float, seed: int,
          clearance: float = 0.02, max_tries: int = 20000) -> Packing:
    """Place spheres of ``psd`` totalling ``solid_volume`` (m³) at random in ``column`` (any
    container with ``candidates``), each class holding its fraction of the volume.

    Largest first, so the small grains fill the gaps left by the big ones; each grain keeps
    ``clearance``·r from walls and neighbours so the engine starts with no overlap.

    A placement is a pure function of its arguments and of this module's code, and costs
    seconds to a minute at real grain sizes, for every mix, timestep and engine alike: it is
    kept in the user's cache (``$XDG_CACHE_HOME/dem_orch/packings``) under the hash of both
    and read back from there. A cache file that cannot be read is placed again; a cache
    directory that cannot be written is left alone.
    """
    key = hashlib.sha256(repr((column, psd, float(solid_volume), int(seed), float(clearance),
                               int(max_tries))).encode())
    key.update(Path(__file__).read_bytes())
    path = user_cache() / "packings" / f"{key.hexdigest()[:32]}.npz"
    try:
        with np.load(path) as kept:
            positions, radii = kept["positions"], kept["radii"]
        if (radii.ndim == 1 and positions.shape == (len(radii), 3)
                and np.isfinite(positions).all() and (radii > 0).all()):
            return Packing(positions, radii, psd)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        pass
    packing = _place(column, psd, solid_volume, seed, clearance, max_tries)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(tmp, positions=packing.positions, radii=packing.radii)
        tmp.replace(path)
    except OSError:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
    return packing




def _place(column: Column | SlotColumn, psd: SizeDistribution, solid_volume: float, seed: int,
           clearance: float, max_tries: int) -> Packing:
    rng = np.random.default_rng(seed)
    counts = class_counts(psd, solid_volume)
    radii = np.concatenate([np.full(n, d / 2) for d, n in
                            sorted(zip(psd.diameters, counts), reverse=True)])
    grid = _Grid(column.bounds, 2 * radii.max() * (1 + clearance))
    pos = np.zeros((len(radii), 3))
    batch = 64
    for i, r in enumerate(radii):
        placed = False
        for _ in range(0, max_tries, batch):
            cand = column.candidates(rng, r, clearance, batch)
            if not len(cand):
                continue
            # Candidates checked a few at once, in order (at a loose fill the first usually
            # fits): the first that fits is taken, as a one-by-one search would.
            for lo, hi in ((0, 4), (4, 16), (16, len(cand))):
                k = _first_fit(cand[lo:hi], r, clearance, grid, pos, radii)
                if k is not None:
                    pos[i] = cand[lo + k]
                    grid.add(grid.cells(cand[lo + k:lo + k + 1])[0], i)
                    placed = True
                    break
            if placed:
                break
        if not placed:
            raise InputError(f"packing: could not place grain {i + 1} of {len(radii)} "
                             f"(d = {2 * r * 1e3:.1f} mm) in {max_tries} tries; lower "
                             "insert_packing or enlarge the funnel")
    return Packing(pos, radii, psd)
