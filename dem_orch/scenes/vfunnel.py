"""The V-funnel test (EN 12350-9; EFNARC, JSCE and the Chinese JGJ/T 283 / CECS 203): a
funnel of constant depth filled, struck off at the top and left to stand with its bottom gate
closed; the gate is removed and the grains flow out. Results: the discharged mass fraction
against time, the steady mass flow rate, the outflow time T_V three ways, and a blockage with
the mass it retains. Parameters with defaults from ``cases/scenes/vfunnel.toml``.

Geometry. Two standards: JSCE (adopted by EFNARC and by the Chinese procedure the study
follows) 490 mm wide at the top, tapering over 425 mm to a 65 × 75 mm outlet 150 mm high
(9.58 L); EN 12350-9 515 mm over 450 mm to the same outlet (10.52 L). ``standard`` picks one
and any dimension given in the scene file overrides it. The study fills the funnel, strikes
it off, lets it stand and times the outflow until all has flowed out, as the Chinese texts
do with their funnel of "about 10 L": the JSCE funnel is the default.

Where it stands. The outlet's mouth (the gate's face) is at ``z_exit``, above the sink
(``End.sink``) by ``sink_diameters`` largest grains: grains that have left the outlet by
that much are deleted. Below the sink the box leaves room for a grain to fall for one check
interval from the top of the fill, so the last grains are still in the frame the run ends on.

T_V. Three readings of "the funnel is empty":

- ``t_v``: the outlet is clear: the grains left in its projected column (centres within
  the outlet's footprint, above the mouth) hide less than ``clear_share`` (a quarter) of
  its area, so one looking down through the funnel sees through it. This is how the end is
  judged in practice: EN 12350-9 times until one can see vertically through the funnel, and
  "until all has flowed out" (JSCE, the Chinese procedure, the study) is judged from above
  the same way, paste clinging to the walls not counted. It is the one compared with the
  study's 6.5 s for B1. The share allows for the few grains cohesion holds in the outlet's
  corners for good (8 to 14 grains, under a tenth of the outlet, in a full funnel at size
  scale 1.3 on LIGGGHTS), while the fill standing over an arch hides the outlet many times
  over (15 times in that funnel while it flows); the strict reading, no grain centre left in
  the column, is kept as ``t_v_column_empty``.
- ``t_v_99``: 99 % (``empty_fraction``) of the filled mass has left the outlet; robust
  against a few grains held on the walls by cohesion.
- ``t_v_all``: the last grain has left; a single grain stuck anywhere delays it
  indefinitely, so it is reported, not compared.

A blockage is an outflow that stops (no grain leaving for ``blockage_time``, or the run
ending at rest) while the outlet is not clear: an arch over it, with the fill above. It is
reported with the mass it retains, and no T_V. Grains held on the walls with the outlet
clear are a residue, not a blockage.

Admitted size scales. Spheres discharged through an orifice jam by arching: in three
dimensions the mean number of spheres that flow between two jams diverges as the outlet
approaches about five sphere diameters (Zuriguel et al., Phys. Rev. E 71, 051303, 2005,
4.94 for beads through a circular outlet); below it every discharge ends in a jam after a
finite number of grains, and cohesion only widens that range. The real grains leave the
65 mm outlet 6.5 diameters of the largest (10 mm) grain; coarsened ×2 they would leave 3.25,
so a model that blocks would block for a numerical reason. A size scale whose largest grain
leaves the smaller side of the outlet fewer than ``min_outlet_ratio`` (5) diameters is
refused: the standard funnels admit ×1.3 at most.

Model stiffness. The fill's weight goes to the front and back walls 75 mm apart through
force chains that load the smallest grains with a few newtons; at the presets' model shear
modulus of 1e7 Pa that overlaps them by 12 % of their radius (a full JSCE funnel at size
scale 1.3), which the overlap check after the run refuses. 2e7 Pa brings it to 7.5 %.

Engines. LAMMPS has only analytic region walls, and a union or intersection of regions gives
wrong forces at convex edges (a union of the funnel's solids blows a single grain up,
non-numeric coordinates, at its first wall contact). So every face is a face of one convex
steel solid (``shapes.VFunnel.solids``: a block under each sloped wall for the outlet, a
leaning prism for each sloped wall, a block each for front and back), each its own
``side out`` region and wall fix; the gate is a block, the collar four. Solids meet only
inside the steel or in concave corners (two real faces, two real contacts), except at the
convex bend from a sloped wall to its outlet wall, where both solids' edges lie on the bend:
a grain within about √(2Rδ) of it (under a millimetre) touches both, a stiffer contact, never
a gap. Single grains dropped over every seam neither pass into a wall nor gain energy, and
none stays at a bend or on a face (tests/integration/test_vfunnel_seams.py). LIGGGHTS takes
the funnel as one conforming STL of 16 triangles, the gate and the collar as meshes of their
own; there the cohesion of two contacts holds the smallest grains (6 mm at size scale 2) in
a concave corner, as it does between two separate plane meshes, which LAMMPS' DMT walls do
not.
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
from ..metrics import first_crossing
from ..mixes import SizeDistribution
from ..packing import SlotColumn, place
from ..shapes import Gate, RectTube, VFunnel
from .base import (CurveSpec, End, FrameAnalysis, MetricSpec, Plan, Scene, Stage, StrikeOff, Wall,
                   out_of_range, register, require_fill, require_positive, require_times)
from .slump import read_sections, read_standard

#: per-atom columns the V-funnel metrics read (and the VTK series needs); nothing else
DUMP_COLUMNS = ("x", "y", "z", "radius", "vz")

#: the funnels of the standards (m): EN 12350-9, and JSCE as EFNARC and the Chinese
#: procedure adopted it
STANDARDS = {
    "jsce": {"top_width": 0.490, "taper_height": 0.425, "outlet_width": 0.065,
             "outlet_height": 0.150, "depth": 0.075},
    "en": {"top_width": 0.515, "taper_height": 0.450, "outlet_width": 0.065,
           "outlet_height": 0.150, "depth": 0.075},
}


@register
@dataclass(frozen=True)
class VFunnelScene(Scene):
    """A V-funnel. Lengths m, speeds m/s, times s; see cases/scenes/vfunnel.toml.

    standard            "jsce" or "en": the defaults of the five dimensions
    top_width ... depth the funnel (STANDARDS), the outlet ``outlet_width`` × ``depth``
    wall_thickness      the steel behind each face (the solids of LAMMPS' region walls)
    gate_width          the gate plate's width along x, under the outlet
    fill_level          the strike-off height above the outlet's mouth (the funnel's top:
                        filled full)
    sink_diameters      grains this many largest diameters below the mouth are deleted
    empty_fraction      t_v_99's share of the filled mass gone
    steady_low/high     the steady flow rate is fitted while this share has gone
    clear_share         the outlet is clear when grains over it hide less of it than this
    blockage_time       no outflow for this long with the outlet not clear: a blockage
    min_outlet_ratio    the outlet's smaller side must exceed this many largest grains
    """

    name: str
    standard: str
    top_width: float
    taper_height: float
    outlet_width: float
    outlet_height: float
    depth: float
    wall_thickness: float
    gate_width: float
    insert_packing: float
    settled_packing: float
    overfill: float
    fill_level: float
    fill_min_time: float
    fill_max_time: float
    settle_after_strike: float
    sink_diameters: float
    discharge_min_time: float
    discharge_max_time: float
    rest_speed: float
    check_interval: float
    empty_fraction: float
    clear_share: float
    steady_low: float
    steady_high: float
    blockage_time: float
    curve_times: tuple[float, ...]
    min_outlet_ratio: float
    calibration_speed: float
    checkpoint_interval: float

    kind: ClassVar[str] = "vfunnel"
    script: ClassVar[str] = "vfunnel"
    metrics: ClassVar[tuple[MetricSpec, ...]] = (
        MetricSpec("t_v", "T_V (outlet clear)", "s", 1.0, experiment="t_v", digits=2,
                   missing="not reached"),
        MetricSpec("t_v_99", "T_V (99 % out)", "s", 1.0, digits=2, missing="not reached"),
        MetricSpec("t_v_all", "T_V (last grain out)", "s", 1.0, compare="none", digits=2,
                   missing="not reached"),
        MetricSpec("flow_rate", "steady mass flow", "kg/s", 1.0, digits=3),
        MetricSpec("blockage", "blockage (retained)", "kg", 1.0, compare="none", digits=3,
                   missing="none"),
        MetricSpec("fill_mass", "filled mass", "kg", 1.0, compare="none", digits=3),
        MetricSpec("fill_packing", "fill solid fraction", "%", 100.0, compare="none",
                   digits=1),
        MetricSpec("funnel_volume", "funnel volume", "L", 1e3, compare="none", digits=2),
    )

    @property
    def curve(self) -> CurveSpec:
        """The discharged mass fraction against time, sampled by the regression at the
        scene's ``curve_times``: the small funnel empties in a quarter of a second, the
        standard one in a few seconds."""
        return CurveSpec("discharged", "discharged mass", "%", 100.0, times=self.curve_times)

    def __post_init__(self) -> None:
        bad = partial(out_of_range, self)
        if self.standard not in STANDARDS:
            raise bad("standard", " or ".join(f'"{k}"' for k in STANDARDS))
        require_positive(self, [f.name for f in fields(self)
                                if f.name not in ("name", "standard", "curve_times")])
        require_times(self, "curve_times")
        if self.top_width <= self.outlet_width:
            raise bad("top_width", f"> outlet_width ({self.outlet_width:g} m): the walls "
                      "must slope out from the outlet")
        if self.gate_width > self.top_width:
            raise InputError(f"scene {self.name}: the gate ({self.gate_width:g} m) is wider "
                             f"than the funnel ({self.top_width:g} m at its top); use "
                             f"outlet_width ({self.outlet_width:g}) <= gate_width <= "
                             f"top_width ({self.top_width:g})")
        if self.gate_width < self.outlet_width:
            raise bad("gate_width", f">= outlet_width ({self.outlet_width:g} m): the gate "
                      "must close the outlet")
        if self.fill_level > self.height:
            raise InputError(f"scene {self.name}: the funnel is {self.height:g} m high and "
                             f"cannot hold a fill to fill_level = {self.fill_level:g} m; use "
                             f"fill_level <= {self.height:g}")
        require_fill(self, "funnel")
        if self.discharge_min_time >= self.discharge_max_time:
            raise bad("discharge_min_time", f"< discharge_max_time ({self.discharge_max_time})")
        if not self.empty_fraction < 1.0:
            raise bad("empty_fraction", "< 1 (a share of the filled mass)")
        if not self.clear_share < 1.0:
            raise bad("clear_share", "< 1 (a share of the outlet's area)")
        if not self.steady_low < self.steady_high < 1.0:
            raise bad("steady_low", f"< steady_high ({self.steady_high}) < 1")
        if self.min_outlet_ratio < 1.0:
            raise bad("min_outlet_ratio", ">= 1 (a grain must fit through the outlet)")

    # --- geometry ---
    @property
    def height(self) -> float:
        return self.outlet_height + self.taper_height

    @property
    def outlet_side(self) -> float:
        """The outlet's smaller side (m): the span an arch over it must bridge."""
        return min(self.outlet_width, self.depth)

    def funnel(self, z_exit: float = 0.0) -> VFunnel:
        return VFunnel(self.top_width, self.taper_height, self.outlet_width,
                       self.outlet_height, self.depth, z_exit, self.wall_thickness)

    @property
    def funnel_volume(self) -> float:
        """Inner volume (m³) of the funnel."""
        return self.funnel().volume

    @property
    def fill_volume(self) -> float:
        """Inner volume (m³) up to fill_level."""
        f = self.funnel()
        return f.volume_below(f.z0 + self.fill_level)

    def levels(self, psd: SizeDistribution) -> tuple[float, float]:
        """Heights (m) of the sink and of the outlet's mouth for grains of ``psd`` (as
        modelled). Below the sink the box (from -d_max) leaves room for a fall of one check
        interval at the speed of a grain dropped from the top of the fill, and a grain."""
        d = psd.d_max
        depth = self.sink_diameters * d
        drop = self.fill_level + d + depth
        dt = self.check_interval
        fall = math.sqrt(2 * ph.G_EARTH * drop) * dt + ph.G_EARTH * dt * dt / 2
        sink = fall + d
        return sink, sink + depth

    def filling_column(self, psd: SizeDistribution) -> tuple[SlotColumn, float]:
        """The container grains are placed in before they settle (the funnel and a collar
        above it, at least one largest grain high) and the solid volume (m³) to place."""
        _, z0 = self.levels(psd)
        solid = self.fill_volume * self.settled_packing * self.overfill
        room = solid / self.insert_packing - self.funnel_volume
        collar = max(room / (self.top_width * self.depth), psd.d_max)
        wo, wt = self.outlet_width / 2, self.top_width / 2
        zo, z1 = z0 + self.outlet_height, z0 + self.height
        sections = ((z0, zo, wo, wo), (zo, z1, wo, wt), (z1, z1 + collar, wt, wt))
        return SlotColumn(sections, self.depth), solid

    def largest_size_scale(self, d_max: float) -> float:
        """The coarsest size scale whose largest grain (``d_max``, m, unscaled) leaves the
        outlet's smaller side min_outlet_ratio grains wide (see the module)."""
        return self.outlet_side / (self.min_outlet_ratio * d_max)

    def check(self, model) -> None:
        """Refuse an outlet no real grain passes, one that jams even the real grains, and a
        size scale whose grains would arch over the outlet (module docstring)."""
        real = model.case.psd.d_max
        side = self.outlet_side
        need = self.min_outlet_ratio
        if side < real:
            raise InputError(f"scene {self.name}: the {1e3 * self.outlet_width:.0f} × "
                             f"{1e3 * self.depth:.0f} mm outlet is smaller than the largest "
                             f"grain ({1e3 * real:.0f} mm); widen it to at least "
                             f"{1e3 * need * real:.0f} mm ({need:g} grains)")
        if side < need * real:
            raise InputError(f"scene {self.name}: the {1e3 * side:.0f} mm outlet is only "
                             f"{side / real:.2f} largest grains wide even at real size (needs "
                             f"{need:g}, or the grains arch over it); widen it to at least "
                             f"{1e3 * need * real:.0f} mm")
        d_max = model.psd.d_max
        if side < need * d_max * (1 - 1e-9):
            limit = math.floor(self.largest_size_scale(real) * 100) / 100
            raise InputError(f"scene {self.name}: at size_scale "
                             f"{model.case.fidelity.size_scale:g} the largest grain "
                             f"({1e3 * d_max:.1f} mm) leaves the {1e3 * side:.0f} mm outlet "
                             f"only {side / d_max:.2f} grains wide (spheres arch over an "
                             f"outlet under {need:g}); use size_scale <= {limit:g}")

    # --- the seam ---
    def impact_speed(self) -> float:
        return self.calibration_speed

    def walls(self, psd: SizeDistribution) -> tuple[Wall, ...]:
        """The funnel (standing to the end), its gate (removed when the discharge starts)
        and the filling collar (removed with the strike-off). ``psd`` as modelled."""
        column, _ = self.filling_column(psd)
        (z0, _, _, _), _, (c0, c1, _, _) = column.sections
        t = self.wall_thickness
        return (Wall("funnel", self.funnel(z0)),
                # Under the front and back walls' feet too, so no grain finds the edge of
                # the gate's face at the outlet's front and back.
                Wall("gate", Gate(self.gate_width, self.depth + 2 * t, z0, t),
                     removed_after="strike"),
                Wall("collar", RectTube(self.top_width, self.depth, c0, c1, t),
                     removed_after="fill"))

    def snapshot_time(self, curve: pd.DataFrame) -> float | None:
        """When half the mass has left: the flow through the taper and the outlet, which the
        empty funnel at the end no longer shows (a blockage never gets there: its final,
        retained state is shown)."""
        return first_time(curve["t"].to_numpy(), curve["discharged"].to_numpy() >= 0.5)

    def stages(self, psd: SizeDistribution) -> tuple[Stage, ...]:
        """Fill until at rest with the gate closed; strike off at fill_level and let stand;
        remove the gate (t = 0) and run until no grain is left above the sink, or the grains
        are at rest (a blockage)."""
        sink, z0 = self.levels(psd)
        return (Stage("fill", End("rest", self.fill_max_time, self.fill_min_time,
                                  self.rest_speed, "[filling] max_time")),
                Stage("strike", End("time", self.settle_after_strike),
                      (StrikeOff(z0 + self.fill_level),)),
                Stage("discharge", End("drained", self.discharge_max_time,
                                       self.discharge_min_time, self.rest_speed,
                                       "[discharge] max_time", sink=sink)))

    def box(self, psd: SizeDistribution, column_top: float) -> tuple[tuple, tuple]:
        """Lowest and highest corner (m): the funnel and its steel with a largest grain of
        room, from one grain below z = 0 (the sink's fall room) to above the collar."""
        d = psd.d_max
        x = self.top_width / 2 + self.wall_thickness + d
        y = self.depth / 2 + self.wall_thickness + d
        return (-x, -y, -d), (x, y, column_top + d)

    def plan(self, model) -> Plan:
        # Refused before the grains are placed: a fine packing of a refused scale is costly.
        self.check(model)
        psd = model.psd
        column, solid = self.filling_column(psd)
        return Plan(box=self.box(psd, column.z_top),
                    packing=place(column, psd, solid, model.case.seed),
                    walls=self.walls(psd), stages=self.stages(psd), t0_stage="discharge",
                    dump_columns=DUMP_COLUMNS, lost_limit=None, script=self.script)

    def drop_height(self, model) -> float:
        """The loose fill compacts from insert_packing to settled_packing: its top falls from
        the collar's top to the level that holds the placed grains at settled_packing. The
        funnel widens upward, so that is less than the slump's share of the column's
        height."""
        column, solid = self.filling_column(model.psd)
        return column.z_top - column.level_of(solid / self.settled_packing)

    def analysis(self, model, plan: Plan) -> "VFunnelAnalysis":
        funnel = next(w.shape for w in plan.walls if w.name == "funnel")
        return VFunnelAnalysis(z_exit=funnel.z0, outlet_width=self.outlet_width,
                               depth=self.depth, density=model.case.glass.density,
                               funnel_volume=self.funnel_volume,
                               fill_volume=self.fill_volume,
                               empty_fraction=self.empty_fraction,
                               clear_share=self.clear_share,
                               steady=(self.steady_low, self.steady_high),
                               blockage_time=self.blockage_time)

    def as_dict(self) -> dict:
        return {"kind": self.kind} | asdict(self)

    def replace(self, **changes) -> "VFunnelScene":
        return replace(self, **changes)

    @classmethod
    def from_data(cls, name: str, data: dict, where: str, overrides: dict) -> "VFunnelScene":
        """[geometry] names the ``standard``; its five dimensions may each be given to
        override it. [filling] ``level`` (the strike-off height) defaults to the funnel's
        height: filled full."""
        data, standard, dims, level = read_standard(name, data, where, overrides, "geometry",
                                                    STANDARDS)
        values = read_sections(SECTIONS, data, where, overrides)
        times = values["curve_times"]
        values["curve_times"] = tuple(times) if isinstance(times, list) else times
        height = dims["outlet_height"] + dims["taper_height"]
        level = overrides.pop("fill_level", level if level is not None else height)
        return cls(name=name, standard=standard, fill_level=level, **dims, **values)


SECTIONS = {
    "geometry": {"wall_thickness": "wall_thickness", "gate_width": "gate_width"},
    "filling": {"insert_packing": "insert_packing", "settled_packing": "settled_packing",
                "overfill": "overfill", "min_time": "fill_min_time",
                "max_time": "fill_max_time", "settle_after_strike": "settle_after_strike"},
    "discharge": {"sink_diameters": "sink_diameters", "min_time": "discharge_min_time",
                  "max_time": "discharge_max_time", "rest_speed": "rest_speed",
                  "check_interval": "check_interval"},
    "metrics": {"empty_fraction": "empty_fraction", "clear_share": "clear_share",
                "steady_low": "steady_low",
                "steady_high": "steady_high", "blockage_time": "blockage_time",
                "curve_times": "curve_times", "min_outlet_ratio": "min_outlet_ratio"},
    "calibration": {"impact_speed": "calibration_speed"},
    "output": {"checkpoint_interval": "checkpoint_interval"},
}


@dataclass
class VFunnelAnalysis(FrameAnalysis):
    """V-funnel metrics; lengths m, masses kg, times s from the gate's removal.

    z_exit          height of the outlet's mouth: a grain whose centre is below it has left
    outlet_width    the outlet's width along x: its projected column is |x| < outlet_width/2,
                    |y| < depth/2 above the mouth
    depth           the funnel's depth along y
    density         the grains' density, kg/m³
    funnel_volume   the funnel's inner volume and the volume up to the strike-off (m³)
    empty_fraction  t_v_99's share of the filled mass gone
    clear_share     the outlet is clear when the grains in its column hide less of it
    steady          (low, high) shares gone between which the mass flow rate is fitted
    blockage_time   no grain leaving for this long (s) with the outlet not clear: blocked
    """

    z_exit: float
    outlet_width: float
    depth: float
    density: float
    funnel_volume: float
    fill_volume: float
    empty_fraction: float = 0.99
    clear_share: float = 0.1
    steady: tuple[float, float] = (0.2, 0.8)
    blockage_time: float = 1.0

    def prepare(self) -> None:
        self._filled = None

    def per_frame(self, t: float, frame) -> dict:
        """The mass (kg) and grains still in the funnel (centres above the mouth), the grains
        in the outlet's column and the share of the outlet they hide (their discs' area over
        the outlet's: overlapping discs counted twice, an upper bound), and the share of the
        first frame's mass gone."""
        pos, r = frame.positions, frame["radius"]
        inside = pos[:, 2] > self.z_exit
        column = inside & (np.abs(pos[:, 0]) < self.outlet_width / 2) \
            & (np.abs(pos[:, 1]) < self.depth / 2)
        mass = float(np.sum(ph.sphere_mass(r[inside], self.density)))
        if self._filled is None:
            self._filled = mass
        gone = 1.0 - mass / self._filled if self._filled > 0 else 1.0
        hidden = float(np.sum(math.pi * r[column] ** 2)) / (self.outlet_width * self.depth)
        return {"t": t, "discharged": gone, "mass_in": mass, "grains_in": int(inside.sum()),
                "column_grains": int(column.sum()), "hidden": hidden, "grains": len(r)}

    def conclude(self, curve: pd.DataFrame, frames=()) -> dict:
        t = curve["t"].to_numpy(dtype=float)
        mass = curve["mass_in"].to_numpy(dtype=float)
        gone = curve["discharged"].to_numpy(dtype=float)
        grains = curve["grains_in"].to_numpy()
        column = curve["column_grains"].to_numpy()
        covered = curve["hidden"].to_numpy(dtype=float) >= self.clear_share
        m0 = float(mass[0])
        blocked_at, retained = blockage(t, grains, covered, mass, self.blockage_time)
        out = {"flow_time": float(t[-1]), "fill_mass": m0,
               "fill_grains": int(grains[0]), "funnel_volume": self.funnel_volume,
               "fill_packing": m0 / self.density / self.fill_volume,
               "discharged_final": float(gone[-1]), "retained_final": float(mass[-1]),
               "flow_rate": steady_rate(t, mass, gone, *self.steady),
               "blockage": retained, "blocked_at": blocked_at,
               "t_v": None, "t_v_99": None, "t_v_all": None, "t_v_column_empty": None}
        if retained is None:
            out["t_v"] = first_time(t, ~covered)
            out["t_v_column_empty"] = first_time(t, column == 0)
            out["t_v_99"] = first_crossing(t, gone, self.empty_fraction)
            out["t_v_all"] = first_time(t, grains == 0)
        return out


def first_time(t: np.ndarray, condition: np.ndarray) -> float | None:
    """The first time (s) at which ``condition`` holds (frames are what is seen: no
    interpolation of a count); None if never."""
    hits = np.flatnonzero(condition)
    return float(t[hits[0]]) if len(hits) else None


def steady_rate(t: np.ndarray, mass: np.ndarray, gone: np.ndarray, low: float,
                high: float) -> float | None:
    """The mass flow rate (kg/s): minus the slope of the least-squares line through the
    retained mass of the frames whose discharged share lies in [low, high], from the first
    such frame to the last, so a pause in between lowers it. None with fewer than two."""
    sel = np.flatnonzero((gone >= low) & (gone <= high))
    if len(sel) < 2:
        return None
    sel = np.arange(sel[0], sel[-1] + 1)
    slope = np.polyfit(t[sel], mass[sel], 1)[0]
    return float(-slope)


def blockage(t: np.ndarray, grains: np.ndarray, covered: np.ndarray, mass: np.ndarray,
             hold: float) -> tuple[float | None, float | None]:
    """(time of the last outflow before the block, s; mass retained, kg) of a blockage, or
    (None, None): the number of grains in the funnel did not fall for ``hold`` seconds, or up
    to the last frame (the run ended at rest), while the outlet was ``covered`` (not
    clear)."""
    last = 0
    for k in range(1, len(t)):
        if grains[k] < grains[k - 1]:
            last = k
            continue
        if covered[k] and (t[k] - t[last] >= hold or k == len(t) - 1):
            return float(t[last]), float(mass[k])
    return None, None
