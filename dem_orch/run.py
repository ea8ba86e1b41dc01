"""The pipeline: one case, any scene, any engine — resolve, plan, check, calibrate, render,
run, check the stages, analyse, write. A run directory is named by a hash of everything that
determines its result (``Case.state``) and holds deck, logs, dumps, curve, metrics and
pictures.

The scene is reached only through its plan and analysis, the engine only through its
template (``engines.base.EngineTemplate``): stages, resume points, completion checks and
t = 0 iterate over the plan's stages, never over one scene's names.

A run is a transaction (``workspace.Workspace``): it is built in a staging area beside the
run directory and replaces the finished result only when complete; a finished result is
served only after its files pass their check. While the engine runs, this process writes
``stages.json`` and reads nothing but file names (restart pruning): the engine may be
halfway through any file it writes."""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import replace
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from . import __version__, meshes, stability
from .calibration import Conditions, calibrate
from .case import Case, Model
from .dumps import Frame, iter_frames, read_frames
from .engines.base import RUN_END, Resume, stage_marker
from .errors import DumpError, EngineError, RunIncomplete, RunUnstable
from .execute import COST_PER_PARTICLE_STEP, run_engine, stall_timeout
from .experiments import for_mix
from .packing import Packing, class_volume_fractions
from .report import plot_curve
from .scenes.base import Plan
from .vtk import motion_offset, snapshot_png, write_series
from .workspace import Workspace, finite, notice, workspace_error, write_atomic

__all__ = ["Case", "calibrate_case", "calibration_conditions", "find_resumes", "load_frames",
           "prune_restarts", "read_stages", "run_case", "write_atomic"]

#: the stages' start and end steps, as the engine announced them, written by this process
STAGES_FILE = "stages.json"
#: restart files kept while running: the newest may be half written when the run is killed
RESTARTS_KEPT = 2


def calibration_conditions(case: Case, model: Model | None = None) -> Conditions:
    """Where the case's collisions are calibrated: the volume-mean grain of the modelled size
    distribution, at the scene's impact speed and the fidelity's timestep and modulus."""
    model = model or case.resolve()
    return Conditions(model.psd.d_mean_volume / 2, case.glass.density,
                      case.scene.impact_speed(), case.fidelity.dt_fraction,
                      case.fidelity.shear_modulus, case.glass.poisson)


def calibrate_case(case: Case, model: Model | None = None) -> dict:
    """Damping inputs for the case's pp and pw contacts, from two-body runs at
    ``calibration_conditions``."""
    model = model or case.resolve()
    cond = calibration_conditions(case, model)
    c = case.template.contacts(model)
    return {kind: calibrate(case.profile, kind, c[kind], cond) for kind in ("pp", "pw")}


def calibration_changed(case: Case, directory: Path, model: Model | None = None) -> str | None:
    """Why the damping inputs a run directory used (its ``calibration.json``) are not the
    ones the case calibrates to now (None: they are). The run's hash covers its deck's
    sources, not the calibration's: a recalibration (new calibration templates, a cache
    entry found edited and measured again) must not leave a result run with other inputs
    standing."""
    try:
        used = json.loads((directory / "calibration.json").read_text())
        used = {k: used[k]["input"] for k in ("pp", "pw")}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return f"calibration.json is missing or damaged ({type(exc).__name__})"
    now = {k: v["input"] for k, v in calibrate_case(case, model).items()}
    if used != now:
        return (f"it ran with damping inputs {used}, the case calibrates to {now} now")
    return None


def run_case(case: Case, root: Path, force: bool = False, progress: bool = True,
             vtk: bool = False) -> dict:
    """Run (or reuse) a case; returns its results (the scene's metrics and the run's facts).

    A finished result is reused when its files pass their check (``workspace.check_result``:
    status done, state.json hashing to the case's digest, metrics.json strict JSON with the
    scene's metrics as finite numbers or None, a readable curve.csv); one that fails is run
    again, with a notice on stderr. ``force`` runs it again from the start. Either way the
    run happens in the staging area and replaces the finished result only once complete: an
    interrupted or failed run leaves the previous result as it was, and the next
    invocation without ``force`` that has no result to serve resumes from the staging
    area's restart files.

    A scene with a paired scene (the J-Ring's slump) first gets the paired case's result,
    reused from its cache or run. Every run directory gets ``snapshot.png`` (the final
    state, top and side view); with ``vtk`` also ``vtk/series.pvd`` (grains per frame and
    the walls standing, moved as the plan moves them). Both are drawn from the dumps, so a
    finished run asked for them later gets them without running the engine again.

    A read-only or full output directory raises ``WorkspaceError`` naming it.
    """
    # A fidelity the scene cannot take is refused before its paired case runs.
    case.resolve()
    ws = Workspace(case.directory(root), case.digest)
    paired_scene = case.scene.paired()
    paired = fill = None
    if force or ws.check(case) is not None:
        if paired_scene is not None:
            paired = run_case(replace(case, scene=paired_scene), root, progress=progress)
        fill = settled_fill(case, root, progress)
    with ws.locked(case):
        if not force:
            problem = ws.check(case)
            if problem is None:
                problem = calibration_changed(case, ws.final)
            if problem is None:
                served = _serve(case, ws, vtk)
                if served is not None:
                    return served
            elif ws.claims_result():
                notice(f"{ws.final}: finished result not reused: {problem}; running the "
                       "case again")
        if paired_scene is not None and paired is None:
            paired = run_case(replace(case, scene=paired_scene), root, progress=progress)
        if fill is None:
            fill = settled_fill(case, root, progress)
        had_result = ws.check(case) is None
        directory = ws.begin(case, fresh=force)
        t_start = time.perf_counter()
        try:
            planned = Planned(case, fill)
            metrics = _execute(case, directory, resume=not force, progress=progress,
                               run_dir=ws.final, planned=planned)
            if paired is not None:
                metrics = case.scene.combine(metrics, paired)
            write_pictures(case, directory, vtk=vtk, planned=planned)
            metrics["wall_time"] = time.perf_counter() - t_start
            metrics = finite(metrics)
            write_atomic(directory / "metrics.json",
                         json.dumps(metrics, indent=1, allow_nan=False))
            problem = ws.check_staged(case)
            if problem:
                raise RunIncomplete(f"{directory}: the result fails its own check "
                                    f"({problem}); log: {directory / case.template.LOG}")
        except KeyboardInterrupt:
            kept = (f"the finished result in {ws.final} is kept" if had_result else
                    "the next invocation resumes from the last restart file")
            ws.set_status("interrupted", quiet=True, error=f"stopped by the user; {kept}")
            raise
        except DumpError as exc:
            ws.set_status("incomplete", quiet=True, error=str(exc))
            raise
        except BaseException as exc:
            err = workspace_error(exc, directory) if isinstance(exc, OSError) else None
            ws.set_status("failed", quiet=True, error=str(err or exc) or type(exc).__name__)
            raise
        ws.commit(case)
        _tell_caveats(case, metrics)
        return metrics


def settled_fill(case: Case, root: Path, progress: bool = True) -> Packing | None:
    """The grains a case with a fill mix starts from: those of its fill source's run (under
    ``root``, run or reused) at t = 0, filled, struck off and settled with the fill mix's
    contacts; None for a case that fills with its own mix."""
    source = case.fill_source()
    if source is None:
        return None
    result = run_case(source, root, progress=progress)
    path = Path(result["run_dir"]) / "frames.dump"
    try:
        frame = next(iter_frames(path))
    except StopIteration:
        raise DumpError(f"{path}: no frame; run the fill mix {source.mix.name} again with "
                        "--force") from None
    return Packing(frame.positions, np.asarray(frame["radius"]), source.resolve().psd)


def _tell_caveats(case: Case, metrics: dict) -> None:
    for line in case.scene.caveats(metrics):
        notice(f"{case.mix.name}, {case.scene.name}: {line}")


def _serve(case: Case, ws: Workspace, vtk: bool) -> dict | None:
    """The finished result, its missing pictures drawn first; None when its dumps turn out
    damaged (the result is run again)."""
    metrics = json.loads((ws.final / "metrics.json").read_text())
    try:
        write_pictures(case, ws.final, vtk=vtk, only_missing=True)
    except DumpError as exc:
        notice(f"{ws.final}: finished result not reused: {exc}; running the case again")
        return None
    except OSError as exc:
        if workspace_error(exc, ws.final) is None:
            raise
        notice(f"{ws.final}: pictures not drawn ({exc.strerror}); the finished result is "
               "served without them")
    _tell_caveats(case, metrics)
    # The build's contact summary is the build's, not the run's: results written before it
    # was recorded get it from the profile that made them (the run's name holds the build).
    return {**_contact_summary(case), **metrics, "cached": True}


def _contact_summary(case: Case) -> dict:
    """How the build models a contact, where it says (``EngineProfile.contact_summary``)."""
    summary = case.profile.contact_summary()
    return {"contact": summary} if summary else {}


# --- stages and restart points ---

def read_stages(directory: Path) -> dict[str, dict]:
    """Stage → {"start": step, "end": step} as the engine announced them (``stages.json``,
    written atomically by this process, never by the engine)."""
    path = directory / STAGES_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {str(name): {k: v for k, v in rec.items() if k in ("start", "end")
                        and type(v) is int}
            for name, rec in data.items() if isinstance(rec, dict)}


def _restart_files(directory: Path, tpl) -> list[tuple[str, str, int]]:
    """(file name, stage, step) of every restart file, newest first; names that are not
    ``<prefix><stage>.<step>.restart`` are ignored."""
    found = []
    for path in directory.glob(f"{tpl.RESTART_PREFIX}*.restart"):
        parts = path.name[len(tpl.RESTART_PREFIX):].split(".")
        if len(parts) == 3 and parts[1].isdigit():
            found.append((path.name, parts[0], int(parts[1])))
    return sorted(found, key=lambda f: f[2], reverse=True)


def find_resumes(directory: Path, tpl, plan: Plan) -> list[Resume]:
    """Restart points of a killed run, most advanced first. The newest file may be half
    written (killed while writing), so the older ones stay candidates. A restart is a point
    only where the start of its stage and of every stage before it is known."""
    stages = read_stages(directory)
    names = [s.name for s in plan.stages]
    points = []
    for name, stage, step in _restart_files(directory, tpl):
        if stage not in names:
            continue
        before = names[:names.index(stage) + 1]
        starts = {n: stages.get(n, {}).get("start") for n in before}
        if all(isinstance(v, int) and v <= step for v in starts.values()):
            points.append(Resume(name, stage, step, starts))
    return points


def prune_restarts(directory: Path, tpl) -> None:
    """Delete all but the newest restart files of a running case. Called while the engine
    writes, so it reads nothing but file names."""
    for name, _, _ in _restart_files(directory, tpl)[RESTARTS_KEPT:]:
        (directory / name).unlink(missing_ok=True)


def clear_restarts(directory: Path, tpl) -> None:
    for path in directory.glob(f"{tpl.RESTART_PREFIX}*.restart"):
        path.unlink()


def _truncate_frames(path: Path, last_step: int, dump_every: int) -> bool:
    """Keep only the frames up to ``last_step``: the resumed engine appends the rest. A
    killed engine may have left the last frame cut off; frames before the damage are kept.
    False (nothing changed) when the frames up to ``last_step`` are not all there: the
    restart cannot rebuild the frames the dump lost."""
    if not path.exists():
        return False
    frames, _ = read_frames(path, partial_ok=True)
    kept = [f for f in frames if f.step <= last_step]
    if not kept or last_step - kept[-1].step >= dump_every:
        return False
    write_atomic(path, "".join(f.to_dump() for f in kept))
    return True


class StageLog:
    """The stage markers of a running engine, kept in ``stages.json`` as they arrive."""

    def __init__(self, directory: Path, known: dict | None = None):
        self.path = directory / STAGES_FILE
        self.stages = dict(known or {})
        write_atomic(self.path, json.dumps(self.stages, indent=1))

    def __call__(self, line: str) -> None:
        marker = stage_marker(line)
        if marker is None:
            return
        what, stage, step = marker
        self.stages.setdefault(stage, {})[what] = step
        write_atomic(self.path, json.dumps(self.stages, indent=1))


def _prepare(case: Case, plan: Plan, directory: Path, point: Resume | None,
             model: Model) -> dict | None:
    """Set the run directory up for a fresh start or for the resume from ``point``; returns
    the stage record the engine continues, None when ``point`` cannot be resumed from."""
    frames = directory / "frames.dump"
    if point is None:
        frames.unlink(missing_ok=True)
        return {}
    if plan.index(point.stage) >= plan.index(plan.t0_stage):
        if not _truncate_frames(frames, point.step, model.dump_every):
            return None
    else:
        frames.unlink(missing_ok=True)
    # The resumed deck skips the stages before the restart's and prints no markers for
    # them: their ends come from the killed run's record, else from the next one's start.
    recorded = read_stages(directory)
    names = [s.name for s in plan.stages]
    known = {}
    for n, start in point.starts.items():
        known[n] = {"start": start}
        k = names.index(n)
        if n != point.stage and k + 1 < len(names) and names[k + 1] in point.starts:
            after = point.starts[names[k + 1]]
            end = recorded.get(n, {}).get("end")
            known[n]["end"] = end if isinstance(end, int) and start <= end <= after else after
    return known


class Planned:
    """A case's model and plan, made on first use and then kept: a plan places every grain,
    so a run and the pictures drawn after it share one."""

    def __init__(self, case: Case, fill: Packing | None = None) -> None:
        self.case = case
        self.fill = fill

    @cached_property
    def model(self) -> Model:
        return self.case.resolve()

    @cached_property
    def plan(self) -> Plan:
        plan = self.case.scene.plan(self.model)
        return plan if self.fill is None else replace(plan, packing=self.fill)


def _execute(case: Case, directory: Path, resume: bool = True, progress: bool = True,
             run_dir: Path | None = None, planned: Planned | None = None) -> dict:
    """Run the case's engine in ``directory`` (resuming from its restart files when
    ``resume``) and analyse the frames; ``run_dir`` is where the result will live."""
    tpl = case.template
    planned = planned or Planned(case)
    model, plan = planned.model, planned.plan
    # Everything that can be refused without an engine is, before any engine process
    # (calibration's included) starts: the fidelity for this scene, the build's vocabulary,
    # the wall meshes, the stability bounds.
    case.scene.check(model)
    tpl.supports(plan, case.profile)
    tpl.supports_rolling(case.rolling, case.profile)
    for line in tpl.cautions(plan, case.profile):
        notice(f"{case.mix.name}, {case.scene.name}: {line}")
    tpl.wall_files(plan, model)
    preflight = _preflight(case, model)
    # Restart files of a run with other damping inputs are not resumed: its state is theirs.
    if resume and (directory / "calibration.json").exists() \
            and calibration_changed(case, directory, model) is not None:
        resume = False
    cal = calibrate_case(case, model)
    write_atomic(directory / "calibration.json", json.dumps(cal, indent=1))
    inputs = {k: v["input"] for k, v in cal.items()}
    (directory / "final.dump").unlink(missing_ok=True)
    candidates = find_resumes(directory, tpl, plan) if resume else []
    if not resume:
        clear_restarts(directory, tpl)
    engine_time = 0.0
    for point in [*candidates, None]:
        known = _prepare(case, plan, directory, point, model)
        if known is None:
            continue
        deck = tpl.render(plan, model, inputs, point)
        log = tpl.log_name(point)
        deck_path = deck.write(directory)
        stage_log = StageLog(directory, known)
        try:
            text, seconds = _run_with_progress(case, deck, deck_path, log, progress,
                                               stage_log, start=0.0 if point is None else
                                               point.step * model.dt,
                                               thermo_every=model.check_every)
        except EngineError as exc:
            # A half-written restart fails while being read, before the first thermo row:
            # fall back to the next older point rather than lose the run. An engine stopped
            # by the watchdog or the wall-time cap left no output of its own: not that.
            output = getattr(exc, "output", None)
            if point is not None and output and tpl.progress_rows(output) == 0:
                (directory / point.file).unlink(missing_ok=True)
                continue
            raise
        engine_time += seconds
        resumed_from = None if point is None else {"stage": point.stage, "step": point.step}
        break
    stages = stage_log.stages
    _check_complete(case, plan, deck, stages, text, directory / log)
    frames = load_frames(case, directory, log)
    _check_frames(frames, stages, plan, model.dump_every, directory / "frames.dump")
    _check_stable(frames, plan, directory / log)
    _check_kept(case, plan, text, directory / log)
    # A sector's grains also overlap their images across its planes, as in the whole heap.
    overlap = stability.check_overlaps([f.unfolded(plan.mirrors) for f in frames],
                                       case.fidelity.shear_modulus, case.fidelity.dt_fraction)
    clear_restarts(directory, tpl)
    dt = model.dt
    step0 = stages[plan.t0_stage]["start"]
    curve, result = case.scene.analysis(model, plan).run(
        ((f.step - step0) * dt, f) for f in frames)
    curve.to_csv(directory / "curve.csv", index=False, float_format="%.6g")
    scene = case.scene
    plot_curve({f"{case.mix.name}, {case.fidelity.name}": curve}, scene.curve,
               for_mix(case.mix.name, scene.kind), directory / "curve.png",
               f"{scene.curve.label.capitalize()}, mix {case.mix.name} "
               f"({case.profile.engine} {case.profile.version})")
    n0 = len(frames[0])
    return result | {
        "mix": case.mix.name, "scene": scene.name, "kind": scene.kind,
        "fidelity": case.fidelity.name, "seed": case.seed,
        "engine": case.profile.describe(), "engine_key": case.profile.key,
        **_contact_summary(case),
        "particles": n0, "particles_placed": deck.meta["particles_placed"],
        "lost_grains": n0 - len(frames[-1]), "dt": dt,
        "rayleigh_time": model.rayleigh_time,
        "simulated_time": frames[-1].step * dt, "engine_time": engine_time,
        "stages": stages, "t0_stage": plan.t0_stage,
        "resumed_from": resumed_from, "preflight": preflight,
        "max_overlap_fraction": overlap,
        "size_fractions_target": list(model.psd.volume_fractions),
        "size_fractions_achieved": class_volume_fractions(frames[0]["radius"], model.psd),
        "restitution_measured": {k: v["measured"] for k, v in cal.items()},
        "run_dir": str(run_dir or directory), "dem_orch": __version__}


def load_frames(case: Case, directory: Path, log: str | None = None) -> list[Frame]:
    """The frames of a finished run, from t = 0 to the final state (the final dump added
    when it is not already the last frame). A frame whose step is not past the one before
    (a resumed engine writing its restart step again) is dropped: times increase strictly.
    A dump missing, cut off or damaged raises DumpError naming the file and the frame."""
    path, final_path = directory / "frames.dump", directory / "final.dump"
    for p in (path, final_path):
        if not p.exists():
            raise DumpError(f"{p}: missing: {case.profile.engine} ended without writing it; "
                            f"log: {directory / (log or case.template.log_name(None))}", p,
                            None, None, True)
    frames = read_frames(path)
    final = read_frames(final_path)
    if final[-1].step > frames[-1].step:
        frames.append(final[-1])
    kept = [frames[0]]
    for f in frames[1:]:
        if f.step > kept[-1].step:
            kept.append(f)
    return kept


def write_pictures(case: Case, directory: Path, vtk: bool = False,
                   only_missing: bool = False, planned: Planned | None = None) -> None:
    """``snapshot.png`` of the final state and, with ``vtk``, the VTK series in ``vtk/``.

    Times in the series are seconds from t = 0, as in curve.csv; every wall standing from
    t = 0 on is shown, moved by its motion. The wall files are the engine-independent gmsh
    meshes of ``meshes.wall_meshes``: a whole-apparatus LIGGGHTS run ran with these very
    files, LAMMPS with analytic regions of the same geometry. A sector run is shown, in both
    pictures, as the whole heap its analysis measured: each frame unfolded across the mirror
    planes, inside the whole walls. ``only_missing`` leaves pictures that exist alone (a
    finished run asked again). ``planned``: the run's, when it was just run.
    """
    snapshot = directory / "snapshot.png"
    pvd = directory / "vtk" / "series.pvd"
    want_snapshot = not (only_missing and snapshot.exists())
    want_vtk = vtk and not (only_missing and pvd.exists())
    if not (want_snapshot or want_vtk):
        return
    planned = planned or Planned(case)
    model, plan = planned.model, planned.plan
    stages = read_stages(directory)
    step0 = stages[plan.t0_stage]["start"]
    frames = load_frames(case, directory)
    # A mirror plane is no apparatus: it is neither drawn nor meshed.
    walls = tuple(w for w in plan.walls_at(plan.t0_stage) if w.shape.kind != "mirror")
    # Removed as t = 0 begins (a gate): drawn where they stood, shown in the first frame.
    gone = plan.removed_at_start(plan.t0_stage)
    # Drawn under a temporary name and renamed: a picture cut off by a full disk or a kill
    # would otherwise count as present.
    if want_snapshot:
        when = case.scene.snapshot_time(pd.read_csv(directory / "curve.csv"))
        shown = frames[-1] if when is None else min(
            frames, key=lambda f: abs((f.step - step0) * model.dt - when))
        t_shown = (shown.step - step0) * model.dt
        # A sector is drawn as the whole heap its analysis measured.
        unfolded = (f", {case.fidelity.sector:g}° sector unfolded" if plan.mirrors else "")
        tmp = directory / f".snapshot.{os.getpid()}.png"
        try:
            snapshot_png(shown.unfolded(plan.mirrors), tmp,
                         walls=[_shape_at(w, t_shown, stages, step0, model.dt)
                                for w in walls],
                         removed=[w.shape for w in gone],
                         title=f"{case.mix.name}, {case.scene.name}, {case.fidelity.name}: "
                         f"{case.profile.engine} {case.profile.version}, "
                         f"{t_shown:.2f} s after the "
                         f"{plan.t0_stage} started{unfolded}")
            tmp.replace(snapshot)
        finally:
            tmp.unlink(missing_ok=True)
    if want_vtk:
        files = meshes.wall_meshes({w.name: w.shape for w in walls + gone},
                                   case.fidelity.mesh_size, meshes.default_cache())
        offsets = {w.name: motion_offset(w.motion, (stages[w.motion.stage]["start"] - step0)
                                         * model.dt)
                   for w in walls if w.motion and w.motion.stage in stages}
        tmp = directory / f".vtk.{os.getpid()}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        try:
            write_series([((f.step - step0) * model.dt, f.unfolded(plan.mirrors))
                          for f in frames], files, tmp,
                         wall_offsets=offsets, until={w.name: 0.0 for w in gone})
            shutil.rmtree(pvd.parent, ignore_errors=True)
            tmp.rename(pvd.parent)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


def _shape_at(wall, t: float, stages: dict, step0: int, dt: float):
    """A wall's shape where it stands at time ``t`` (s from t = 0): moved by its motion when
    the shape can say where it is (``moved``), else as placed."""
    if wall.motion is None or not hasattr(wall.shape, "moved") \
            or wall.motion.stage not in stages:
        return wall.shape
    start = (stages[wall.motion.stage]["start"] - step0) * dt
    return wall.shape.moved(motion_offset(wall.motion, start)(t))


def _run_with_progress(case: Case, deck, deck_path: Path, log: str, progress: bool,
                       stage_log: StageLog, start: float, thermo_every: int):
    total = deck.meta["simulated_time_cap"]
    bar = tqdm(total=round(total, 2), initial=round(start, 2), unit="s sim",
               desc=f"{case.mix.name} {case.scene.kind}",
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s "
                          "[{elapsed}<{remaining}]", leave=False,
               disable=None if progress else True)

    def advance(t: float) -> None:
        bar.update(max(0.0, min(t, total) - bar.n))
        prune_restarts(deck_path.parent, case.template)

    watch = stability.EnergyWatch(deck.meta["potential_energy"], case.fidelity.dt_fraction)
    # The engine prints a thermo row every check interval; much longer without a line of
    # output and it is hung (a dead file system, a deadlocked rank, a stopped process).
    interval = deck.meta["particles_placed"] * thermo_every * COST_PER_PARTICLE_STEP

    def monitor(line: str) -> None:
        stage_log(line)
        row = case.template.thermo_row(line)
        if row is not None:
            watch(row[1], row[3])

    try:
        return run_engine(case.profile, deck_path, total_time=total, progress=advance,
                          monitor=monitor, log=log, processes=case.processes,
                          stall_timeout=stall_timeout(interval))
    finally:
        bar.close()


def _preflight(case: Case, model: Model) -> dict:
    """Cheap checks of the fidelity against the scene's hardest impact, before any engine."""
    f = case.fidelity
    return stability.preflight(stability.fastest_impact(case.scene.drop_height(model),
                                                        model.r_min),
                               case.glass.density, f.shear_modulus, case.glass.poisson,
                               model.dt, f.dt_fraction)


def _check_complete(case: Case, plan: Plan, deck, stages: dict, text: str, log: Path) -> None:
    """Every stage must have ended, and a stage that hit its cap instead of meeting its rule
    yields no metrics."""
    caps = deck.meta["stage_caps"]
    for st in plan.stages:
        got = stages.get(st.name, {})
        if "start" not in got or "end" not in got:
            raise EngineError(f"{case.profile.engine} ended before the end of stage "
                              f"{st.name}; log: {log}")
        if st.end.rule != "time" and got["end"] - got["start"] >= caps[st.name]:
            raise RunIncomplete(f"stage {st.name} was still moving at its cap of "
                                f"{st.end.cap:g} s (rest: rms speed < {st.end.speed:g} m/s); "
                                f"raise {st.end.cap_key} in the scene; log: {log}")
    if RUN_END not in text:
        raise EngineError(f"{case.profile.engine} ended before writing the final state; "
                          f"log: {log}")


def _check_frames(frames: list[Frame], stages: dict, plan: Plan, dump_every: int,
                  path: Path) -> None:
    """The dump holds a frame every ``dump_every`` steps from the start of the t = 0 stage to
    the end of the last stage. A dump cut off between two frames reads without an error,
    yet its curve would skip the time it lost."""
    steps = [f.step for f in frames]
    last = stages[plan.stages[-1].name]["end"]
    bounds = [stages[plan.t0_stage]["start"], *steps, last]
    for k in range(len(bounds) - 1):
        if bounds[k + 1] - bounds[k] > dump_every:
            raise DumpError(f"{path}: dump cut off: no frame between step {bounds[k]} and "
                            f"step {bounds[k + 1]} (before frame {k}; one every {dump_every} "
                            "steps expected); the engine stopped writing it (killed, or the "
                            "disk full): run the case again", path, k, bounds[k], True)


def _check_stable(frames: list[Frame], plan: Plan, log: Path) -> None:
    """A run whose grains vanished or went non-finite yields no metrics."""
    n0, n1 = len(frames[0]), len(frames[-1])
    for f in frames:
        if not all(np.isfinite(v).all() for v in f.columns.values()):
            raise RunUnstable(f"non-finite positions or velocities at step {f.step}; lower "
                              f"--dt-fraction; log: {log}")
    if plan.lost_limit is not None and n0 - n1 > plan.lost_limit * n0:
        plate = next((w.shape for w in plan.walls if w.shape.kind == "plate"), None)
        if plate is not None and off_the_plate(frames, plate.size) >= n0 - n1:
            raise RunUnstable(f"{n0 - n1} of {n0} grains rolled off the {plate.size:g} m "
                              f"plate's edge (limit {plan.lost_limit:.0%}): the heap spread "
                              "past the plate, so its spread is cut short; raise plate_size "
                              f"in the scene; log: {log}")
        raise RunUnstable(f"{n0 - n1} of {n0} grains left the domain (limit "
                          f"{plan.lost_limit:.0%}); the run is unstable — lower "
                          f"--dt-fraction; log: {log}")


def _check_kept(case: Case, plan: Plan, text: str, log: Path) -> None:
    """``_check_stable``'s lost-grain limit for the stages before the t = 0 stage, which the
    frames do not reach: at a timestep too long for its contacts a fill can lose all grains
    but one, which the strike-off then leaves to be measured. No such stage that deletes no
    grains while it runs (every one but a drained stage) may lose more than the plan's limit
    of them; counted from the engine's thermo rows between each stage's markers, after its
    own deletions (a strike-off) have run."""
    if plan.lost_limit is None:
        return
    before = plan.stages[:plan.index(plan.t0_stage)]
    kept = {st.name for st in before if st.end.rule != "drained"}
    counts: dict[str, list[float]] = {}
    stage = None
    for line in text.splitlines():
        marker = stage_marker(line)
        if marker:
            stage = marker[1] if marker[0] == "start" else None
            continue
        row = case.template.thermo_row(line)
        if row is not None and stage in kept:
            counts.setdefault(stage, []).append(row[2])
    for name, atoms in counts.items():
        lost = atoms[0] - min(atoms)
        if lost > plan.lost_limit * atoms[0]:
            raise RunUnstable(f"{lost:.0f} of {atoms[0]:.0f} grains left the domain during "
                              f"the {name} stage (limit {plan.lost_limit:.0%}); the run is "
                              f"unstable — lower --dt-fraction; log: {log}")


def off_the_plate(frames: list[Frame], size: float) -> int:
    """How many of the grains lost between one frame and the next stood beyond the edge of
    the square plate of side ``size`` (m) in the earlier frame. The dumps carry no atom
    IDs, so a loss counts as off the plate as far as that many grains were out there: a
    grain past the edge leaves the box at its side within a frame or two, where a run blowing
    up loses grains anywhere."""
    half = size / 2
    count = 0
    for before, after in zip(frames, frames[1:]):
        lost = len(before) - len(after)
        if lost > 0:
            out = int((np.abs(before.positions[:, :2]).max(axis=1) > half).sum())
            count += min(lost, out)
    return count
