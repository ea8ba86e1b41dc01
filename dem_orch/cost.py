"""What a run will cost, before it runs: grains, steps and engine time predicted for a scene at
a fidelity from measured runs of that scene on that engine.

A measured run (:func:`measure`) gives, per stage, its simulated length (s) and its
particle-steps (Σ grains × steps, from the engine's thermo rows, so that a stage whose grain
count changes, as the V-funnel's discharge, counts at its own sizes), and the engine's time
per particle-step. A prediction (:func:`predict`) starts from the measured run nearest in
size scale and scales it with the fidelity:

- grains ∝ s⁻³ at size scale s: a scene fills a given solid volume, whatever the grains;
  and ∝ the sector modelled (a quarter between mirror planes holds a quarter of them);
- the timestep ∝ s·f·√(1/G), f the fraction of the Rayleigh time T_R = πR√(ρ/G)/(0.1631ν +
  0.8766) of the smallest sphere (R ∝ s) and G the model shear modulus;
- a stage's simulated length: stages that end on a rule (at rest, drained) last as long as
  the grains take, and that moves with their size (the slump's fill and flow end 0.75 and
  1.8 s after they start at ×2, 0.55 and 1.35 s at real sizes). Between two size scales
  measured, each stage's length follows the power law through them; outside the scales
  measured, it keeps the nearest run's;
- particle-steps ∝ grains × stage length / timestep, so at fixed stage lengths the engine time
  ∝ s⁻⁴ / f · √G;
- the engine time per particle-step: that of the nearest run made on one core. A run on
  several MPI ranks gives stage lengths and particle-steps, but its time per particle-step is
  the ranks' wall time, not one core's; it is used (times its ranks, as core time) only where
  no one-core run exists.

What this leaves out, and what the check against measured runs (``dem-run cost --check``)
measures: the cost per particle-step moves with the share of grains at a wall (larger at
coarse sizes), with the neighbour lists' skin, and with the machine's speed on the day.

The measured runs are kept in ``cases/costs.json``, one per scene, engine build, size scale
and sector, each with its run's name, written by ``dem-run cost --record RUN_DIR...``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .engines import template
from .errors import InputError
from .fidelity import Fidelity
from .paths import CASES

#: the measured runs the predictions start from
COSTS = CASES / "costs.json"


@dataclass(frozen=True)
class RunCost:
    """One measured run: its scene, engine build and fidelity numbers; grains placed and at
    the first stage after the strike-off; the timestep (s); per stage, simulated length (s)
    and particle-steps; the engine's wall time (s) on ``processes`` MPI ranks; the sector
    modelled (degrees)."""

    run: str
    scene: str
    engine: str
    size_scale: float
    shear_modulus: float
    dt_fraction: float
    dt: float
    grains_placed: int
    grains: int
    stages: dict[str, dict[str, float]] = field(default_factory=dict)
    engine_time: float = 0.0
    processes: int = 1
    sector: float = 360.0

    @property
    def particle_steps(self) -> float:
        return sum(s["particle_steps"] for s in self.stages.values())

    @property
    def cost_per_particle_step(self) -> float:
        """Engine wall time per particle-step, s, on the run's ``processes`` ranks."""
        return self.engine_time / self.particle_steps

    @property
    def core_cost_per_particle_step(self) -> float:
        """Core time per particle-step, s: the wall time times the ranks that shared it."""
        return self.cost_per_particle_step * self.processes


@dataclass(frozen=True)
class Prediction:
    """Grains placed and after the strike-off, timestep (s), per stage its simulated length
    (s), particle-steps and engine time (s, one core) of a scene at a fidelity; the measured
    run it was scaled from, the one whose time per particle-step it took, and the size scales
    of the runs the stage lengths came from."""

    grains_placed: int
    grains: int
    dt: float
    stage_times: dict[str, float]
    particle_steps: float
    engine_time: float
    reference: RunCost
    timing: RunCost
    length_scales: tuple[float, ...]


def _read_json(path: Path, what: str) -> dict:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path.parent}: no {path.name}; {what}") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: unreadable ({exc}); {what}") from None


def measure(run_dir: Path) -> RunCost:
    """The cost of a finished run, from its ``state.json``, ``metrics.json``, ``stages.json``
    and engine log (InputError naming the file if one is missing or damaged)."""
    run_dir = Path(run_dir)
    need = "give the directory of a finished run"
    state = _read_json(run_dir / "state.json", need)
    metrics = _read_json(run_dir / "metrics.json", need)
    stages = _read_json(run_dir / "stages.json", need)
    try:
        engine = metrics["engine_key"].split("-")[0]
        tpl = template(engine)
        log = (run_dir / tpl.LOG).read_text(errors="replace")
        rows = [r for r in map(tpl.thermo_row, log.splitlines()) if r]
        dt, fid = float(metrics["dt"]), state["fidelity"]
        per_stage = {}
        for name, span in stages.items():
            start, end = int(span["start"]), int(span["end"])
            # The segments between consecutive thermo rows (in the log's order) inside the
            # stage, each at its first row's grain count. A run's first row repeats the
            # step of the last one before it, with the grains a strike-off left: a segment
            # of no steps. A resumed run goes back to its restart's step: the steps between
            # that and the kill were run twice, and count twice, as they do in engine time.
            inside = [(s, n) for s, _, n, _, _ in rows if start <= s <= end]
            steps = sum((s1 - s0) * n0 for (s0, n0), (s1, _) in zip(inside, inside[1:])
                        if s1 > s0)
            per_stage[name] = {"time": (end - start) * dt, "particle_steps": float(steps)}
        return RunCost(run=run_dir.name, scene=state["scene"]["name"],
                       engine=metrics["engine_key"], size_scale=float(fid["size_scale"]),
                       shear_modulus=float(fid["shear_modulus"]),
                       dt_fraction=float(fid["dt_fraction"]), dt=dt,
                       grains_placed=int(metrics["particles_placed"]),
                       grains=int(metrics["particles"]), stages=per_stage,
                       engine_time=float(metrics["engine_time"]),
                       processes=int(state.get("processes", 1)),
                       sector=float(fid.get("sector", 360.0)))
    except FileNotFoundError as exc:
        raise InputError(f"{run_dir}: no engine log {Path(exc.filename).name}; {need}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{run_dir}: a finished run's record lacks {exc}; {need}") from None


def _distance(a: float, b: float) -> float:
    """How far apart two size scales are, as a ratio either way."""
    return abs(math.log(a / b))


def stage_time(refs: list[RunCost], stage: str, size_scale: float) -> tuple[float, tuple]:
    """Simulated length (s) of ``stage`` at ``size_scale``, and the size scales it came from:
    between runs of ``refs`` (of distinct scales) that have the stage, the power law through
    the nearest below and above; outside them, the nearest run's own length (the slump's lift
    lasts 1.35 s at ×1 and 1.8 s at both ×2 and ×2.5: the law does not carry beyond)."""
    have = {}
    for r in refs:
        t = r.stages.get(stage, {}).get("time", 0.0)
        if t > 0:
            have.setdefault(r.size_scale, t)
    if not have:
        return 0.0, ()
    below = [x for x in have if x <= size_scale]
    above = [x for x in have if x >= size_scale]
    if not below or not above:
        sa = min(have, key=lambda x: _distance(x, size_scale))
        return have[sa], (sa,)
    sa, sb = max(below), min(above)
    ta, tb = have[sa], have[sb]
    if sa == sb:
        return ta, (sa,)
    k = math.log(tb / ta) / math.log(sb / sa)
    return ta * (size_scale / sa) ** k, (sa, sb)


def predict(refs: RunCost | list[RunCost], fidelity: Fidelity) -> Prediction:
    """The scene of ``refs`` (measured runs of one scene on one engine build) at ``fidelity``
    (module docstring)."""
    refs = [refs] if isinstance(refs, RunCost) else list(refs)
    if not refs:
        raise InputError("cost: no measured run to predict from; record one with dem-run "
                         "cost --record")
    s = fidelity.size_scale
    # Runs of the same sector where there are any: a sector's stages may end at other times
    # (its rest rule averages over fewer grains).
    refs = [r for r in refs if r.sector == fidelity.sector] or refs
    ref = min(refs, key=lambda r: _distance(r.size_scale, s))
    grains = (ref.size_scale / s) ** 3 * fidelity.sector / ref.sector
    dt = (ref.dt * s / ref.size_scale * fidelity.dt_fraction / ref.dt_fraction
          * math.sqrt(ref.shear_modulus / fidelity.shear_modulus))
    times, steps, scales = {}, 0.0, set()
    for name, st in ref.stages.items():
        t, used = stage_time(refs, name, s)
        times[name] = t
        scales.update(used)
        longer = t / st["time"] if st["time"] > 0 else 1.0
        steps += st["particle_steps"] * grains * ref.dt / dt * longer
    one_core = [r for r in refs if r.processes == 1]
    timing = min(one_core or refs, key=lambda r: _distance(r.size_scale, s))
    return Prediction(round(ref.grains_placed * grains), round(ref.grains * grains), dt, times,
                      steps, steps * timing.core_cost_per_particle_step, ref, timing,
                      tuple(sorted(scales)))


def load(path: Path | None = None) -> list[RunCost]:
    """The measured runs of ``path`` (default ``cases/costs.json``; none if it does not
    exist)."""
    path = Path(path or COSTS)
    if not path.exists():
        return []
    data = _read_json(path, "write it again with dem-run cost --record")
    try:
        return [RunCost(**row) for row in data["runs"]]
    except (KeyError, TypeError) as exc:
        raise InputError(f"{path}: malformed ({exc}); write it again with dem-run cost "
                         "--record") from None


def record(runs: list[RunCost], path: Path | None = None) -> list[RunCost]:
    """Add ``runs`` to the file at ``path`` (default ``cases/costs.json``), each replacing a
    kept run of its scene, engine build, size scale and sector; returns what the file now
    holds."""
    path = Path(path or COSTS)

    def key(r):
        return r.scene, r.engine, r.size_scale, r.sector
    new = {key(r) for r in runs}
    kept = [r for r in load(path) if key(r) not in new] + list(runs)
    kept.sort(key=lambda r: (r.scene, r.engine, -r.size_scale, -r.sector))
    text = json.dumps({"runs": [asdict(r) for r in kept]}, indent=1) + "\n"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return kept


def references_for(runs: list[RunCost], scene: str, engine: str) -> list[RunCost]:
    """The measured runs of ``scene`` on the engine build ``engine`` (a key such as
    lammps-20210929u2), or else on that engine family's newest build measured."""
    same = [r for r in runs if r.scene == scene]
    exact = [r for r in same if r.engine == engine]
    if exact:
        return exact
    family = [r for r in same if r.engine.split("-")[0] == engine.split("-")[0]]
    newest = max((r.engine for r in family), default=None)
    return [r for r in family if r.engine == newest]
