"""Random loose placement of spheres that honours a size distribution by volume.

The engines' own inserters either take number fractions (LAMMPS ``fix pour``) or skew the
distribution in a confined space, so grains are placed here, largest first, overlap-checked
against a cell grid, and handed to the engine as a data file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np

from .errors import InputError
from .mixes import SizeDistribution


@dataclass(frozen=True)
class Column:
    """An axisymmetric container about the z axis: stacked sections (z0, z1, r0, r1) whose
    radius varies linearly from r0 at z0 to r1 at z1. Lengths m."""

    sections: tuple[tuple[float, float, float, float], ...]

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

    def lammps_data(self, density: float, lo: tuple, hi: tuple, types: int = 1) -> str:
        """A LAMMPS ``atom_style sphere`` data file in the box ``lo``–``hi`` (m); LIGGGHTS'
        ``atom_style granular`` reads the same layout. Every grain is type 1; ``types`` is
        the number of types the box declares (LIGGGHTS gives the walls' material a type of
        its own)."""
        n = len(self.radii)
        lines = [f"dem_orch packing: {n} spheres", "", f"{n} atoms", f"{types} atom types",
                 f"{lo[0]:.9g} {hi[0]:.9g} xlo xhi", f"{lo[1]:.9g} {hi[1]:.9g} ylo yhi",
                 f"{lo[2]:.9g} {hi[2]:.9g} zlo zhi", "", "Atoms # sphere", ""]
        lines += [f"{i + 1} 1 {2 * r:.9g} {density:.9g} {x:.9g} {y:.9g} {z:.9g}"
                  for i, (r, (x, y, z)) in enumerate(zip(self.radii, self.positions))]
        return "\n".join(lines) + "\n"


def class_volume_fractions(radii: np.ndarray, psd: SizeDistribution) -> list[float]:
    d = np.asarray(psd.diameters)
    cls = np.abs(2 * np.asarray(radii)[:, None] - d[None, :]).argmin(axis=1)
    vol = np.asarray(radii) ** 3
    total = vol.sum()
    return [float(vol[cls == k].sum() / total) if total > 0 else 0.0 for k in range(len(d))]


def class_counts(psd: SizeDistribution, solid_volume: float) -> list[int]:
    """Grains per class so that class k holds fraction f_k of ``solid_volume`` (m³)."""
    return [int(round(f * solid_volume / (math.pi / 6 * d ** 3)))
            for d, f in zip(psd.diameters, psd.volume_fractions)]


def place(column: Column, psd: SizeDistribution, solid_volume: float, seed: int,
          clearance: float = 0.02, max_tries: int = 20000) -> Packing:
    """Place spheres of ``psd`` totalling ``solid_volume`` (m³) at random in ``column``.

    Largest first, so the small grains fill the gaps left by the big ones; each grain keeps
    ``clearance``·r from walls and neighbours so the engine starts with no overlap.
    """
    rng = np.random.default_rng(seed)
    counts = class_counts(psd, solid_volume)
    radii = np.concatenate([np.full(n, d / 2) for d, n in
                            sorted(zip(psd.diameters, counts), reverse=True)])
    cell = 2 * radii.max() * (1 + clearance)
    grid: dict[tuple[int, int, int], list[int]] = {}
    pos = np.empty((len(radii), 3))
    z_lo = column.sections[0][0]
    batch = 64
    for i, r in enumerate(radii):
        placed = False
        for _ in range(0, max_tries, batch):
            z = rng.uniform(z_lo + r * (1 + clearance), column.z_top - r, batch)
            room = (column.radius_at(z) * 1.0) - r * (1 + clearance) / column.slope_cos(z)
            ok = room > 0
            if not ok.any():
                continue
            z, room = z[ok], room[ok]
            rho = room * np.sqrt(rng.uniform(0, 1, len(z)))
            phi = rng.uniform(0, 2 * math.pi, len(z))
            cand = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])
            for c in cand:
                key = tuple((c // cell).astype(int))
                near = [j for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                        for j in grid.get((key[0] + dx, key[1] + dy, key[2] + dz), ())]
                if near:
                    gap = np.linalg.norm(pos[near] - c, axis=1) - radii[near] - r
                    if (gap < clearance * r).any():
                        continue
                pos[i] = c
                grid.setdefault(key, []).append(i)
                placed = True
                break
            if placed:
                break
        if not placed:
            raise InputError(f"packing: could not place grain {i + 1} of {len(radii)} "
                             f"(d = {2 * r * 1e3:.1f} mm) in {max_tries} tries; lower "
                             "insert_packing or enlarge the funnel")
    return Packing(pos, radii, psd)
