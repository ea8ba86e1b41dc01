"""The slump test: a cone on a plate, filled, struck off and lifted; the heap's slump, slump
flow, t500 and the slump-flow–time curve. Parameters with defaults from
``cases/scenes/slump.toml``."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from functools import partial
from typing import ClassVar

import numpy as np
import pandas as pd

from ..errors import InputError
from ..metrics import first_crossing, main_body, slump_flow
from ..mixes import SizeDistribution
from ..packing import Column, place
from ..shapes import SECTOR_MIRRORS, Frustum, Mirror, Plate
from .base import (CurveSpec, End, FrameAnalysis, MetricSpec, Motion, Plan, Scene, Stage, StrikeOff,
                   Wall, out_of_range, register, require_fill, require_positive)

#: per-atom columns the slump metrics read; nothing else is dumped.
DUMP_COLUMNS = ("x", "y", "z", "radius", "vz")
#: more grains than this fraction leaving the domain means the run blew up, not that a few
#: rolled off the plate.
LOST_FRACTION_LIMIT = 0.01
#: t500's spread diameter (m), EN 12350-8
SPREAD_LEVEL = 0.5
#: t500 is only compared when both runs pass 500 mm by more than this (m): near the level a
#: small change in the spread decides whether it is reached at all
T500_MARGIN = 0.01


@dataclass(frozen=True)
@register
class SlumpScene(Scene):
    """Slump cone on a plate. Lengths m, speeds m/s, times s; see cases/scenes/slump.toml."""

    name: str
    cone_bottom_diameter: float
    cone_top_diameter: float
    cone_height: float
    plate_size: float
    funnel_top_diameter: float
    funnel_height: float
    insert_packing: float
    settled_packing: float
    overfill: float
    fill_min_time: float
    fill_max_time: float
    settle_after_strike: float
    lift_speed: float
    lift_height: float
    rest_speed: float
    rest_min_time: float
    rest_max_time: float
    rest_check_interval: float
    body_gap: float
    spread_directions: int
    axis_radius: float
    upward_speed: float
    calibration_speed: float
    checkpoint_interval: float

    kind: ClassVar[str] = "slump"
    script: ClassVar[str] = "slump"
    sectors: ClassVar[tuple[float, ...]] = tuple(SECTOR_MIRRORS)
    metrics: ClassVar[tuple[MetricSpec, ...]] = (
        MetricSpec("slump", "slump", "mm", 1e3, experiment="slump"),
        MetricSpec("slump_flow", "slump flow", "mm", 1e3, experiment="slump_flow"),
        MetricSpec("t500", "t500", "s", 1.0, compare="reached", of="slump_flow",
                   level=SPREAD_LEVEL, margin=T500_MARGIN, digits=2, missing="not reached"),
    )
    curve: ClassVar[CurveSpec] = CurveSpec("slump_flow", "slump flow", "mm", 1e3,
                                           times=(0.5, 1.0, 1.5), line=SPREAD_LEVEL,
                                           experiment="slump_flow", key="flow")

    def __post_init__(self) -> None:
        bad = partial(out_of_range, self)
        require_positive(self, [f.name for f in fields(self) if f.name != "name"])
        if self.cone_top_diameter >= self.cone_bottom_diameter:
            raise bad("cone_top_diameter", f"< cone_bottom_diameter ({self.cone_bottom_diameter})")
        if self.plate_size <= self.cone_bottom_diameter:
            raise bad("plate_size", f"> cone_bottom_diameter ({self.cone_bottom_diameter})")
        if self.funnel_top_diameter <= self.cone_top_diameter:
            raise bad("funnel_top_diameter", f"> cone_top_diameter ({self.cone_top_diameter})")
        require_fill(self, "cone")
        if self.rest_min_time >= self.rest_max_time:
            raise bad("rest_min_time", f"< rest_max_time ({self.rest_max_time})")
        if self.upward_speed >= 1.0:
            raise bad("upward_speed", "< 1 (a fraction of the lift speed)")

    # --- derived geometry ---
    @property
    def r_bottom(self) -> float:
        return self.cone_bottom_diameter / 2

    @property
    def r_top(self) -> float:
        return self.cone_top_diameter / 2

    @property
    def r_funnel(self) -> float:
        return self.funnel_top_diameter / 2

    @property
    def cone_volume(self) -> float:
        """Inner volume of the frustum, m³ (5.50 L for the standard cone)."""
        return frustum_volume(self.r_bottom, self.r_top, self.cone_height)

    @property
    def lift_duration(self) -> float:
        return self.lift_height / self.lift_speed

    def filling_column(self, psd: SizeDistribution,
                       mirrors: tuple[str, ...] = ()) -> tuple[Column, float]:
        """The container grains are placed in before they settle (cone, funnel and, if the
        funnel is too small, a collar above it) and the solid volume (m³) to place, in the
        sector the mirror planes normal to ``mirrors`` cut (each halves the volume; the
        collar is the whole test's)."""
        solid = self.cone_volume * self.settled_packing * self.overfill
        funnel_top = self.cone_height + self.funnel_height
        funnel = frustum_volume(self.r_top, self.r_funnel, self.funnel_height)
        room = solid / self.insert_packing - self.cone_volume - funnel
        # At least one largest grain of collar, so the top layer never sits on the funnel rim.
        collar = max(room / (math.pi * self.r_funnel ** 2), psd.d_max)
        sections = ((0.0, self.cone_height, self.r_bottom, self.r_top),
                    (self.cone_height, funnel_top, self.r_top, self.r_funnel),
                    (funnel_top, funnel_top + collar, self.r_funnel, self.r_funnel))
        return Column(sections, tuple(mirrors)), solid * 0.5 ** len(mirrors)

    # --- the seam ---
    @property
    def check_interval(self) -> float:
        return self.rest_check_interval

    def impact_speed(self) -> float:
        return self.calibration_speed

    def container(self, psd: SizeDistribution) -> tuple[Frustum, ...]:
        """The cone, the funnel and (where it has height) the collar the grains are filled
        into, as frusta of the filling column's sections. ``psd`` as modelled: the collar is
        at least one largest grain high."""
        column, _ = self.filling_column(psd)
        return tuple(Frustum(r0, z0, r1, z1) for z0, z1, r0, r1 in column.sections if z1 > z0)

    def walls(self, psd: SizeDistribution) -> tuple[Wall, ...]:
        """Plate, cone (lifted when the lift stage starts) and the filling funnel and collar
        (removed with the strike-off)."""
        cone, *filling = self.container(psd)
        lift = Motion("lift", (0.0, 0.0, self.lift_speed), self.lift_duration)
        return ((Wall("plate", Plate(self.plate_size)), Wall("cone", cone, lift))
                + tuple(Wall(name, shape, removed_after="fill")
                        for name, shape in zip(("funnel", "collar"), filling)))

    def stages(self, psd: SizeDistribution) -> tuple[Stage, ...]:
        """Fill until the grains in the cone, funnel and collar are at rest, strike off at the
        cone's top, clean the plate and settle, lift the cone and run until the heap is at
        rest; t = 0 is the start of the lift. ``psd`` as modelled (it sets the collar).

        A grain the falling fill throws over the collar lands on the plate and rolls: counted
        in the fill's rest rule, one such grain held a real-size fill up until it rolled off
        the plate, 0.35 s (64 %) longer than the fills without one. The standards clean the
        plate around the mould before it is lifted (GB/T 50080, EN 12350-2); so does the
        strike-off."""
        container = self.container(psd)
        return (Stage("fill", End("rest", self.fill_max_time, self.fill_min_time,
                                  self.rest_speed, "[filling] max_time", within=container)),
                Stage("strike", End("time", self.settle_after_strike),
                      (StrikeOff(self.cone_height, keep=container[0]),)),
                Stage("lift", End("rest", self.rest_max_time, self.rest_min_time,
                                  self.rest_speed, "[rest] max_time")))

    def box(self, column_top: float, d_max: float,
            mirrors: tuple[str, ...] = ()) -> tuple[tuple, tuple]:
        """Lowest and highest corner (m) of the domain: the plate and the cone lifted by
        lift_height, with one largest grain of room, so no wall ever leaves the box and
        grains that fall off the plate leave it and are counted lost; behind a mirror plane
        only that grain of room, where no grain goes (the ranks' first cut, at the box's
        middle, falls the nearer the grains)."""
        reach = self.plate_size / 2 + d_max
        z_hi = max(column_top, self.cone_height + self.lift_height) + d_max
        lo = tuple(-d_max if axis in mirrors else -reach for axis in "xy")
        return (*lo, -d_max), (reach, reach, z_hi)

    def plan(self, model) -> Plan:
        psd, mirrors = model.psd, model.case.fidelity.mirrors
        column, solid = self.filling_column(psd, mirrors)
        walls = self.walls(psd) + tuple(Wall(f"mirror_{a}", Mirror(a)) for a in mirrors)
        return Plan(box=self.box(column.z_top, psd.d_max, mirrors),
                    packing=place(column, psd, solid, model.case.seed),
                    walls=walls, stages=self.stages(psd), t0_stage="lift",
                    dump_columns=DUMP_COLUMNS, lost_limit=LOST_FRACTION_LIMIT,
                    script=self.script)

    def drop_height(self, model) -> float:
        """The loose fill compacts from insert_packing to settled_packing: its top falls by
        that share of the column's height."""
        column, _ = self.filling_column(model.psd)
        return column.z_top * (1 - self.insert_packing / self.settled_packing)

    def analysis(self, model, plan: Plan) -> "SlumpAnalysis":
        return SlumpAnalysis(cone_height=self.cone_height,
                             gap=self.body_gap * model.psd.d_min,
                             axis_radius=self.axis_radius,
                             rising_speed=self.upward_speed * self.lift_speed,
                             directions=self.spread_directions,
                             fill_tolerance=model.psd.d_max, mirrors=plan.mirrors)

    def caveats(self, results: dict) -> list[str]:
        """A cone not full when the lift started: the fill arched over the cone's top (its
        grains hung in the funnel over a void, and the strike-off took them away), so the
        slump counts the void and the heap is smaller than the test's."""
        if results.get("fill_complete", True):
            return []
        if results.get("initial_top") is None:
            return [f"no grain stood within {1e3 * self.axis_radius:.0f} mm of the axis when "
                    "the lift started: the cone was empty, so there is no slump to read"]
        top = 1e3 * results["initial_top"]
        return [f"the cone was not full when the lift started (heap top {top:.0f} mm, cone "
                f"{1e3 * self.cone_height:.0f} mm): the fill arched over the cone's "
                f"{1e3 * self.cone_top_diameter:.0f} mm top, so the slump counts the void; "
                f"finer grains (--size-scale) arch less"]

    def as_dict(self) -> dict:
        return {"kind": self.kind} | asdict(self)

    def replace(self, **changes) -> "SlumpScene":
        return SlumpScene(**(asdict(self) | changes))

    @classmethod
    def from_data(cls, name: str, data: dict, where: str, overrides: dict) -> "SlumpScene":
        return cls(name=name, **read_sections(SECTIONS, data, where, overrides))


def frustum_volume(r1: float, r2: float, h: float) -> float:
    """Volume (m³) of a conical frustum with end radii r1, r2 and height h."""
    return math.pi * h / 3 * (r1 * r1 + r1 * r2 + r2 * r2)


@dataclass
class SlumpAnalysis(FrameAnalysis):
    """Slump-test metrics; lengths m, times s from the start of the lift.

    cone_height    the strike-off level the slump is measured from
    gap            surface distance (m) beyond which a grain is no longer part of the heap
    axis_radius    slump is read from grains within this distance of the cone axis
    rising_speed   grains rising faster than this (m/s) ride on the lifted cone
    spread_level   t500's spread diameter (0.5 m by EN 12350-8)
    fill_tolerance how far the heap's top may stand below the cone's at the lift (m; a
                   largest grain): lower, the fill arched and ``fill_complete`` is False
    mirrors        the axes normal to the mirror planes of a sector run: each frame is
                   unfolded across them into the whole heap before it is measured
    """

    cone_height: float
    gap: float
    axis_radius: float
    rising_speed: float
    directions: int = 180
    fill_tolerance: float = math.inf
    spread_level: float = SPREAD_LEVEL
    mirrors: tuple[str, ...] = ()

    def grounded(self, frame) -> np.ndarray:
        """Grains of the heap: the main body, without those riding up on the cone."""
        body = main_body(frame.positions, frame["radius"], self.gap)
        return body & (frame["vz"] < self.rising_speed)

    def per_frame(self, t: float, frame) -> dict:
        frame = frame.unfolded(self.mirrors)
        pos, r = frame.positions, frame["radius"]
        grounded = self.grounded(frame)
        on_axis = grounded & (np.hypot(pos[:, 0], pos[:, 1]) < self.axis_radius)
        top = float((pos[on_axis, 2] + r[on_axis]).max()) if on_axis.any() else float("nan")
        return {"t": t, "slump_flow": slump_flow(pos[grounded, :2], r[grounded],
                                                 self.directions),
                "slump": self.cone_height - top, "top": top,
                # counted in the modelled sector: each plane doubled the grains
                "grains": len(r) // 2 ** len(self.mirrors),
                "body_grains": int(grounded.sum()) // 2 ** len(self.mirrors)}

    def conclude(self, curve: pd.DataFrame, frames=()) -> dict:
        last = curve.iloc[-1]
        t500 = first_crossing(curve["t"].to_numpy(), curve["slump_flow"].to_numpy(),
                              self.spread_level)
        return {"slump": float(last["slump"]), "slump_flow": float(last["slump_flow"]),
                "t500": t500, "flow_time": float(last["t"]),
                "initial_top": float(curve["top"].iloc[0]),
                "fill_complete": bool(curve["top"].iloc[0]
                                      >= self.cone_height - self.fill_tolerance),
                "runaway_grains": int(last["grains"] - last["body_grains"])}


SECTIONS = {
    "geometry": {k: k for k in ("cone_bottom_diameter", "cone_top_diameter", "cone_height",
                                "plate_size", "funnel_top_diameter", "funnel_height")},
    "filling": {"insert_packing": "insert_packing", "settled_packing": "settled_packing",
                "overfill": "overfill", "min_time": "fill_min_time",
                "max_time": "fill_max_time", "settle_after_strike": "settle_after_strike"},
    "lift": {"speed": "lift_speed", "height": "lift_height"},
    "rest": {"speed": "rest_speed", "min_time": "rest_min_time", "max_time": "rest_max_time",
             "check_interval": "rest_check_interval"},
    "metrics": {k: k for k in ("body_gap", "spread_directions", "axis_radius",
                               "upward_speed")},
    "calibration": {"impact_speed": "calibration_speed"},
    "output": {"checkpoint_interval": "checkpoint_interval"},
}


def read_standard(name: str, data: dict, where: str, overrides: dict, section: str,
                  standards: dict) -> tuple[dict, str, dict, object]:
    """The named standard of a scene TOML's [``section``] (``standard = "<key>"`` of
    ``standards``) and its values, each replaced by the same key in the section and then in
    ``overrides``; also [filling] ``level``, None if not given. Returns (a copy of ``data``
    with those keys taken out, for ``read_sections``; the standard's key; its values; the
    level). Consumed overrides are removed from ``overrides``."""
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for s in (section, "filling"):
        if not isinstance(data.get(s, {}), dict):
            raise InputError(f"{where}: {s} must be a [section]")
    table = data.get(section, {})
    given = "standard" in overrides
    standard = overrides.pop("standard", table.pop("standard", None))
    if not isinstance(standard, str) or standard not in standards:
        origin = f"scene {name}" if given else f"{where}: [{section}]"
        raise InputError(f"{origin}: standard = {standard!r}; use "
                         + " or ".join(f'"{k}"' for k in standards))
    chosen = {k: overrides.pop(k, table.pop(k, v)) for k, v in standards[standard].items()}
    level = data.get("filling", {}).pop("level", None)
    return data, standard, chosen, level


def read_sections(sections: dict, data: dict, where: str, overrides: dict) -> dict:
    """Field values from a scene TOML's ``data`` by ``sections`` (section → key → field),
    every key required, unknown sections and keys refused; ``overrides`` (field → value)
    replace what the file says. Consumed overrides are removed from ``overrides``."""
    unknown = set(data) - set(sections)
    if unknown:
        raise InputError(f"{where}: unknown sections {sorted(unknown)}; sections: "
                         f"{', '.join(sections)}")
    values = {}
    for section, mapping in sections.items():
        got = data.get(section, {})
        if not isinstance(got, dict):
            raise InputError(f"{where}: {section} must be a [section]")
        bad = set(got) - set(mapping)
        if bad:
            raise InputError(f"{where}: [{section}] has unknown keys {sorted(bad)}; keys: "
                             f"{', '.join(mapping)}")
        for key, field_ in mapping.items():
            if key not in got:
                raise InputError(f"{where}: [{section}] is missing {key}")
            values[field_] = got[key]
    for field_ in list(overrides):
        if field_ in values:
            values[field_] = overrides.pop(field_)
    return values
