"""The engine template interface: how one engine expresses a plan and two-body tests, runs
them and how its output reads. Which binary and version is the profile's
(``profiles.EngineProfile``); a template never imports a scene, it receives a ``Plan``."""

from __future__ import annotations

import re
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from .. import physics as ph
from ..errors import EngineNotFound
from ..paths import TEMPLATES
from .deck import Deck, environment
from .profiles import EngineProfile

#: restart files are <prefix><stage>.<step>.restart in the run directory
RESTART_PREFIX = "restart-"
#: the stage markers every stage script prints: "<marker> <stage> <step>"
STAGE_START = "DEMORCH_STAGE_START"
STAGE_END = "DEMORCH_STAGE_END"
#: printed once when the last stage is over and the final state is written
RUN_END = "DEMORCH_END"
_MARKER = re.compile(rf"^({STAGE_START}|{STAGE_END}) (\w+) (\d+)\s*$")
_ERROR = re.compile(r"^(ERROR.*)$", re.M)


def stage_marker(line: str) -> tuple[str, str, int] | None:
    """("start" | "end", stage, step) of a stage marker line, None for any other line."""
    m = _MARKER.match(line)
    if not m:
        return None
    return ("start" if m.group(1) == STAGE_START else "end", m.group(2), int(m.group(3)))


@dataclass(frozen=True)
class Resume:
    """Where a killed run picks up: ``file``, a restart written at ``step`` during stage
    ``stage``; ``starts`` maps every stage begun by then to the step it began on."""

    file: str
    stage: str
    step: int
    starts: dict = field(default_factory=dict)


def deck_context(plan, model, pp, pw, resume: Resume | None) -> dict:
    """What every engine's stage script is rendered with: the plan, the contacts, the
    numerics in steps, the stage caps and where a resumed run stands. ``placeholder`` is a
    step past any the run can reach: a motion's start before its stage has begun."""
    caps = {s.name: model.cap_steps(s.end.cap) for s in plan.stages}
    case = model.case
    num = {"dt": model.dt, "skin": model.skin, "g": ph.G_EARTH,
           "dump_every": model.dump_every, "check_every": model.check_every,
           "thermo_every": model.check_every, "restart_every": model.restart_every}
    return {"plan": plan, "pp": pp, "pw": pw, "num": num, "caps": caps,
            "placeholder": sum(caps.values()) + 1,
            "resume": resume, "resume_k": plan.index(resume.stage) if resume else -1,
            "starts": resume.starts if resume else {},
            "first_stage": resume.stage if resume else plan.stages[0].name,
            "markers": {"start": STAGE_START, "end": STAGE_END, "run_end": RUN_END},
            "header": {"mix": case.mix.name, "scene": case.scene.name,
                       "fidelity": case.fidelity.name, "version": case.profile.version},
            "files": {"packing": "packing.data", "frames": "frames.dump",
                      "final": "final.dump", "restart_prefix": RESTART_PREFIX}}


#: surface gap (fraction of R) the bodies start apart: touching within a few steps
COLLISION_GAP = 0.05
#: collisions per calibration deck, started a 1/COLLISION_PHASES step apart. With JKR the neck
#: breaks on a whole step, so one collision's rebound depends on where the step grid falls
#: (B1 pp, LAMMPS 2021, 0.3 T_R: 0.217–0.263 over one step's phases at one damping input)
#: and jumps between inputs. A scene's collisions fall at every phase: their mean rebound is
#: the one to calibrate, and it varies smoothly with the input.
COLLISION_PHASES = 16
#: centre-to-centre spacing (R) of the side-by-side collisions: two radii of clear gap, four
#: times the neighbour skin, so that they never touch
COLLISION_SPACING = 4.0


def collision_kinematics(kind: str, contact, radius: float, density: float,
                         speed: float, dt_fraction: float, shear_modulus: float,
                         poisson: float) -> tuple[float, float, list[float]]:
    """Timestep (s), undamped Hertz contact time (s) and the starting gaps (m) of a
    calibration deck's collisions, one per sub-step phase, the same for every engine
    (``contact``: any engine's, for its e_eff)."""
    dt = ph.timestep(dt_fraction, radius, density, shear_modulus, poisson)
    r_eff = ph.effective_radius(radius, radius if kind == "pp" else None)
    m = ph.sphere_mass(radius, density)
    m_eff = ph.effective_mass(m, m if kind == "pp" else None)
    t_h = ph.hertz_contact_time(m_eff, r_eff, contact.e_eff, speed)
    # The bodies close at ``speed``: one step of approach is speed·dt.
    gaps = [COLLISION_GAP * radius + k / COLLISION_PHASES * speed * dt
            for k in range(COLLISION_PHASES)]
    return dt, t_h, gaps


def collision_box(radius: float, collisions: int = 1) -> dict:
    """Bounds (m) of a two-body deck (calibration collisions, pull-offs): four radii each
    way around every pair (two touching spheres and their approach gap), the pairs side by
    side along x."""
    return {"lo": -4 * radius, "hi": 4 * radius,
            "x_hi": (collisions - 1) * COLLISION_SPACING * radius + 4 * radius,
            "spacing": COLLISION_SPACING * radius}


class EngineTemplate(ABC):
    """One engine's vocabulary. Every method is a pure function of its arguments except
    ``command`` (which finds helper programs on this machine)."""

    engine: ClassVar[str]
    #: the engine's log file in a run directory
    LOG: ClassVar[str]
    #: wall shapes this engine can build and move
    SHAPES: ClassVar[frozenset[str]]
    MOVING_SHAPES: ClassVar[frozenset[str]]
    RESTART_PREFIX: ClassVar[str] = RESTART_PREFIX

    # --- contacts and decks ---
    @abstractmethod
    def contacts(self, model, damping_input: dict[str, float] | None = None) -> dict:
        """Particle–particle ("pp") and particle–wall ("pw") contact inputs of a resolved
        case; ``damping_input`` from calibration (None: a placeholder for calibration
        decks)."""

    @abstractmethod
    def render(self, plan, model, damping_input: dict[str, float],
               resume: Resume | None = None) -> Deck:
        """The deck that runs ``plan``: a pure function of its arguments. With ``resume``
        it continues a killed run from its restart file."""

    @abstractmethod
    def render_collision(self, kind: str, contact, radius: float, density: float,
                         speed: float, dt_fraction: float, shear_modulus: float,
                         poisson: float) -> Deck:
        """A head-on two-body collision that prints its rebound (calibration)."""

    @abstractmethod
    def render_pulloff(self, kind: str, contact, radius: float, density: float, speed: float,
                       dt: float, overlap: float, travel: float) -> Deck:
        """A quasi-static pull-off that prints the contact force (cohesion check)."""

    @abstractmethod
    def pulloff_plan(self, kind: str, contact, radius: float, density: float,
                     dt: float) -> dict:
        """Start overlap (m), travel (m) and speed (m/s) of this engine's pull-off."""

    def code_modules(self) -> tuple:
        """Modules besides this one whose code shapes this engine's decks."""
        return ()

    def wall_files(self, plan, model) -> dict:
        """Wall files the deck reads, checked (refused before any engine starts)."""
        return {}

    def supports(self, plan, profile: EngineProfile) -> None:
        """Refuse in one line, naming the alternative, a plan this build cannot run."""
        for wall in plan.walls:
            kind = wall.shape.kind
            if kind not in self.SHAPES:
                raise EngineNotFound(f"{profile.describe()} has no {kind} walls (wall "
                                     f"{wall.name}); run this scene with --engine "
                                     f"{self.alternative}")
            if wall.motion is not None and kind not in self.MOVING_SHAPES:
                raise EngineNotFound(f"{profile.describe()} cannot move {kind} walls (wall "
                                     f"{wall.name}); run this scene with --engine "
                                     f"{self.alternative}")

    def cautions(self, plan, profile: EngineProfile) -> list[str]:
        """What this build does to a plan it runs that the results do not show: one line
        each, told before the engine starts."""
        # Measured, not derived (docs/speed.md, "The quarter on every build at real sizes"
        # and "A half of the cone on LIGGGHTS and on LAMMPS 2021"): the quarter's error is
        # the same on LAMMPS 2021, LAMMPS 2025 and LIGGGHTS; a half was measured on two.
        if not plan.mirrors:
            return []
        half = self.half_measured(profile)
        if len(plan.mirrors) == 1 and half:
            return [f"a half's slump flow came out within its seed scatter of the whole "
                    f"cone's on this build ({half}); other mixes were not "
                    "measured: for a final answer on one, run the whole cone once beside it "
                    "(--sector 360)"]
        measured = ("B1: 4.6–7.2 mm long at real sizes on LAMMPS 2021, LAMMPS 2025 and "
                    "LIGGGHTS, its heap running ahead along the mirror planes")
        if len(plan.mirrors) == 1:
            measured = f"a half was not measured on this build; a quarter's {measured}"
        return ["a sector's slump flow comes out within about 7 mm of the whole cone's, not "
                f"within its seed scatter ({measured}): for a final answer, run the whole "
                "cone (--sector 360)"]

    def half_measured(self, profile: EngineProfile) -> str:
        """How a half (``--sector 180``) of B1 at real sizes compared with the whole cone on
        this build, where it was measured and held within the seed scatter; "" where not."""
        return ""

    alternative: ClassVar[str] = ""
    #: the grain–grain rolling laws (``case.ROLLING_LAWS``) this engine's decks can express
    ROLLING_LAWS: ClassVar[frozenset] = frozenset({"relative"})

    def supports_rolling(self, law: str, profile: EngineProfile) -> None:
        """Refuse in one line a rolling law this engine or build cannot run."""
        if law not in self.ROLLING_LAWS:
            raise EngineNotFound(f"{profile.describe()} has no {law} rolling law; run with "
                                 "--rolling relative, or with --engine lammps")

    # --- templates ---
    def environment(self):
        return environment(self.engine)

    def deck_templates(self, script: str) -> list[Path]:
        """The template files a scene's deck loads: its stage script and, recursively,
        what the script imports (the engine's vocabulary)."""
        import jinja2.meta
        env = self.environment()
        seen, todo = [], [f"{script}.in.j2"]
        while todo:
            name = todo.pop()
            if name in seen:
                continue
            seen.append(name)
            source = env.loader.get_source(env, name)[0]
            todo += [n for n in jinja2.meta.find_referenced_templates(env.parse(source)) if n]
        return sorted(Path(env.loader.get_source(env, n)[1]) for n in seen)

    def calibration_templates(self) -> list[Path]:
        """The template files of the two-body decks: their digest keys the calibration
        cache, so a new scene template does not invalidate calibrations."""
        return sorted(TEMPLATES / self.engine / n
                      for n in ("collision.in.j2", "pulloff.in.j2", "_contact.j2"))

    # --- running and reading output ---
    @abstractmethod
    def command(self, profile: EngineProfile, deck: str, log: str | None = None) -> list[str]:
        """The command line that runs ``deck`` in the current directory."""

    def log_name(self, resume: Resume | None = None) -> str:
        """The log file of a run, or of its resumption from ``resume``."""
        stem, suffix = self.LOG.split(".", 1)
        return self.LOG if resume is None else f"{stem}.resume-{resume.step}.{suffix}"

    @staticmethod
    def engine_error(text: str) -> str | None:
        """The engine's own first ERROR line in its output, if any."""
        m = _ERROR.search(text)
        return m.group(1).strip() if m else None

    @staticmethod
    def thermo_row(line: str) -> tuple[int, float, float, float, float] | None:
        """A run's thermo row (step, simulated time s, atoms, kinetic energy J, rms speed
        m/s), or None for any other line of the engine's output."""
        parts = line.split()
        if len(parts) == 5 and parts[0].isdigit():
            try:
                return (int(parts[0]), *(float(p) for p in parts[1:]))
            except ValueError:
                return None
        return None

    def progress_time(self, line: str) -> float | None:
        """Simulated time (s) from a thermo row."""
        row = self.thermo_row(line)
        return None if row is None else row[1]

    def progress_rows(self, text: str) -> int:
        """How many thermo rows ``text`` holds (0: the run failed while setting up)."""
        return sum(self.progress_time(line) is not None for line in text.splitlines())

    @staticmethod
    def thermo_rows(text: str, ncols: int) -> list[list[float]]:
        """Numeric thermo rows with ``ncols`` columns from an engine's output."""
        rows = []
        for line in text.splitlines():
            parts = line.split()
            if len(parts) != ncols:
                continue
            try:
                rows.append([float(p) for p in parts])
            except ValueError:
                continue
        return rows
