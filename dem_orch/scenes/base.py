"""The scene seam: what a flow test declares, for any engine to run and any report to read.

A scene turns a resolved case (``case.Model``) into a :class:`Plan` — walls with their shape,
motion and the stage after which each is removed, the grains placed in the container, the
stages with their end rules and caps, the stage that sets t = 0, the dump columns and the
lost-grain policy — and gives the analysis that turns frames into results, each metric
described by a :class:`MetricSpec`. Engines receive the plan and never import a scene; a
scene never writes engine syntax: its stage script (``templates/scenes/<kind>.in.j2``) calls
only the engine vocabulary of ``templates/<engine>/_lib.j2``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Iterable

import pandas as pd

from ..errors import InputError
from ..shapes import Box, Shape

if TYPE_CHECKING:
    from ..case import Model
    from ..dumps import Frame
    from ..packing import Packing


@dataclass(frozen=True)
class Motion:
    """A wall moving at constant ``velocity`` (m/s, x y z) for ``duration`` (s) from the start
    of stage ``stage``, then standing."""

    stage: str
    velocity: tuple[float, float, float]
    duration: float

    def offset(self, t: float) -> tuple[float, float, float]:
        """Displacement (m) at ``t`` seconds after the motion's stage started."""
        s = min(max(t, 0.0), self.duration)
        return tuple(v * s for v in self.velocity)


@dataclass(frozen=True)
class Wall:
    """A steel wall: ``shape`` placed where it stands at t = 0 of the run, moved by ``motion``
    and removed at the end of stage ``removed_after`` (None: kept to the end)."""

    name: str
    shape: Shape
    motion: Motion | None = None
    removed_after: str | None = None


@dataclass(frozen=True)
class End:
    """How a stage ends. ``rule`` "rest": when the rms grain speed is below ``speed`` (m/s),
    checked after ``min_time`` (s); "drained": when no grain is left above the height
    ``sink`` (m), or at rest as for "rest", whichever comes first; "time": after ``cap``.
    Every stage ends at its ``cap`` (s) at the latest, and a "rest" or "drained" stage that
    reaches its cap did not end by its rule. ``cap_key`` names the scene parameter that sets
    the cap, for the message that says what to raise. ``within``: the container (a union of
    frusta about the z axis) whose grains alone decide "rest"; empty, every grain does.

    Below ``sink`` grains have left the apparatus: a "drained" stage deletes them at each of
    its checks, after the check, so the frame the stage ends on still holds the grains that
    crossed ``sink`` since the check before (the scene keeps room for their fall below it
    within the box). The rest part ends a stage whose flow stopped with grains left (a
    blockage)."""

    rule: str
    cap: float
    min_time: float = 0.0
    speed: float = 0.0
    cap_key: str = ""
    sink: float | None = None
    within: tuple[Shape, ...] = ()

    RULES: ClassVar[tuple[str, ...]] = ("rest", "drained", "time")

    def __post_init__(self) -> None:
        if self.rule not in self.RULES:
            raise InputError(f"stage end rule {self.rule!r} is unknown; rules: "
                             f"{', '.join(self.RULES)}")
        if not (math.isfinite(self.cap) and self.cap > 0):
            raise InputError(f"stage cap {self.cap!r} s is out of range; allowed: > 0 s")
        if (self.rule == "drained") != (self.sink is not None):
            raise InputError(f"stage end rule {self.rule!r} with sink = {self.sink!r}: a "
                             "drained stage needs the sink height (m), no other rule takes one")
        if self.sink is not None and not math.isfinite(self.sink):
            raise InputError(f"sink height {self.sink!r} m is out of range; allowed: finite")
        if self.within and self.rule != "rest":
            raise InputError(f"stage end rule {self.rule!r} with a container: only a rest "
                             "rule reads the grains inside one")
        if any(s.kind != "frustum" for s in self.within):
            raise InputError("a rest rule's container is made of frusta about the z axis")


@dataclass(frozen=True)
class StrikeOff:
    """Delete every grain whose centre is above ``level`` (m) and, with ``keep`` (a frustum
    about the z axis reaching up to ``level``), every grain whose centre is outside it: those
    a fill threw out of its container onto the plate, which the test's standards have cleaned
    before the mould is lifted."""

    level: float
    keep: Shape | None = None

    def __post_init__(self) -> None:
        if self.keep is not None and self.keep.kind != "frustum":
            raise InputError("a strike-off keeps the grains inside a frustum about the z axis")


Action = StrikeOff


@dataclass(frozen=True)
class Stage:
    """One stage: ``actions`` at its start (after the walls removed by the previous stage are
    gone and the motions that start with it have started), then a run until ``end``."""

    name: str
    end: End
    actions: tuple[Action, ...] = ()


@dataclass(frozen=True)
class Plan:
    """What an engine runs: everything in SI units, nothing engine-specific.

    box           lowest and highest corner (m); grains leaving it are lost
    packing       the grains placed in the container before the first stage
    walls         every wall, in the order the engine creates them
    stages        in order; ``t0_stage``'s start is t = 0 of the metrics, and frames are
                  dumped from it on
    dump_columns  per-grain columns the analysis reads; nothing else is dumped
    lost_limit    largest fraction of grains that may leave the box before the run counts as
                  unstable (None: the scene removes grains on purpose)
    script        the scene's stage script, ``templates/scenes/<script>.in.j2``
    periodic      the axes ("x", "y", "z") along which the box repeats: a slice of a wider
                  apparatus whose grains leave through one face and enter through the other
    """

    box: Box
    packing: "Packing"
    walls: tuple[Wall, ...]
    stages: tuple[Stage, ...]
    t0_stage: str
    dump_columns: tuple[str, ...]
    lost_limit: float | None
    script: str
    periodic: str = ""

    @property
    def boundary(self) -> str:
        """The engines' ``boundary`` styles: p along a periodic axis, f (fixed) elsewhere."""
        return " ".join("p" if axis in self.periodic else "f" for axis in "xyz")

    def __post_init__(self) -> None:
        names = [s.name for s in self.stages]
        if len(set(names)) != len(names) or self.t0_stage not in names:
            raise InputError(f"plan: stages {names} must be unique and hold t0 stage "
                             f"{self.t0_stage!r}")
        for w in self.walls:
            for ref in (w.removed_after, w.motion.stage if w.motion else None):
                if ref is not None and ref not in names:
                    raise InputError(f"plan: wall {w.name} refers to unknown stage {ref!r}")

    def stage(self, name: str) -> Stage:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(name)

    def index(self, name: str) -> int:
        return [s.name for s in self.stages].index(name)

    def walls_at(self, stage: str) -> tuple[Wall, ...]:
        """The walls standing during stage ``stage``."""
        k = self.index(stage)
        return tuple(w for w in self.walls
                     if w.removed_after is None or self.index(w.removed_after) >= k)

    def removed_at_start(self, stage: str) -> tuple[Wall, ...]:
        """The walls that go when stage ``stage`` starts (removed after the one before)."""
        k = self.index(stage)
        return tuple(w for w in self.walls if w.removed_after is not None
                     and self.index(w.removed_after) == k - 1)

    def motions_from(self, stage: str) -> tuple[Wall, ...]:
        """Walls whose motion starts with stage ``stage``."""
        return tuple(w for w in self.walls if w.motion and w.motion.stage == stage)

    @property
    def mirrors(self) -> tuple[str, ...]:
        """The axes normal to the plan's mirror planes (``shapes.Mirror``), in wall order."""
        return tuple(w.shape.axis for w in self.walls if w.shape.kind == "mirror")

    @property
    def dumped_stages(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.stages[self.index(self.t0_stage):])


@dataclass(frozen=True)
class MetricSpec:
    """One result of a scene: its ``name`` in results and goldens, a ``label`` for tables,
    the ``unit`` it is shown in and ``scale`` from SI to it, and how the regression compares
    it: "sigma" (within K σ of the seed scatter), "reached" (a crossing time: compared only
    when both runs cross ``level`` of ``of`` by more than ``margin``), or "none" (reported,
    not compared). ``experiment`` names the quantity in cases/experiments.csv it is
    validated against, if any; ``digits`` the decimals shown."""

    name: str
    label: str
    unit: str
    scale: float
    compare: str = "sigma"
    of: str | None = None
    level: float | None = None
    margin: float | None = None
    experiment: str | None = None
    digits: int = 0
    missing: str = "—"

    def show(self, value: float | None) -> str:
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return self.missing
        return f"{value * self.scale:.{self.digits}f} {self.unit}"


@dataclass(frozen=True)
class CurveSpec:
    """The curve a scene plots and the regression samples: column ``column`` of curve.csv
    against t (s from t = 0), shown as ``label`` in ``unit`` (``scale`` from SI), sampled at
    ``times`` (s) for the regression (named ``<key>_at_<t>s``), with an optional reference
    ``line`` (SI) and the quantity of cases/experiments.csv it is measured as
    (``experiment``)."""

    column: str
    label: str
    unit: str
    scale: float
    times: tuple[float, ...] = ()
    line: float | None = None
    experiment: str | None = None
    key: str | None = None

    def point_name(self, t: float) -> str:
        """The regression's name of the curve's value at ``t`` s."""
        return f"{self.key or self.column}_at_{t:g}s"


class FrameAnalysis(ABC):
    """Metrics over frames, as MDAnalysis runs them: prepared once, called per frame,
    concluded over the rows the frames gave."""

    def prepare(self) -> None:
        """Called once before the first frame."""

    @abstractmethod
    def per_frame(self, t: float, frame: "Frame") -> dict:
        """One row of the curve for the frame at ``t`` s."""

    @abstractmethod
    def conclude(self, curve: pd.DataFrame, frames: list["Frame"]) -> dict:
        """The scene's results from the whole curve (and the frames, e.g. the last one)."""

    def run(self, frames: Iterable[tuple[float, "Frame"]]) -> tuple[pd.DataFrame, dict]:
        self.prepare()
        kept, rows = [], []
        for t, f in frames:
            rows.append(self.per_frame(t, f))
            kept.append(f)
        curve = pd.DataFrame(rows)
        return curve, self.conclude(curve, kept)


class Scene(ABC):
    """A flow test. Subclasses are frozen dataclasses of their parameters (lengths m, speeds
    m/s, times s) registered by ``kind``; see cases/scenes/<name>.toml."""

    kind: ClassVar[str]
    name: str
    metrics: ClassVar[tuple[MetricSpec, ...]]
    curve: ClassVar[CurveSpec]
    #: the sectors (degrees, ``Fidelity.sector``) the scene can be modelled in: a part cut by
    #: mirror planes stands for the whole only where the apparatus and the fill are symmetric
    #: about them
    sectors: ClassVar[tuple[float, ...]] = (360.0,)

    @abstractmethod
    def walls(self, psd) -> tuple[Wall, ...]:
        """Every wall of the scene for grains of ``psd`` (as modelled, scaled)."""

    @abstractmethod
    def plan(self, model: "Model") -> Plan:
        """The plan for a resolved case; a pure function (the packing is seeded)."""

    @abstractmethod
    def analysis(self, model: "Model", plan: Plan) -> FrameAnalysis:
        """The frame analysis that turns this scene's frames into results."""

    @abstractmethod
    def impact_speed(self) -> float:
        """Normal impact speed (m/s) the restitution is calibrated at."""

    @abstractmethod
    def drop_height(self, model: "Model") -> float:
        """Largest free fall (m) of a grain in the run: the pre-flight stability check's
        hardest impact."""

    def check(self, model: "Model") -> None:
        """Refuse, in one line, a fidelity the scene cannot model for a physical reason."""

    def snapshot_time(self, curve: pd.DataFrame) -> float | None:
        """The time (s from t = 0) whose frame the snapshot shows, from the run's curve;
        None: the final state (a heap at rest)."""
        return None

    def caveats(self, results: dict) -> list[str]:
        """What a reader of these results must be told: conditions the run met that make a
        metric describe something other than the test (one line each)."""
        return []

    def paired(self) -> "Scene | None":
        """A scene whose result of the same mix, fidelity, seed and engine completes this
        one's (e.g. the J-Ring's passing ability needs the slump flow)."""
        return None

    def combine(self, results: dict, paired: dict) -> dict:
        """Results completed with the paired scene's."""
        return results

    def as_dict(self) -> dict:
        from dataclasses import asdict
        return {"kind": self.kind} | asdict(self)

    @classmethod
    def spec(cls, name: str) -> MetricSpec:
        for m in cls.metrics:
            if m.name == name:
                return m
        raise KeyError(name)


#: the registry of scene kinds: kind → class (filled by the scene modules)
KINDS: dict[str, type] = {}


def register(cls):
    KINDS[cls.kind] = cls
    return cls


__all__ = ["Action", "CurveSpec", "End", "FrameAnalysis", "KINDS", "MetricSpec", "Motion",
           "Plan", "Scene", "Stage", "StrikeOff", "Wall", "register"]


def out_of_range(scene, field_: str, allowed: str) -> InputError:
    """The one-line refusal of a scene parameter: its name, value and what is allowed."""
    return InputError(f"scene {scene.name}: {field_} = {getattr(scene, field_)!r} is out of "
                      f"range; allowed: {allowed}")


def require_positive(scene, names) -> None:
    """Refuse (``out_of_range``) the first of the parameters ``names`` that is not a finite
    number > 0 (a bool is not a number here)."""
    for name in names:
        v = getattr(scene, name)
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                and v > 0):
            raise out_of_range(scene, name, "a positive number")


def require_times(scene, name: str) -> None:
    """Refuse (``out_of_range``) a parameter that is not a tuple of increasing positive
    times (s)."""
    times = getattr(scene, name)
    if not (isinstance(times, tuple) and times
            and all(isinstance(t, (int, float)) and not isinstance(t, bool)
                    and math.isfinite(t) and t > 0 for t in times)
            and list(times) == sorted(set(times))):
        raise out_of_range(scene, name, "a list of increasing positive times, s")


def require_fill(scene, container: str) -> None:
    """Refuse (``out_of_range``) filling parameters no fill can meet: a loose placement
    (``insert_packing``) denser than random placement reaches or than the settled fill
    (``settled_packing``), an ``overfill`` that leaves ``container`` part empty before the
    strike-off, a fill that may stop before it may start."""
    if not scene.insert_packing < scene.settled_packing < 0.74:
        raise out_of_range(scene, "settled_packing",
                           "insert_packing < φ < 0.74 (sphere packing limit)")
    if scene.insert_packing > 0.4:
        raise out_of_range(scene, "insert_packing", "<= 0.4 (random placement jams above it)")
    if scene.overfill < 1.0:
        raise out_of_range(scene, "overfill",
                           f">= 1 (the {container} must be full before the strike-off)")
    if scene.fill_min_time >= scene.fill_max_time:
        raise out_of_range(scene, "fill_min_time", f"< fill_max_time ({scene.fill_max_time})")
