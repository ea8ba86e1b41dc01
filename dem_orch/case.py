"""A Case (the state point: mix, scene, fidelity, seed, engine) and the Model resolved from
it once: everything derived from a case is computed here and passed on, never recomputed."""

from __future__ import annotations

import hashlib
import inspect
import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from . import __version__
from . import physics as ph
from .engines import template
from .engines.profiles import EngineProfile
from .errors import InputError
from .fidelity import Fidelity
from .mixes import Material, Mix, SizeDistribution
from .scenes.base import Scene


@dataclass(frozen=True)
class Model:
    """A case as modelled: the size distribution scaled by the fidelity, the smallest radius,
    the timestep and the Rayleigh time it is a fraction of (s), the neighbour skin (m).
    ``psd`` is always the scaled one; the study's own stays in ``case.psd``."""

    case: "Case"
    psd: SizeDistribution
    r_min: float
    dt: float
    rayleigh_time: float
    skin: float

    def steps(self, seconds: float) -> int:
        """Whole steps in ``seconds`` (s), at least one."""
        return max(1, round(seconds / self.dt))

    def cap_steps(self, seconds: float) -> int:
        """Steps a stage capped at ``seconds`` (s) may run: never fewer than the cap."""
        return math.ceil(seconds / self.dt)

    @property
    def dump_every(self) -> int:
        return self.steps(self.case.fidelity.dump_interval)

    @property
    def check_every(self) -> int:
        return self.steps(self.case.scene.check_interval)

    @property
    def restart_every(self) -> int:
        return self.steps(self.case.scene.checkpoint_interval)


#: How a grain–grain contact resists rolling. Grain–wall contacts resist the grain's spin
#: with the engine's rolling spring under both: a wall does not spin, so there the grain's
#: own spin is the relative one.
ROLLING_LAWS = {
    "relative": "the engine's rolling spring, capped at the study's torque, against the two "
                "grains' relative spin (LAMMPS rolling sds, LIGGGHTS epsd2)",
    "own-spin": "the study's torque μ_r·F_n·R_i against each grain's own spin at each of "
                "its contacts (EDEM's standard rolling friction, which the study ran); "
                "LAMMPS builds with the PYTHON package",
}


@dataclass(frozen=True)
class Case:
    mix: Mix
    scene: Scene
    fidelity: Fidelity
    profile: EngineProfile
    glass: Material
    steel: Material
    psd: SizeDistribution
    seed: int = 1
    processes: int = 1     # MPI ranks of the engine
    #: the mix whose settled, struck-off fill this case starts from (None: its own). The
    #: fill is the same case run with that mix; this one re-settles it with its own contacts.
    fill_mix: Mix | None = None
    #: the grain–grain rolling law, a key of ROLLING_LAWS
    rolling: str = "relative"

    def __post_init__(self):
        if self.rolling not in ROLLING_LAWS:
            raise InputError(f"rolling law {self.rolling!r} is unknown; choose from "
                             + ", ".join(ROLLING_LAWS))

    @property
    def template(self):
        """The engine template (``dem_orch.engines.base.EngineTemplate``) of the case."""
        return template(self.profile.engine)

    def resolve(self) -> Model:
        if float(self.fidelity.sector) not in self.scene.sectors:
            raise InputError(f"scene {self.scene.name} cannot be modelled as a "
                             f"{self.fidelity.sector:g}° sector: no mirror plane through its "
                             "axis leaves its walls unchanged; use --sector 360")
        psd = self.psd.scaled(self.fidelity.size_scale)
        f, g = self.fidelity, self.glass
        r_min = psd.d_min / 2
        dt = ph.timestep(f.dt_fraction, r_min, g.density, f.shear_modulus, g.poisson)
        return Model(self, psd, r_min, dt, dt / f.dt_fraction, ph.neighbor_skin(psd.d_min))

    def sources(self) -> list[Path]:
        """Files whose content decides the deck: the templates it loads and the code that
        renders it — the scene's module and those of the scenes it is built on, the engine
        template's modules, and the shared physics, packing, shapes and deck code."""
        from . import packing, shapes
        from .engines import base as engine_base
        from .engines import deck
        from .scenes import base
        modules = {ph, packing, shapes, base, engine_base, deck,
                   *self.template.code_modules()}
        modules |= {inspect.getmodule(c) for c in _scene_classes(self.scene)}
        modules |= {inspect.getmodule(c) for c in type(self.template).__mro__
                    if c.__module__.startswith("dem_orch.")}
        code = {Path(inspect.getfile(m)) for m in modules}
        return sorted(code) + self.template.deck_templates(self.scene.script)

    def state(self) -> dict:
        """Everything the result depends on; its hash names the run directory. The number of
        MPI ranks counts: another domain decomposition sums forces in another order, and the
        chaotic flow carries that difference up to the seed scatter."""
        h = hashlib.sha256()
        for path in self.sources():
            h.update(path.name.encode())
            h.update(path.read_bytes())
        state = {"mix": self.mix.as_dict(), "scene": self.scene.as_dict(),
                 "fidelity": self.fidelity.as_dict(), "seed": self.seed,
                 "engine": {"key": self.profile.key, "version": self.profile.version},
                 "materials": [asdict(self.glass), asdict(self.steel)],
                 "psd": asdict(self.psd), "sources": h.hexdigest(), "dem_orch": __version__}
        if self.processes > 1:
            state["processes"] = self.processes
        if self.fill_source() is not None:
            state["fill_mix"] = self.fill_mix.as_dict()
        if self.rolling != "relative":
            state["rolling"] = self.rolling
        return state

    def fill_source(self) -> "Case | None":
        """The case whose fill this one starts from: the same state point with the fill
        mix (its own fill), or None when the case fills with its own mix."""
        if self.fill_mix is None or self.fill_mix == self.mix:
            return None
        return replace(self, mix=self.fill_mix, fill_mix=None)

    @property
    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.state(), sort_keys=True).encode()).hexdigest()

    def directory(self, root: Path) -> Path:
        tags = "" if self.fill_source() is None else f"-fill{self.fill_mix.name}"
        tags += "" if self.rolling == "relative" else f"-{self.rolling}"
        return root / (f"{self.scene.name}-{self.mix.name}{tags}-{self.fidelity.name}-"
                       f"s{self.seed}-{self.profile.key}-{self.digest[:10]}")


def _scene_classes(scene) -> set[type]:
    """The scene's class and those of the scenes it holds (a J-Ring holds its slump)."""
    from dataclasses import fields, is_dataclass
    found = {type(scene)}
    if is_dataclass(scene):
        for f in fields(scene):
            value = getattr(scene, f.name)
            if isinstance(value, Scene):
                found |= _scene_classes(value)
    return found
