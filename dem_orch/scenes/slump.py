"""The slump test: geometry, filling, lift and rest criterion, as parameters with defaults
from ``cases/scenes/slump.toml``."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from ..errors import InputError
from ..mixes import SizeDistribution, _read_toml
from ..packing import Column
from ..paths import CASES


@dataclass(frozen=True)
class SlumpScene:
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
    impact_speed: float
    checkpoint_interval: float

    kind = "slump"

    def __post_init__(self) -> None:
        def bad(field_: str, allowed: str) -> InputError:
            return InputError(f"scene {self.name}: {field_} = {getattr(self, field_)!r} is out "
                              f"of range; allowed: {allowed}")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name != "name" and not (isinstance(v, (int, float)) and math.isfinite(v)
                                         and v > 0):
                raise bad(f.name, "a positive number")
        if self.cone_top_diameter >= self.cone_bottom_diameter:
            raise bad("cone_top_diameter", f"< cone_bottom_diameter ({self.cone_bottom_diameter})")
        if self.plate_size <= self.cone_bottom_diameter:
            raise bad("plate_size", f"> cone_bottom_diameter ({self.cone_bottom_diameter})")
        if self.funnel_top_diameter <= self.cone_top_diameter:
            raise bad("funnel_top_diameter", f"> cone_top_diameter ({self.cone_top_diameter})")
        if not self.insert_packing < self.settled_packing < 0.74:
            raise bad("settled_packing", "insert_packing < φ < 0.74 (sphere packing limit)")
        if self.insert_packing > 0.4:
            raise bad("insert_packing", "<= 0.4 (random placement jams above it)")
        if self.overfill < 1.0:
            raise bad("overfill", ">= 1 (the cone must be full before the strike-off)")
        if self.fill_min_time >= self.fill_max_time:
            raise bad("fill_min_time", f"< fill_max_time ({self.fill_max_time})")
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

    def filling_column(self, psd: SizeDistribution) -> tuple[Column, float]:
        """The container grains are placed in before they settle (cone, funnel and, if the
        funnel is too small, a collar above it) and the solid volume (m³) to place."""
        solid = self.cone_volume * self.settled_packing * self.overfill
        funnel_top = self.cone_height + self.funnel_height
        funnel = frustum_volume(self.r_top, self.r_funnel, self.funnel_height)
        room = solid / self.insert_packing - self.cone_volume - funnel
        # At least one largest grain of collar, so the top layer never sits on the funnel rim.
        collar = max(room / (math.pi * self.r_funnel ** 2), psd.d_max)
        sections = ((0.0, self.cone_height, self.r_bottom, self.r_top),
                    (self.cone_height, funnel_top, self.r_top, self.r_funnel),
                    (funnel_top, funnel_top + collar, self.r_funnel, self.r_funnel))
        return Column(sections), solid

    def as_dict(self) -> dict:
        return asdict(self)

    def replace(self, **changes) -> "SlumpScene":
        return SlumpScene(**(asdict(self) | changes))


def frustum_volume(r1: float, r2: float, h: float) -> float:
    """Volume (m³) of a conical frustum with end radii r1, r2 and height h."""
    return math.pi * h / 3 * (r1 * r1 + r1 * r2 + r2 * r2)


_SECTIONS = {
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
    "calibration": {"impact_speed": "impact_speed"},
    "output": {"checkpoint_interval": "checkpoint_interval"},
}


def load_scene(name: str = "slump", path: Path | None = None, **overrides) -> SlumpScene:
    """A slump scene from ``cases/scenes/<name>.toml`` (or ``path``), with field overrides."""
    path = path or CASES / "scenes" / f"{name}.toml"
    if not path.exists():
        known = sorted(p.stem for p in (CASES / "scenes").glob("*.toml"))
        raise InputError(f"unknown scene {name!r}; scenes: {', '.join(known)}")
    data = _read_toml(path)
    values = {}
    for section, mapping in _SECTIONS.items():
        got = data.get(section, {})
        unknown = set(got) - set(mapping)
        if unknown:
            raise InputError(f"{path}: [{section}] has unknown keys {sorted(unknown)}")
        for key, field_ in mapping.items():
            if key not in got:
                raise InputError(f"{path}: [{section}] is missing {key}")
            values[field_] = got[key]
    unknown = set(overrides) - set(values)
    if unknown:
        raise InputError(f"scene {name}: unknown parameters {sorted(unknown)}")
    values.update(overrides)
    return SlumpScene(name=path.stem, **values)
