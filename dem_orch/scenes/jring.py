"""The J-Ring test (EN 12350-12, ASTM C1621): the slump test with a ring of vertical smooth
bars around the cone. Results: the J-Ring slump flow, t500 and flow–time curve, the blocking
step from the heap's heights inside and just outside the bars, and the passing ability
PA = slump flow − J-Ring slump flow against the slump run of the same mix, fidelity, seed and
engine. Parameters with defaults from ``cases/scenes/jring.toml``."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from functools import partial
from typing import ClassVar

import numpy as np
import pandas as pd

from ..errors import InputError
from ..metrics import heights_at
from ..shapes import Bars, ring_of_bars
from .base import (CurveSpec, MetricSpec, Plan, Scene, Wall, out_of_range, register,
                   require_positive)
from .slump import SECTIONS as SLUMP_SECTIONS
from .slump import SlumpAnalysis, SlumpScene, read_sections

RING_SECTIONS = {
    "ring": {"bars": "bars", "bar_diameter": "bar_diameter",
             "circle_diameter": "circle_diameter", "height": "bar_height",
             "phase": "bar_phase", "min_gap_ratio": "min_gap_ratio"},
    "blocking": {"window": "blocking_window", "outside_offset": "outside_offset"},
}


@register
@dataclass(frozen=True)
class JRingScene(Scene):
    """A slump scene (``slump``: cone, plate, fill, lift and rest) with ``bars`` vertical bars
    of ``bar_diameter`` on a circle of centres ``circle_diameter``, ``bar_height`` high,
    the first ``bar_phase`` pitches from the +x axis. Lengths m.

    min_gap_ratio    the clear gap between bars must exceed this many largest grains
    blocking_window  radius (m) of the footprint a height is read over, as a ruler's foot
    outside_offset   the outer heights are read this far (m) outside the bars' outer faces
    """

    name: str
    slump: SlumpScene
    bars: int
    bar_diameter: float
    circle_diameter: float
    bar_height: float
    bar_phase: float
    min_gap_ratio: float
    blocking_window: float
    outside_offset: float

    kind: ClassVar[str] = "jring"
    script: ClassVar[str] = "jring"
    # The heap is measured as the slump's; only its names and the experiment differ.
    metrics: ClassVar[tuple[MetricSpec, ...]] = (
        replace(SlumpScene.spec("slump_flow"), label="J-Ring slump flow",
                experiment="jring_slump_flow"),
        SlumpScene.spec("t500"),
        MetricSpec("blocking_step", "blocking step", "mm", 1e3, digits=1),
        MetricSpec("passing_ability", "passing ability PA", "mm", 1e3),
        replace(SlumpScene.spec("slump"), experiment=None),
    )
    curve: ClassVar[CurveSpec] = replace(SlumpScene.curve, label="J-Ring slump flow",
                                         experiment="jring_slump_flow")

    def __post_init__(self) -> None:
        bad = partial(out_of_range, self)
        if not (isinstance(self.bars, int) and self.bars >= 3):
            raise bad("bars", "an integer >= 3")
        require_positive(self, ("bar_diameter", "circle_diameter", "bar_height",
                                "min_gap_ratio", "blocking_window", "outside_offset"))
        s = self.slump
        if self.circle_diameter / 2 - self.bar_diameter / 2 <= s.r_bottom:
            raise bad("circle_diameter", f"> cone_bottom_diameter + bar_diameter "
                      f"({s.cone_bottom_diameter + self.bar_diameter:g} m): the bars must "
                      "stand clear of the cone")
        if self.circle_diameter / 2 + self.bar_diameter / 2 >= s.plate_size / 2:
            raise bad("circle_diameter", f"< plate_size − bar_diameter "
                      f"({s.plate_size - self.bar_diameter:g} m)")
        if self.ring.clear_gap() <= 0:
            raise bad("bar_diameter", f"< the pitch of the bars "
                      f"({math.pi * self.circle_diameter / self.bars:.4g} m): they overlap")
        if self.bar_height >= s.cone_height:
            raise bad("bar_height", f"< cone_height ({s.cone_height:g} m)")

    # --- geometry ---
    @property
    def ring(self) -> Bars:
        return ring_of_bars(self.bars, self.circle_diameter, self.bar_diameter, 0.0,
                            self.bar_height, self.bar_phase)

    def largest_size_scale(self, d_max: float) -> float:
        """The coarsest size scale whose largest grain (``d_max``, m, unscaled) still has
        the clear gap between bars over min_gap_ratio of it. Two grains side by side wedge
        across a gap narrower than two diameters: an arch that the real grains (41 mm
        against 10 mm for EN 12350-12) cannot form, so a coarser model would block for a
        numerical reason, not a physical one."""
        return self.ring.clear_gap() / (self.min_gap_ratio * d_max)

    def check(self, model) -> None:
        d_max = model.psd.d_max
        gap = self.ring.clear_gap()
        if gap < self.min_gap_ratio * d_max:
            limit = self.largest_size_scale(model.case.psd.d_max)
            raise InputError(
                f"scene {self.name}: at size_scale {model.case.fidelity.size_scale:g} the "
                f"largest grain ({1e3 * d_max:.1f} mm) leaves a {1e3 * gap:.1f} mm gap between "
                f"the bars only {gap / d_max:.2f} grains wide (needs {self.min_gap_ratio:g}); "
                f"use size_scale <= {math.floor(limit * 100) / 100:g}")

    # --- the seam: the slump's plan with the ring added ---
    @property
    def check_interval(self) -> float:
        return self.slump.check_interval

    @property
    def checkpoint_interval(self) -> float:
        return self.slump.checkpoint_interval

    def impact_speed(self) -> float:
        return self.slump.impact_speed()

    def drop_height(self, model) -> float:
        return self.slump.drop_height(model)

    def walls(self, psd) -> tuple[Wall, ...]:
        """The slump's walls and the ring of bars, standing from the fill to the end."""
        return self.slump.walls(psd) + (Wall("bars", self.ring),)

    def plan(self, model) -> Plan:
        return replace(self.slump.plan(model), walls=self.walls(model.psd),
                       script=self.script)

    def analysis(self, model, plan: Plan) -> "JRingAnalysis":
        s = self.slump
        r_out = self.circle_diameter / 2 + self.bar_diameter / 2 + self.outside_offset
        return JRingAnalysis(cone_height=s.cone_height, gap=s.body_gap * model.psd.d_min,
                             axis_radius=s.axis_radius,
                             rising_speed=s.upward_speed * s.lift_speed,
                             directions=s.spread_directions,
                             outside_radius=r_out, window=self.blocking_window,
                             fill_tolerance=model.psd.d_max)

    def caveats(self, results: dict) -> list[str]:
        return self.slump.caveats(results)

    def paired(self) -> SlumpScene:
        return self.slump

    def combine(self, results: dict, paired: dict) -> dict:
        """PA = slump flow − J-Ring slump flow (m), EN 12350-12 and ASTM C1621."""
        return results | {"passing_ability": paired["slump_flow"] - results["slump_flow"],
                          "paired_slump_flow": paired["slump_flow"],
                          "paired_run": paired.get("run_dir")}

    def as_dict(self) -> dict:
        d = asdict(self)
        d["slump"] = self.slump.as_dict()
        return {"kind": self.kind} | d

    @classmethod
    def from_data(cls, name: str, data: dict, where: str, overrides: dict) -> "JRingScene":
        """``base`` names the slump scene; its sections may be repeated here to override
        single keys (e.g. a ``[lift]`` speed)."""
        from . import scene_data
        data = dict(data)
        base_name = data.pop("base", None)
        if not isinstance(base_name, str):
            raise InputError(f"{where}: base = \"<slump scene>\" is required")
        kind, base_data, base_path = scene_data(base_name)
        if kind != "slump":
            raise InputError(f"{where}: base scene {base_name} is a {kind}, not a slump")
        ring_data = {k: data.pop(k) for k in list(data) if k in RING_SECTIONS}
        for section, values in data.items():
            if section not in SLUMP_SECTIONS or not isinstance(values, dict):
                raise InputError(f"{where}: unknown section [{section}]; sections: "
                                 f"{', '.join([*RING_SECTIONS, *SLUMP_SECTIONS])}")
            base_data[section] = dict(base_data.get(section, {})) | values
        ring = read_sections(RING_SECTIONS, ring_data, where, overrides)
        slump = SlumpScene.from_data(base_path.stem, base_data, where, overrides)
        return cls(name=name, slump=slump, **ring)


@dataclass
class JRingAnalysis(SlumpAnalysis):
    """The slump metrics of the J-Ring heap plus the EN 12350-12 blocking step, from the
    final frame: the height of the heap's top at the centre less the mean of four heights
    just outside the bars (on the ±x and ±y axes), each the highest grain top within
    ``window`` (m) of its point. ``outside_radius`` (m) is where the outer ones are read."""

    outside_radius: float = 0.0
    window: float = 0.02

    def points(self) -> np.ndarray:
        r = self.outside_radius
        return np.array([[0.0, 0.0], [r, 0.0], [-r, 0.0], [0.0, r], [0.0, -r]])

    def conclude(self, curve: pd.DataFrame, frames=()) -> dict:
        out = super().conclude(curve, frames)
        last = frames[-1]
        body = self.grounded(last)
        h = heights_at(last.positions[body], last["radius"][body], self.points(), self.window)
        return out | blocking_step(h[0], h[1:])


def blocking_step(centre: float, outside) -> dict:
    """EN 12350-12's blocking step B_J (m): the heap's height at the centre less the mean of
    the heights just outside the ring (both m above the plate)."""
    outside = np.asarray(outside, dtype=float)
    return {"blocking_step": float(centre - outside.mean()), "height_centre": float(centre),
            "height_outside": float(outside.mean())}
