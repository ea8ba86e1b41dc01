"""The U-box test (JSCE, EFNARC 2002, CECS 203 / JGJ/T 283): two vertical chambers side by
side joined at the bottom through an opening with obstacle bars, closed by a gate in the
partition. The first chamber is filled, struck off and left to stand; the gate is lifted and
the grains pass the bars into the second chamber. Results: the levels H1 and H2 of the grains'
top in the filled and the receiving chamber (from a height map over each chamber's
cross-section, with its spread), their difference H1 − H2 (EFNARC), the filling height Bh
(CECS/JSCE: the height reached in the receiving chamber), the levels against time, and a
blockage with the mass the bars hold back. Parameters with defaults from
``cases/scenes/ubox.toml``.

Geometry. Each chamber is ``chamber_width`` (x) by ``depth`` (y) inside and ``height`` high;
the chambers stand either side of a partition ``partition_thickness`` thick centred on x = 0,
whose bottom ``opening_height`` is open. The gate is a plate ``gate_thickness`` thick in the
partition's plane closing the opening, thinner than the partition so that, lifted, it slides
inside it: grains touching the partition above the opening do not touch the gate's faces as
well (coplanar faces of two walls would double those contacts' stiffness, friction and
cohesion). It is lifted at ``gate_speed`` (the study's 0.08 m/s) until its bottom clears
the opening by a largest grain, t = 0 being the start of the lift. The bars stand in the
opening against the partition's downstream face, centred in the depth at ``bar_pitch``.
Three bar rows, every dimension a parameter: "jsce1" (JSCE/CECS type 1, five Ø10 at 45 mm
centres, 35 mm clear), "jsce2" (type 2, three Ø13 at 50 mm, 37 mm clear) and "efnarc" (Ø13 at
50 mm centres, three in the 200 mm depth: the same row as jsce2). The study follows the Chinese
procedure and reports the filling height Bh, the CECS/JSCE quantity, whose type 1 obstacle
is the default.

Which height is compared with the study. The study reports Bh from 237 to 266 mm (B1: 250 mm)
and calls a smaller Bh better, which neither standard says: CECS/JSCE take a larger Bh as
better filling ability (SCC needs Bh ≥ 320 mm), EFNARC a smaller H1 − H2. A Bh of 250 mm after
a 680 mm fill is a level in the receiving chamber, not a difference of levels (H1 − H2 would
be about 180 mm, far outside EFNARC's 0–30 mm for any SCC), so the study's number is compared
with ``bh``, the receiving chamber's final level H2; H1 and H1 − H2 are reported beside it.

Periodic slice. ``slice_depth`` > 0 runs a slice that deep (y) of the box instead of the whole:
the engine's box repeats along y, with no front and back walls, and the bar row repeats at its
pitch (the slice a whole number of pitches, its bars centred in their pitches). Grains leave
through one face of the slice and enter through the other, as they would between the bars of a
row much wider than its pitch; what the slice leaves out is the front and back walls' friction
and cohesion and the wider gaps between the outer bars and those walls. It holds the grains of
``slice_depth / depth`` of the box, for that fraction of the cost.

Levels. A chamber's level is the median over a grid of cells (``cell_diameters`` largest
grains square) of the highest grain top (z + r) in each cell, over the cells of the chamber's
cross-section whose centres are inside it; its spread is the interquartile range of the cells.
A cell with no grain counts as the floor. Heights are above the floor.

Blockage. The gate is open, the grains are at rest and the receiving chamber holds less than
``blockage_share`` of the fill's mass: the bars held the flow back. It is reported with the
mass left in the first chamber, as the V-funnel's is.

Admitted size scales. Two grains side by side wedge across a gap between bars narrower than two
diameters (``min_gap_ratio``, as for the J-Ring): at the default row the real grains (10 mm)
leave the 35 mm gaps 3.5 grains wide, ×2 grains 1.75; size scales above the limit are refused.

Engines. LAMMPS: the floor and the four outer walls are planes (the box is closed and no grain
reaches their edges, so a plane gives a solid's contacts at less cost: a sixth less engine time
for the small box); the partition above the opening is a block and the gate a block that moves
up, each a convex steel solid of its own region and wall fix (as the V-funnel's), each bar a
cylinder; a periodic slice drops the front and back planes. LIGGGHTS: the box, the gate and
the bars are meshes (``dem_orch.meshes``: the box's and the gate's flat faces exactly, the bars
as prisms), the gate moved by ``move/mesh``; LIGGGHTS 3.8.0 cannot run a periodic slice.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from functools import partial
from typing import ClassVar

import numpy as np
import pandas as pd

from .. import physics as ph
from ..errors import InputError
from ..mixes import SizeDistribution
from ..packing import SlotColumn, place
from ..shapes import Bars, Panel, UBox
from .base import (CurveSpec, End, FrameAnalysis, MetricSpec, Motion, Plan, Scene, Stage,
                   StrikeOff, Wall, out_of_range, register, require_fill, require_positive,
                   require_times)
from .slump import read_sections, read_standard

#: per-atom columns the U-box metrics read (and the VTK series needs); nothing else
DUMP_COLUMNS = ("x", "y", "z", "radius", "vz")

#: the obstacle rows of the standards (m)
STANDARDS = {
    "jsce1": {"bar_count": 5, "bar_diameter": 0.010, "bar_pitch": 0.045},
    "jsce2": {"bar_count": 3, "bar_diameter": 0.013, "bar_pitch": 0.050},
    "efnarc": {"bar_count": 3, "bar_diameter": 0.013, "bar_pitch": 0.050},
}


@register
@dataclass(frozen=True)
class UBoxScene(Scene):
    """A U-box. Lengths m, speeds m/s, times s; see cases/scenes/ubox.toml.

    standard             "jsce1", "jsce2" or "efnarc": the defaults of the bar row
    chamber_width        inner width (x) of each chamber
    depth                inner depth (y) of both chambers
    slice_depth          > 0: run a periodic slice this deep of the box (module docstring);
                         0: the whole box
    height               the chambers' height above the floor
    partition_thickness  the partition between the chambers, centred on x = 0
    opening_height       the open bottom of the partition, closed by the gate
    wall_thickness       the steel behind every outer face (the solids of the region walls)
    bar_count ...        the bar row (STANDARDS), centred in the depth
    gate_speed           the gate's lift speed
    gate_thickness       the gate, < partition_thickness: it slides inside the partition
    fill_level           the strike-off height in the first chamber (default: its top)
    cell_diameters       the height map's cell, in largest grains
    blockage_share       below this share of the fill's mass in the receiving chamber at
                         rest: a blockage
    min_gap_ratio        the clear gap between bars must exceed this many largest grains
    """

    name: str
    standard: str
    chamber_width: float
    depth: float
    slice_depth: float
    height: float
    partition_thickness: float
    opening_height: float
    wall_thickness: float
    bar_count: int
    bar_diameter: float
    bar_pitch: float
    gate_speed: float
    gate_thickness: float
    insert_packing: float
    settled_packing: float
    overfill: float
    fill_level: float
    fill_min_time: float
    fill_max_time: float
    settle_after_strike: float
    flow_min_time: float
    flow_max_time: float
    rest_speed: float
    check_interval: float
    cell_diameters: float
    blockage_share: float
    curve_times: tuple[float, ...]
    min_gap_ratio: float
    calibration_speed: float
    checkpoint_interval: float

    kind: ClassVar[str] = "ubox"
    script: ClassVar[str] = "ubox"
    metrics: ClassVar[tuple[MetricSpec, ...]] = (
        MetricSpec("bh", "Bh (filling height, H2)", "mm", 1e3, experiment="bh"),
        MetricSpec("h1", "H1 (filled chamber)", "mm", 1e3),
        MetricSpec("h1_minus_h2", "H1 − H2", "mm", 1e3),
        MetricSpec("h2_spread", "H2 spread (IQR)", "mm", 1e3, compare="none"),
        MetricSpec("passed_share", "mass passed", "%", 100.0, compare="none", digits=1),
        MetricSpec("blockage", "blockage (held back)", "kg", 1.0, compare="none", digits=3,
                   missing="none"),
        MetricSpec("fill_mass", "filled mass", "kg", 1.0, compare="none", digits=3),
        MetricSpec("fill_packing", "fill solid fraction", "%", 100.0, compare="none",
                   digits=1),
    )

    @property
    def curve(self) -> CurveSpec:
        """H2 against time, sampled by the regression at the scene's ``curve_times``: the
        small box levels out in about a second, the standard one in several."""
        return CurveSpec("h2", "receiving-chamber level H2", "mm", 1e3,
                         times=self.curve_times)

    def __post_init__(self) -> None:
        bad = partial(out_of_range, self)
        if self.standard not in STANDARDS:
            raise bad("standard", " or ".join(f'"{k}"' for k in STANDARDS))
        require_positive(self, [f.name for f in fields(self)
                                if f.name not in ("name", "standard", "bar_count",
                                                  "curve_times", "slice_depth")])
        require_times(self, "curve_times")
        if type(self.bar_count) is not int or self.bar_count < 0:
            raise bad("bar_count", "a whole number >= 0")
        if self.opening_height >= self.height:
            raise bad("opening_height", f"< height ({self.height:g} m): the partition must "
                      "stand above the opening")
        if self.bar_count and self.bar_span > self.depth:
            raise InputError(f"scene {self.name}: {self.bar_count} bars of "
                             f"{1e3 * self.bar_diameter:g} mm at {1e3 * self.bar_pitch:g} mm "
                             f"centres span {1e3 * self.bar_span:.0f} mm, more than the "
                             f"{1e3 * self.depth:.0f} mm depth; use fewer bars or a smaller "
                             "bar_pitch")
        if self.bar_count > 1 and self.bar_pitch <= self.bar_diameter:
            raise bad("bar_pitch", f"> bar_diameter ({self.bar_diameter:g} m): bars must not "
                      "touch")
        if not (math.isfinite(self.slice_depth) and 0 <= self.slice_depth <= self.depth):
            raise bad("slice_depth", f"0 (the whole box) or > 0 and <= depth ({self.depth:g} "
                      "m)")
        if self.slice_depth:
            pitches = self.slice_depth / self.bar_pitch
            if self.bar_count < 2 or abs(pitches - round(pitches)) > 1e-6:
                raise InputError(f"scene {self.name}: a periodic slice of "
                                 f"{1e3 * self.slice_depth:g} mm must hold whole bar pitches "
                                 f"({1e3 * self.bar_pitch:g} mm) of a row of two or more "
                                 f"bars; use slice_depth = k × {self.bar_pitch:g} or 0")
        if self.gate_thickness >= self.partition_thickness:
            raise bad("gate_thickness", f"< partition_thickness ({self.partition_thickness:g} "
                      "m): the lifted gate slides inside the partition")
        if self.fill_level > self.height:
            raise InputError(f"scene {self.name}: the chamber is {self.height:g} m high and "
                             f"cannot hold a fill to fill_level = {self.fill_level:g} m; use "
                             f"fill_level <= {self.height:g}")
        if self.fill_level <= self.opening_height:
            raise bad("fill_level", f"> opening_height ({self.opening_height:g} m): the fill "
                      "must stand above the opening")
        require_fill(self, "chamber")
        if self.flow_min_time >= self.flow_max_time:
            raise bad("flow_min_time", f"< flow_max_time ({self.flow_max_time})")
        if not self.blockage_share < 1.0:
            raise bad("blockage_share", "< 1 (a share of the fill's mass)")
        if self.min_gap_ratio < 1.0:
            raise bad("min_gap_ratio", ">= 1 (a grain must fit between the bars)")

    # --- geometry ---
    @property
    def run_depth(self) -> float:
        """The depth (m, y) the engine models: the slice's, or the whole box's."""
        return self.slice_depth or self.depth

    @property
    def bar_span(self) -> float:
        """Depth (m) the bar row takes, outer face to outer face."""
        return (self.bar_count - 1) * self.bar_pitch + self.bar_diameter

    @property
    def half_partition(self) -> float:
        return self.partition_thickness / 2

    def chamber_x(self, which: int) -> tuple[float, float]:
        """The inner x range (m) of chamber 1 (filled, x < 0) or 2 (receiving, x > 0)."""
        h, w = self.half_partition, self.chamber_width
        return (-h - w, -h) if which == 1 else (h, h + w)

    def bars(self, z0: float) -> Bars | None:
        """The bar row from the floor ``z0`` (m) to the opening's top, against the
        partition's downstream face (None without bars); in a periodic slice, the bars of
        its pitches."""
        if not self.bar_count:
            return None
        r = self.bar_diameter / 2
        x = self.half_partition + r
        count = round(self.slice_depth / self.bar_pitch) if self.slice_depth else self.bar_count
        first = -(count - 1) * self.bar_pitch / 2
        centres = tuple((x, first + k * self.bar_pitch) for k in range(count))
        return Bars(centres, r, z0, z0 + self.opening_height)

    def clear_gap(self) -> float:
        """The clear gap (m) between neighbouring bars, or between the row and the front and
        back walls when there is one bar (or none: the opening's depth); in a periodic slice,
        between a bar and its neighbour's image."""
        if self.slice_depth:
            return self.bar_pitch - self.bar_diameter
        if self.bar_count == 0:
            return self.depth
        if self.bar_count == 1:
            return (self.depth - self.bar_diameter) / 2
        return self.bar_pitch - self.bar_diameter

    def largest_size_scale(self, d_max: float) -> float:
        """The coarsest size scale whose largest grain (``d_max``, m, unscaled) leaves the
        gap between bars min_gap_ratio grains wide (see the module)."""
        return self.clear_gap() / (self.min_gap_ratio * d_max)

    def check(self, model) -> None:
        """Refuse a bar row no real grain passes and a size scale whose grains would wedge
        between the bars (module docstring)."""
        real, d_max = model.case.psd.d_max, model.psd.d_max
        gap, need = self.clear_gap(), self.min_gap_ratio
        if gap < need * real:
            raise InputError(f"scene {self.name}: the bars leave {1e3 * gap:.0f} mm gaps, "
                             f"{gap / real:.2f} largest grains wide even at real size (needs "
                             f"{need:g}); use fewer bars or a wider bar_pitch")
        if gap < need * d_max * (1 - 1e-9):
            # The limit rounded down to 0.01, but not below a limit that is a round number.
            limit = math.floor(self.largest_size_scale(real) * 100 + 1e-6) / 100
            raise InputError(f"scene {self.name}: at size_scale "
                             f"{model.case.fidelity.size_scale:g} the largest grain "
                             f"({1e3 * d_max:.1f} mm) leaves the {1e3 * gap:.0f} mm gaps "
                             f"between the bars only {gap / d_max:.2f} grains wide (needs "
                             f"{need:g}); use size_scale <= {limit:g}")

    def z_floor(self, psd: SizeDistribution) -> float:
        """The floor's height (m): one largest grain above the box's bottom."""
        return psd.d_max

    def filling_column(self, psd: SizeDistribution) -> tuple[SlotColumn, float, float]:
        """The container grains are placed in (the first chamber and a collar above it, at
        least one largest grain high, centred on x = 0), the x offset (m) that moves it into
        the chamber, and the solid volume (m³) to place."""
        z0 = self.z_floor(psd)
        area = self.chamber_width * self.run_depth
        solid = area * self.fill_level * self.settled_packing * self.overfill
        top = z0 + max(solid / self.insert_packing / area, self.height + psd.d_max)
        w = self.chamber_width / 2
        lo, hi = self.chamber_x(1)
        return SlotColumn(((z0, top, w, w),), self.run_depth), (lo + hi) / 2, solid

    def gate_travel(self, psd: SizeDistribution) -> float:
        """How far (m) the gate is lifted: its bottom clears the opening by a largest
        grain."""
        return self.opening_height + psd.d_max

    # --- the seam ---
    def impact_speed(self) -> float:
        return self.calibration_speed

    def walls(self, psd: SizeDistribution) -> tuple[Wall, ...]:
        """The box (floor, outer walls and the partition above the opening; standing to the
        end), the gate (lifted from the start of the flow) and the bars. The walls stand as
        high as the loose fill placed before the strike-off: above the chambers' height they
        are the filling collar, with nothing left to hold after the strike-off."""
        z0 = self.z_floor(psd)
        column, _, _ = self.filling_column(psd)
        box = UBox(self.chamber_width, self.run_depth, max(column.z_top, z0 + self.height),
                   self.partition_thickness, self.opening_height, z0, self.wall_thickness,
                   closed_y=not self.slice_depth)
        travel = self.gate_travel(psd)
        # In the partition's plane, reaching into its steel above the opening by the lift's
        # travel, so no gap opens between gate and partition while it rises; its faces stand
        # back from the partition's, so grains above the opening touch the partition only.
        g, d = self.gate_thickness / 2, self.run_depth / 2
        gate = Panel((-g, -d, z0), (g, d, z0 + self.opening_height + travel))
        lift = Motion("flow", (0.0, 0.0, self.gate_speed), travel / self.gate_speed)
        walls = [Wall("box", box), Wall("gate", gate, lift)]
        bars = self.bars(z0)
        if bars is not None:
            walls.append(Wall("bars", bars))
        return tuple(walls)

    def stages(self, psd: SizeDistribution) -> tuple[Stage, ...]:
        """Fill until at rest with the gate closed; strike off at fill_level and let stand;
        lift the gate (t = 0) and run until the grains are at rest."""
        z0 = self.z_floor(psd)
        return (Stage("fill", End("rest", self.fill_max_time, self.fill_min_time,
                                  self.rest_speed, "[filling] max_time")),
                Stage("strike", End("time", self.settle_after_strike),
                      (StrikeOff(z0 + self.fill_level),)),
                Stage("flow", End("rest", self.flow_max_time, self.flow_min_time,
                                  self.rest_speed, "[flow] max_time")))

    def box(self, psd: SizeDistribution, column_top: float) -> tuple[tuple, tuple]:
        """Lowest and highest corner (m): the chambers and their steel with a largest grain
        of room, from z = 0 (a grain below the floor) to above the collar; along y a
        periodic slice's own depth."""
        d, t = psd.d_max, self.wall_thickness
        x = self.half_partition + self.chamber_width + t + d
        y = self.slice_depth / 2 if self.slice_depth else self.depth / 2 + t + d
        return (-x, -y, 0.0), (x, y, max(column_top, self.z_floor(psd) + self.height) + d)

    def plan(self, model) -> Plan:
        # Refused before the grains are placed: a fine packing of a refused scale is costly.
        self.check(model)
        psd = model.psd
        column, dx, solid = self.filling_column(psd)
        packing = place(column, psd, solid, model.case.seed)
        packing = replace(packing, positions=packing.positions + np.array([dx, 0.0, 0.0]))
        from .slump import LOST_FRACTION_LIMIT
        return Plan(box=self.box(psd, column.z_top), packing=packing, walls=self.walls(psd),
                    stages=self.stages(psd), t0_stage="flow", dump_columns=DUMP_COLUMNS,
                    lost_limit=LOST_FRACTION_LIMIT, script=self.script,
                    periodic="y" if self.slice_depth else "")

    def drop_height(self, model) -> float:
        """The loose fill compacts from insert_packing to settled_packing: its top falls from
        the collar's top to the level that holds the placed grains at settled_packing."""
        column, _, solid = self.filling_column(model.psd)
        return column.z_top - column.level_of(solid / self.settled_packing)

    def analysis(self, model, plan: Plan) -> "UBoxAnalysis":
        z0 = self.z_floor(model.psd)
        return UBoxAnalysis(z_floor=z0, chambers=(self.chamber_x(1), self.chamber_x(2)),
                            depth=self.run_depth,
                            cell=self.cell_diameters * model.psd.d_max,
                            density=model.case.glass.density,
                            fill_volume=self.chamber_width * self.run_depth * self.fill_level,
                            blockage_share=self.blockage_share)

    def as_dict(self) -> dict:
        return {"kind": self.kind} | asdict(self)

    def replace(self, **changes) -> "UBoxScene":
        return replace(self, **changes)

    @classmethod
    def from_data(cls, name: str, data: dict, where: str, overrides: dict) -> "UBoxScene":
        """[bars] names the ``standard``; its three numbers may each be given to override
        it. [filling] ``level`` (the strike-off height) defaults to the chamber's height:
        filled full."""
        data, standard, bars, level = read_standard(name, data, where, overrides, "bars",
                                                    STANDARDS)
        values = read_sections(SECTIONS, data, where, overrides)
        level = overrides.pop("fill_level", level if level is not None else values["height"])
        times = values["curve_times"]
        values["curve_times"] = tuple(times) if isinstance(times, list) else times
        return cls(name=name, standard=standard, fill_level=level, **bars, **values)


SECTIONS = {
    "geometry": {"chamber_width": "chamber_width", "depth": "depth",
                 "slice_depth": "slice_depth", "height": "height",
                 "partition_thickness": "partition_thickness",
                 "opening_height": "opening_height", "wall_thickness": "wall_thickness"},
    "bars": {"min_gap_ratio": "min_gap_ratio"},
    "gate": {"speed": "gate_speed", "thickness": "gate_thickness"},
    "filling": {"insert_packing": "insert_packing", "settled_packing": "settled_packing",
                "overfill": "overfill", "min_time": "fill_min_time",
                "max_time": "fill_max_time", "settle_after_strike": "settle_after_strike"},
    "flow": {"min_time": "flow_min_time", "max_time": "flow_max_time",
             "rest_speed": "rest_speed", "check_interval": "check_interval"},
    "metrics": {"cell_diameters": "cell_diameters", "blockage_share": "blockage_share",
                "curve_times": "curve_times"},
    "calibration": {"impact_speed": "calibration_speed"},
    "output": {"checkpoint_interval": "checkpoint_interval"},
}


def level(x: np.ndarray, y: np.ndarray, top: np.ndarray, x_range: tuple[float, float],
          depth: float, cell: float, floor: float) -> tuple[float, float]:
    """(median, interquartile range) in m above ``floor`` of the highest grain top over the
    cells (about ``cell`` m square) of the cross-section ``x_range`` × (−depth/2, depth/2);
    ``top`` is each grain's z + r. A cell no grain's centre falls in stands at the floor."""
    lo, hi = x_range
    nx = max(1, round((hi - lo) / cell))
    ny = max(1, round(depth / cell))
    inside = (x >= lo) & (x < hi) & (np.abs(y) < depth / 2)
    ix = np.clip(((x[inside] - lo) / (hi - lo) * nx).astype(int), 0, nx - 1)
    iy = np.clip(((y[inside] + depth / 2) / depth * ny).astype(int), 0, ny - 1)
    tops = np.full(nx * ny, floor)
    np.maximum.at(tops, ix * ny + iy, top[inside])
    q1, med, q3 = np.percentile(tops - floor, [25, 50, 75])
    return float(med), float(q3 - q1)


@dataclass
class UBoxAnalysis(FrameAnalysis):
    """U-box metrics; lengths m, masses kg, times s from the start of the gate's lift.

    z_floor         the floor's height
    chambers        the inner x ranges of the filled and the receiving chamber
    depth           the chambers' depth along y
    cell            the height map's cell size
    density         the grains' density, kg/m³
    fill_volume     the first chamber's volume up to the strike-off (m³)
    blockage_share  below this share of the fill's mass in the receiving chamber at rest:
                    blocked
    """

    z_floor: float
    chambers: tuple[tuple[float, float], tuple[float, float]]
    depth: float
    cell: float
    density: float
    fill_volume: float
    blockage_share: float = 0.1

    def per_frame(self, t: float, frame) -> dict:
        """Each chamber's level and its spread, and the mass in each (grain centres in its
        x range; the grains in the opening between the chambers count for neither)."""
        pos, r = frame.positions, frame["radius"]
        x, y, top = pos[:, 0], pos[:, 1], pos[:, 2] + r
        mass = ph.sphere_mass(r, self.density)
        row = {"t": t}
        for k, (lo, hi) in enumerate(self.chambers, start=1):
            h, spread = level(x, y, top, (lo, hi), self.depth, self.cell, self.z_floor)
            inside = (x >= lo) & (x < hi)
            row |= {f"h{k}": h, f"h{k}_spread": spread, f"mass{k}": float(mass[inside].sum())}
        row["grains"] = len(r)
        return row

    def conclude(self, curve: pd.DataFrame, frames=()) -> dict:
        last = curve.iloc[-1]
        m1, m2 = float(curve["mass1"].iloc[0]), float(last["mass2"])
        total = float(curve["mass1"].iloc[0] + curve["mass2"].iloc[0])
        passed = m2 / total if total > 0 else 0.0
        blocked = passed < self.blockage_share
        return {"bh": float(last["h2"]), "h1": float(last["h1"]), "h2": float(last["h2"]),
                "h1_minus_h2": float(last["h1"] - last["h2"]),
                "h1_spread": float(last["h1_spread"]), "h2_spread": float(last["h2_spread"]),
                "passed_share": passed, "blockage": float(last["mass1"]) if blocked else None,
                "fill_mass": m1, "fill_grains": int(curve["grains"].iloc[0]),
                "fill_packing": m1 / self.density / self.fill_volume,
                "flow_time": float(last["t"])}
