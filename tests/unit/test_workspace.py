"""Run directories as transactions: a run is built in a staging area and replaces the finished
result only when complete; a finished result is served only when its files pass their check;
a damaged dump never gives "done"; a silent engine is stopped; an unwritable or full output
directory gives one line. Fake engines stand in for the faults a real one cannot be made to
produce on demand (hanging, dying mid-run, cutting its dump off, exiting 0 without a final
state); the state machine of the run directory is explored with a stub of the engine."""

import errno
import io
import json
import os
import pathlib
import stat
import sys
import threading
import time
import uuid
from contextlib import contextmanager
from dataclasses import replace
from datetime import date
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, event, given, settings, strategies as st

from dem_orch import execute, workspace
from dem_orch import run as run_module
from dem_orch.case import Case
from dem_orch.dumps import Frame
from dem_orch.engines.base import RUN_END, STAGE_END, STAGE_START
from dem_orch.engines.profiles import CAPABILITIES, EngineProfile
from dem_orch.errors import DemOrchError, DumpError, EngineError, InputError, WorkspaceError
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.run import run_case
from dem_orch.scenes import load_scene
from dem_orch.workspace import Workspace, check_result

CALIBRATION = {"pp": {"input": 0.3, "measured": 0.25}, "pw": {"input": 0.3, "measured": 0.25}}


def _case(executable="/nonexistent/lmp") -> Case:
    m = load_materials()
    profile = EngineProfile("lammps", executable, "29 Sep 2021 - Update 2", date(2021, 9, 29),
                            {}, CAPABILITIES["lammps"][0][1])
    return Case(mix=load_mix("B1"), scene=load_scene("slump_small"),
                fidelity=load_preset("test"), profile=profile, glass=m["glass"],
                steel=m["steel"], psd=load_psd(), seed=1)


# --- a fake engine that follows a script of what a run prints and writes ---

FAKE_ENGINE = '''#!{python}
"""Stands in for lmp: follows the event script $FAKE_SCRIPT (what a run of the half-size slump
prints and writes, step by step) in the current directory; $FAKE_MODE damages it from step
$FAKE_AT on. A resumed run (log.resume-<step>) replays what comes after its restart step."""
import json, os, signal, sys, time
from pathlib import Path

args = sys.argv[1:]
log = args[args.index("-log") + 1]
events = json.loads(Path(os.environ["FAKE_SCRIPT"]).read_text())
mode, at = os.environ.get("FAKE_MODE", "ok"), int(os.environ.get("FAKE_AT", "0"))
with open(os.environ["FAKE_CALLS"], "a") as fh:
    fh.write(f"{{os.getpid()}} {{log}}\\n")
resumed = int(log.split("resume-")[1].split(".")[0]) if "resume-" in log else -1
Path(log).write_text("fake engine\\n")
frames = None
for step, kind, payload in events:
    if step <= resumed:
        continue
    if step >= at and mode == "hang":
        time.sleep(3600)
    if step >= at and mode == "die":
        os.kill(os.getpid(), signal.SIGKILL)
    if step >= at and mode == "error":
        print("ERROR: Lost atoms: original 422 current 3 (fake)", flush=True)
        sys.exit(1)
    if kind == "print":
        print(payload, flush=True)
    elif kind == "frame":
        if frames is None:
            frames = open("frames.dump", "a" if resumed >= 0 else "w")
        frames.write(payload)
        frames.flush()
    elif kind == "restart":
        Path(payload).write_text("restart")
    elif kind == "final":
        frames.close()
        data = Path("frames.dump").read_bytes()
        if mode == "truncate":      # the file ends inside an atom line
            cut = len(data) * 2 // 3
            Path("frames.dump").write_bytes(data[:cut - 3 if data[cut - 1] == 10 else cut])
        elif mode == "gap":         # whole frames lost at the end
            Path("frames.dump").write_bytes(data[:data.rfind(b"ITEM: TIMESTEP", 0,
                                                             len(data) * 2 // 3)])
        if mode != "lie":
            Path("final.dump").write_text(payload)
'''


def _events(case: Case) -> list:
    """The half-size slump as an engine runs it: stage markers, a thermo row every check
    interval, restart files every checkpoint interval, frames every dump interval from the
    start of the lift, the final state. The grains spread outwards over the lift (x, y
    scaled up from the packing: no overlap appears)."""
    model = case.resolve()
    plan = case.scene.plan(model)
    check, every, rs = model.check_every, model.dump_every, model.restart_every
    pos, radii = plan.packing.positions, plan.packing.radii
    n = len(radii)
    box = np.array([[lo, hi] for lo, hi in zip(*plan.box)], dtype=float)
    lengths = {"fill": 2 * rs, "strike": model.cap_steps(plan.stage("strike").end.cap),
               plan.t0_stage: 12 * every}
    events, step = [], 0

    def frame(s: int, spread: float) -> str:
        cols = {"x": pos[:, 0] * spread, "y": pos[:, 1] * spread, "z": pos[:, 2],
                "radius": radii, "vz": np.zeros(n)}
        return Frame(s, box, {c: cols[c] for c in plan.dump_columns}).to_dump()

    for stage in plan.stages:
        start, end = step, step + lengths[stage.name]
        events.append([start, "print", f"{STAGE_START} {stage.name} {start}"])
        if stage.name == plan.t0_stage:
            events.append([start, "frame", frame(start, 1.0)])
        for s in range(start + 1, end + 1):
            if s % check == 0:
                events.append([s, "print", f"{s} {s * model.dt:.8g} {n} 1e-07 0.01"])
            if s % rs == 0:
                events.append([s, "restart", f"restart-{stage.name}.{s}.restart"])
            if stage.name == plan.t0_stage and s % every == 0:
                events.append([s, "frame", frame(s, 1.0 + 0.5 * (s - start) / (end - start))])
        events.append([end, "print", f"{STAGE_END} {stage.name} {end}"])
        step = end
    events.append([step, "final", frame(step, 1.5)])
    events.append([step, "print", f"{RUN_END} {step}"])
    return events


@pytest.fixture(scope="module")
def fake_script(tmp_path_factory):
    path = tmp_path_factory.mktemp("fake") / "script.json"
    path.write_text(json.dumps(_events(_case())))
    return path


class Fake:
    """The fake engine plugged into the pipeline: its case, output root, mode and calls."""

    def __init__(self, tmp_path: Path, script: Path, monkeypatch):
        exe = tmp_path / "bin" / "lmp"
        exe.parent.mkdir()
        exe.write_text(FAKE_ENGINE.format(python=sys.executable))
        exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
        self.calls_file = tmp_path / "calls.txt"
        self.calls_file.touch()
        self.monkeypatch = monkeypatch
        monkeypatch.setenv("FAKE_SCRIPT", str(script))
        monkeypatch.setenv("FAKE_CALLS", str(self.calls_file))
        self.mode("ok")
        # Calibration runs two-body collisions on the engine, the packing and the pictures
        # take seconds: none of them is what is tested here.
        monkeypatch.setattr(run_module, "calibrate_case", lambda case, model=None: CALIBRATION)
        monkeypatch.setattr(run_module, "snapshot_png",
                            lambda frame, path, **kw: Path(path).write_bytes(b"\x89PNG"))
        monkeypatch.setattr(run_module, "plot_curve",
                            lambda curves, spec, exp, path, title: path.write_bytes(b"PNG"))
        self.case = _case(str(exe))
        scene_type, plans = type(self.case.scene), {}
        real_plan = scene_type.plan

        def plan(scene, model):
            key = (scene.name, model.dt)
            if key not in plans:
                plans[key] = real_plan(scene, model)
            return plans[key]
        monkeypatch.setattr(scene_type, "plan", plan)
        self.root = tmp_path / "runs"
        self.ws = Workspace(self.case.directory(self.root))

    def mode(self, mode: str, at: int = 0) -> None:
        self.monkeypatch.setenv("FAKE_MODE", mode)
        self.monkeypatch.setenv("FAKE_AT", str(at))

    def calls(self) -> list[tuple[int, str]]:
        return [(int(p), log) for p, log in
                (line.split() for line in self.calls_file.read_text().splitlines())]

    def run(self, **kw) -> dict:
        return run_case(self.case, self.root, progress=False, **kw)


@pytest.fixture
def fake(tmp_path, fake_script, monkeypatch):
    return Fake(tmp_path, fake_script, monkeypatch)


def _files(directory: Path) -> dict[str, bytes]:
    """Every file of a directory by relative name (the lock file aside), with its bytes."""
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*"))
            if p.is_file() and p.name != ".lock"}


def _status(directory: Path) -> dict:
    return json.loads((directory / "status.json").read_text())


def _one_line(exc) -> str:
    text = str(exc)
    assert "\n" not in text and "Traceback" not in text
    return text


def _lift_restart_step(fake: Fake) -> int:
    events = json.loads(Path(os.environ["FAKE_SCRIPT"]).read_text())
    return min(s for s, kind, name in events if kind == "restart" and "lift" in name)


# --- 1. runs are transactions ---

def test_a_run_is_built_in_the_staging_area_and_committed_whole(fake):
    first = fake.run()
    assert first["run_dir"] == str(fake.ws.final)
    assert sorted(p.name for p in fake.root.iterdir()) == [fake.ws.final.name]
    status = _status(fake.ws.final)
    assert status["state"] == "done" and status["generation"] == 1
    assert check_result(fake.case, fake.ws.final) is None
    for name in ("frames.dump", "final.dump", "curve.csv", "snapshot.png", "state.json"):
        assert (fake.ws.final / name).is_file(), name
    again = fake.run()
    assert again["cached"] is True and len(fake.calls()) == 1
    assert again["slump_flow"] == first["slump_flow"]


def _interrupt_in_the_lift(monkeypatch):
    """Ctrl-C once the engine has announced the lift and written a restart in it, as the
    terminal's SIGINT reaches dem-run (the fake runs ahead of what dem-run has read)."""
    real = run_module.prune_restarts

    def prune(directory, tpl):
        real(directory, tpl)
        if ("start" in run_module.read_stages(directory).get("lift", {})
                and list(directory.glob("restart-lift.*.restart"))):
            raise KeyboardInterrupt
    monkeypatch.setattr(run_module, "prune_restarts", prune)


def test_an_interrupted_force_leaves_the_finished_result_intact_and_servable(fake,
                                                                            monkeypatch):
    fake.run()
    before = _files(fake.ws.final)
    with monkeypatch.context() as m, pytest.raises(KeyboardInterrupt):
        _interrupt_in_the_lift(m)
        fake.run(force=True)
    assert _files(fake.ws.final) == before
    staged = _status(fake.ws.staging)
    assert staged["state"] == "interrupted"
    assert str(fake.ws.final) in staged["error"] and "kept" in staged["error"]
    assert list(fake.ws.staging.glob("restart-lift.*.restart"))
    calls = len(fake.calls())
    served = run_case(fake.case, fake.root, progress=False)
    assert served["cached"] is True and len(fake.calls()) == calls
    assert _files(fake.ws.final) == before


def test_a_failed_force_leaves_the_finished_result_intact(fake):
    first = fake.run()
    before = _files(fake.ws.final)
    fake.mode("error", at=_lift_restart_step(fake) + 1)
    with pytest.raises(EngineError, match="Lost atoms"):
        fake.run(force=True)
    assert _files(fake.ws.final) == before
    assert _status(fake.ws.staging)["state"] == "failed"
    assert fake.run()["slump_flow"] == first["slump_flow"]


def test_a_completed_force_replaces_the_result_in_one_step(fake):
    fake.run()
    fake.run(force=True)
    assert sorted(p.name for p in fake.root.iterdir()) == [fake.ws.final.name]
    assert _status(fake.ws.final)["generation"] == 2
    assert check_result(fake.case, fake.ws.final) is None


def test_an_engine_killed_mid_run_is_resumed_by_the_next_plain_call(fake):
    lift_restart = _lift_restart_step(fake)
    fake.mode("die", at=lift_restart + 1)
    with pytest.raises(EngineError, match="killed by SIGKILL") as err:
        fake.run()
    _one_line(err.value)
    assert not fake.ws.final.exists()
    assert _status(fake.ws.staging)["state"] == "failed"
    fake.mode("ok")
    resumed = fake.run()
    assert resumed["resumed_from"] == {"stage": "lift", "step": lift_restart}
    assert fake.calls()[-1][1] == f"log.resume-{lift_restart}.lammps"
    assert not fake.ws.staging.exists()
    assert not list(fake.ws.final.glob("restart-*"))


def test_an_interrupted_first_run_is_resumed_from_its_staging_area(fake, monkeypatch):
    with monkeypatch.context() as m, pytest.raises(KeyboardInterrupt):
        _interrupt_in_the_lift(m)
        fake.run()
    staged = _status(fake.ws.staging)
    assert staged["state"] == "interrupted" and "resumes" in staged["error"]
    assert not fake.ws.final.exists()
    assert fake.run()["resumed_from"]["stage"] == "lift"


def test_a_cut_off_frame_is_dropped_when_resuming(fake):
    """A killed engine may leave its last frame half written: the frames before it stay, and
    the resumed engine appends the rest."""
    lift_restart = _lift_restart_step(fake)
    fake.mode("die", at=lift_restart + 1)
    with pytest.raises(EngineError):
        fake.run()
    frames = fake.ws.staging / "frames.dump"
    frames.write_bytes(frames.read_bytes() + b"ITEM: TIMESTEP\n99999\nITEM: NUMB")
    fake.mode("ok")
    assert fake.run()["resumed_from"]["step"] == lift_restart


# --- 2. a cached result is served only when its files pass their check ---

def _edit_metrics(change):
    def edit(d: Path) -> None:
        m = json.loads((d / "metrics.json").read_text())
        change(m)
        (d / "metrics.json").write_text(json.dumps(m))
    return edit


def _replace_in(name, old, new):
    def edit(d: Path) -> None:
        text = (d / name).read_text()
        assert old in text
        (d / name).write_text(text.replace(old, new, 1))
    return edit


DAMAGES = {
    "metrics not JSON": (lambda d: (d / "metrics.json").write_text('{"slump": 0.1,'),
                         "metrics.json is not valid JSON"),
    "metrics nonsense": (lambda d: (d / "metrics.json").write_text(
        '{"slump": "very high", "slump_flow": [1, 2], "t500": {}}'), "is not a number"),
    "metrics a list": (lambda d: (d / "metrics.json").write_text("[1, 2]"), "not an object"),
    "metric missing": (_edit_metrics(lambda m: m.pop("slump_flow")), "lacks slump_flow"),
    "metric NaN": (_edit_metrics(lambda m: m.update(slump_flow=float("nan"))),
                   "not valid JSON"),
    "metric overflowing": (_replace_in("metrics.json", '"slump": ', '"slump": 1e999, "x": '),
                           "slump is not a finite number"),
    "fact infinite": (_replace_in("metrics.json", '"dt": ', '"dt": -1e400, "was": '),
                      "dt is not a finite number"),
    "curve missing": (lambda d: (d / "curve.csv").unlink(), "curve.csv is missing"),
    "curve garbage": (lambda d: (d / "curve.csv").write_bytes(b"\x00\xff\xfe garbage\n"),
                      "curve.csv"),
    "curve empty": (lambda d: (d / "curve.csv").write_text(""), "curve.csv cannot be read"),
    "status failed": (lambda d: (d / "status.json").write_text('{"state": "failed"}'),
                      "status.json says 'failed'"),
    "status missing": (lambda d: (d / "status.json").unlink(), "status.json is missing"),
    "state edited": (_replace_in("state.json", '"seed": 1', '"seed": 7'),
                     "state.json does not hash"),
    "state not JSON": (lambda d: (d / "state.json").write_text("{"),
                       "state.json is not valid"),
}


@pytest.mark.parametrize("damage", DAMAGES, ids=list(DAMAGES))
def test_a_damaged_cached_result_is_run_again_with_a_notice(fake, capsys, damage):
    edit, reason = DAMAGES[damage]
    fake.run()
    edit(fake.ws.final)
    capsys.readouterr()
    again = fake.run()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and reason in err[0] and str(fake.ws.final) in err[0], err
    assert "running the case again" in err[0]
    assert "cached" not in again and len(fake.calls()) == 2
    assert check_result(fake.case, fake.ws.final) is None
    assert fake.run()["cached"] is True


def test_a_cached_result_whose_dump_is_damaged_is_run_again(fake, capsys):
    fake.run()
    (fake.ws.final / "snapshot.png").unlink()
    frames = fake.ws.final / "frames.dump"
    frames.write_bytes(frames.read_bytes()[:-200])
    capsys.readouterr()
    again = fake.run()
    err = capsys.readouterr().err
    assert "frames.dump" in err and "running the case again" in err
    assert "cached" not in again and (fake.ws.final / "snapshot.png").is_file()


def test_non_finite_results_are_stored_as_none():
    assert workspace.finite({"a": float("nan"), "b": [1.0, float("inf")], "c": "x"}) == \
        {"a": None, "b": [1.0, None], "c": "x"}


# --- 3. a damaged dump never gives "done" ---

@pytest.mark.parametrize("mode, file, where", [
    ("truncate", "frames.dump", "frame"),
    ("gap", "frames.dump", "no frame between step"),
    ("lie", "final.dump", "missing"),
])
def test_a_damaged_dump_fails_the_run_as_incomplete(fake, mode, file, where):
    fake.mode(mode)
    with pytest.raises(DumpError) as err:
        fake.run()
    message = _one_line(err.value)
    assert f"{fake.ws.staging / file}" in message and where in message, message
    assert _status(fake.ws.staging) == {"state": "incomplete", "error": message}
    assert not fake.ws.final.exists()
    fake.mode("ok")
    fake.run()
    assert _status(fake.ws.final)["state"] == "done"


def test_a_damaged_dump_in_a_forced_run_keeps_the_finished_result(fake):
    fake.run()
    before = _files(fake.ws.final)
    fake.mode("truncate")
    with pytest.raises(DumpError):
        fake.run(force=True)
    assert _files(fake.ws.final) == before and _status(fake.ws.final)["state"] == "done"
    assert _status(fake.ws.staging)["state"] == "incomplete"


# --- 4. a silent engine is stopped ---

def test_a_silent_engine_is_stopped_and_the_next_call_resumes(fake, monkeypatch):
    monkeypatch.setenv(execute.STALL_ENV, "1.5")
    lift_restart = _lift_restart_step(fake)
    fake.mode("hang", at=lift_restart + 1)
    t0 = time.perf_counter()
    with pytest.raises(EngineError, match="stalled") as err:
        fake.run()
    assert time.perf_counter() - t0 < 60
    message = _one_line(err.value)
    assert execute.STALL_ENV in message and "resume" in message
    (pid, _), = fake.calls()
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert _status(fake.ws.staging) == {"state": "failed", "error": message}
    assert list(fake.ws.staging.glob("restart-lift.*.restart"))
    monkeypatch.delenv(execute.STALL_ENV)
    fake.mode("ok")
    assert fake.run()["resumed_from"] == {"stage": "lift", "step": lift_restart}


def _script(tmp_path: Path, body: str) -> EngineProfile:
    exe = tmp_path / "engine.sh"
    exe.write_text("#!/bin/sh\n" + body)
    exe.chmod(0o755)
    return replace(_case().profile, executable=str(exe))


def test_the_watchdog_stops_an_engine_that_prints_nothing(tmp_path):
    profile = _script(tmp_path, "echo starting\nexec sleep 600\n")
    (tmp_path / "in.deck").write_text("")
    t0 = time.perf_counter()
    with pytest.raises(EngineError, match="stalled: no output for 0.5 s"):
        execute.run_engine(profile, tmp_path / "in.deck", stall_timeout=0.5)
    assert time.perf_counter() - t0 < 15
    assert (tmp_path / "log.screen").read_text() == "starting\n"


def test_the_watchdog_lets_an_engine_that_keeps_printing_run(tmp_path):
    profile = _script(tmp_path, "for i in 1 2 3 4 5 6; do echo $i; sleep 0.3; done\n")
    (tmp_path / "in.deck").write_text("")
    text, seconds = execute.run_engine(profile, tmp_path / "in.deck", stall_timeout=1.2)
    assert text.split() == list("123456") and seconds > 1.2


def test_the_wall_time_cap_holds_for_a_silent_engine_too(tmp_path):
    profile = _script(tmp_path, "exec sleep 600\n")
    (tmp_path / "in.deck").write_text("")
    with pytest.raises(EngineError, match="wall-time cap"):
        execute.run_engine(profile, tmp_path / "in.deck", timeout=0.5)


def test_a_stopped_engine_is_killed_too(tmp_path):
    profile = _script(tmp_path, "echo $$ > pid\nkill -STOP $$\n")
    (tmp_path / "in.deck").write_text("")
    with pytest.raises(EngineError, match="stalled"):
        execute.run_engine(profile, tmp_path / "in.deck", stall_timeout=0.5)
    with pytest.raises(ProcessLookupError):
        os.kill(int((tmp_path / "pid").read_text()), 0)


def test_the_stall_timeout_is_derived_with_a_floor_and_an_override(monkeypatch):
    monkeypatch.delenv(execute.STALL_ENV, raising=False)
    assert execute.stall_timeout() == execute.STALL_FLOOR
    assert execute.stall_timeout(1.0) == execute.STALL_FLOOR
    assert execute.stall_timeout(100.0) == 100.0 * execute.STALL_FACTOR
    monkeypatch.setenv(execute.STALL_ENV, "2.5")
    assert execute.stall_timeout(100.0) == 2.5
    for bad in ("abc", "0", "-3", "inf", "nan"):
        monkeypatch.setenv(execute.STALL_ENV, bad)
        with pytest.raises(InputError, match=execute.STALL_ENV):
            execute.stall_timeout()


def test_the_pipeline_passes_a_stall_timeout_from_the_expected_cost(fake, monkeypatch):
    seen = []
    real = run_module.run_engine

    def spy(profile, deck_path, **kw):
        seen.append(kw.get("stall_timeout"))
        return real(profile, deck_path, **kw)
    monkeypatch.setattr(run_module, "run_engine", spy)
    monkeypatch.delenv(execute.STALL_ENV, raising=False)
    fake.run()
    # 422 grains, 1020 steps a thermo row: 0.43 s expected, 22 s derived; the floor holds.
    assert seen == [execute.STALL_FLOOR]


# --- 5. nothing is read while the engine runs ---

def test_no_file_is_read_while_the_engine_runs(fake, monkeypatch):
    inside, reads, calls = [False], [], [0]
    real_open, real_os_open = open, os.open
    root = str(fake.root)

    def record(path, writing: bool) -> None:
        if inside[0] and not writing and str(path).startswith(root):
            reads.append(str(path))

    def spy_open(file, mode="r", *a, **k):
        record(file, any(c in mode for c in "wax+"))
        return real_open(file, mode, *a, **k)

    def spy_os_open(path, flags, *a, **k):
        record(path, bool(flags & (os.O_WRONLY | os.O_RDWR)))
        return real_os_open(path, flags, *a, **k)

    def during(callback):
        def wrapped(*args):
            inside[0] = True
            calls[0] += 1
            try:
                return callback(*args)
            finally:
                inside[0] = False
        return wrapped

    real_run_engine = run_module.run_engine

    def spy_run_engine(profile, deck_path, **kw):
        kw = {k: during(v) if k in ("progress", "monitor") and v else v
              for k, v in kw.items()}
        return real_run_engine(profile, deck_path, **kw)

    with monkeypatch.context() as m:
        m.setattr(run_module, "run_engine", spy_run_engine)
        m.setattr("builtins.open", spy_open)
        m.setattr(io, "open", spy_open)
        m.setattr(os, "open", spy_os_open)
        fake.run()
    assert calls[0] > 50 and reads == []


# --- 6. an unwritable or full output directory ---

def _failing(monkeypatch, target, name, code, when=lambda path: True):
    real = getattr(target, name)

    def fail(self_or_path, *args, **kw):
        if when(Path(self_or_path)):
            raise OSError(code, os.strerror(code), str(self_or_path))
        return real(self_or_path, *args, **kw)
    monkeypatch.setattr(target, name, fail)


def test_a_read_only_out_gives_one_line_naming_it(fake, monkeypatch):
    _failing(monkeypatch, pathlib.Path, "mkdir", errno.EROFS,
             lambda p: str(p).startswith(str(fake.root)))
    with pytest.raises(WorkspaceError) as err:
        fake.run()
    message = _one_line(err.value)
    assert isinstance(err.value, DemOrchError)
    assert "Read-only file system" in message and "--out" in message
    assert str(fake.root.parent) in message


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_a_read_only_out_by_permissions(fake):
    fake.root.mkdir()
    fake.root.chmod(0o555)
    try:
        with pytest.raises(WorkspaceError, match="Permission denied"):
            fake.run()
    finally:
        fake.root.chmod(0o755)


def test_a_read_only_finished_result_is_still_served(fake, monkeypatch, capsys):
    fake.run()
    (fake.ws.final / "snapshot.png").unlink()
    before = _files(fake.ws.final)
    def read_only(frame, path, **kw):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
    monkeypatch.setattr(run_module, "snapshot_png", read_only)
    served = fake.run()
    assert served["cached"] is True and _files(fake.ws.final) == before
    assert "pictures not drawn" in capsys.readouterr().err


@pytest.mark.parametrize("where", ["metrics", "commit", "engine"])
def test_a_full_disk_gives_one_line_and_keeps_the_finished_result(fake, monkeypatch, where):
    first = fake.run()
    before = _files(fake.ws.final)
    with monkeypatch.context() as m:
        if where == "metrics":
            real = run_module.write_atomic

            def full(path, text, *a, **k):
                if path.name == "metrics.json":
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                return real(path, text, *a, **k)
            m.setattr(run_module, "write_atomic", full)
        elif where == "commit":
            real = workspace.write_atomic

            def full(path, text, *a, **k):
                if path.name == "status.json" and '"done"' in text:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                return real(path, text, *a, **k)
            m.setattr(workspace, "write_atomic", full)
        else:
            _failing(m, execute, "_save_screen", errno.ENOSPC)
        with pytest.raises(WorkspaceError) as err:
            fake.run(force=True)
    message = _one_line(err.value)
    assert "No space left on device" in message and str(fake.ws.staging) in message
    assert "free space" in message
    assert _files(fake.ws.final) == before
    assert fake.run()["slump_flow"] == first["slump_flow"]


# --- locking ---

def test_two_invocations_of_one_case_run_it_once(tmp_path, monkeypatch):
    stub = Stub(tmp_path / "observed.jsonl", delay=0.3)
    stub.install(monkeypatch)
    case = _stub_case(monkeypatch)
    out = []
    threads = [threading.Thread(target=lambda: out.append(run_case(case, tmp_path / "runs",
                                                                   progress=False)))
               for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted("cached" in m for m in out) == [False, True, True]
    assert len({m["lineage"] for m in out}) == 1 and len(stub.observed()) == 1
    assert [p.name for p in (tmp_path / "runs").iterdir()] == [case.directory(tmp_path /
                                                                              "runs").name]


def test_a_paired_scene_gets_its_pair_run_or_reused(tmp_path, monkeypatch):
    stub = Stub(tmp_path / "observed.jsonl")
    stub.install(monkeypatch)
    ring = replace(_stub_case(monkeypatch), scene=load_scene("jring_small"))
    slump = replace(ring, scene=ring.scene.paired())
    first = run_case(ring, tmp_path, progress=False)
    assert first["paired_run"] == str(slump.directory(tmp_path)) and len(stub.observed()) == 2
    assert check_result(slump, slump.directory(tmp_path)) is None
    assert check_result(ring, ring.directory(tmp_path)) is None
    assert run_case(ring, tmp_path, progress=False)["cached"] is True
    (ring.directory(tmp_path) / "metrics.json").write_text("{")
    again = run_case(ring, tmp_path, progress=False)
    assert "cached" not in again and len(stub.observed()) == 3


# --- the state machine, with a stub for the engine ---

PARTS = 6


def _stub_case(monkeypatch) -> Case:
    """A case whose state is computed once: the stub never renders a deck, and the state
    hashes every source file."""
    case = _case()
    state = case.state()
    monkeypatch.setattr(Case, "state", lambda self: state)
    return case


class Stub:
    """Stands in for ``_execute`` and ``write_pictures``: the run writes ``PARTS`` parts (its
    dumps) one by one, a restart file every second part, then its final state; every file
    holds the run's lineage, which a resumed run keeps. ``fail_at`` raises the engine's
    error before that part."""

    def __init__(self, observed: Path, delay: float = 0.0):
        self.path, self.delay, self.fail_at = observed, delay, None

    def install(self, monkeypatch) -> None:
        monkeypatch.setattr(run_module, "_execute", self.execute)
        monkeypatch.setattr(run_module, "write_pictures", self.pictures)
        monkeypatch.setattr(run_module, "calibrate_case",
                            lambda case, model=None: CALIBRATION)

    def observed(self) -> list[dict]:
        if not self.path.exists():
            return []
        return [json.loads(line) for line in self.path.read_text().splitlines()]

    def execute(self, case, directory, resume=True, progress=True, run_dir=None,
                planned=None):
        restarts = sorted(directory.glob("restart-lift.*.restart"),
                          key=lambda p: int(p.name.split(".")[1]))
        whole = [p for p in restarts if p.read_text() == "whole"]
        with open(self.path, "a") as fh:
            seen = {"resume": resume, "restarts": [p.name for p in whole]}
            fh.write(json.dumps(seen) + "\n")
        time.sleep(self.delay)
        lineage_file = directory / "lineage"
        if resume and whole and lineage_file.exists():
            lineage, start = lineage_file.read_text(), int(whole[-1].name.split(".")[1])
        else:
            for p in [*directory.glob("part-*"), *restarts]:
                p.unlink()
            lineage, start = uuid.uuid4().hex, 0
            lineage_file.write_text(lineage)
        (directory / "final.dump").unlink(missing_ok=True)
        (directory / "calibration.json").write_text(json.dumps(CALIBRATION))
        for k in range(start + 1, PARTS + 1):
            if self.fail_at == k:
                raise EngineError(f"lammps failed: ERROR: fake failure at part {k}")
            (directory / f"part-{k}").write_text(lineage)
            if k % 2 == 0:
                (directory / f"restart-lift.{k}.restart").write_text("whole")
                for old in sorted(directory.glob("restart-lift.*.restart"),
                                  key=lambda p: int(p.name.split(".")[1]))[:-2]:
                    old.unlink()
        (directory / "final.dump").write_text(lineage)
        for p in directory.glob("restart-*"):
            p.unlink()
        pd.DataFrame({"t": [0.0, 1.0], "slump_flow": [0.2, 0.3]}).to_csv(
            directory / "curve.csv", index=False)
        return {spec.name: 0.1 for spec in case.scene.metrics} | {
            "slump_flow": 0.3, "t500": None, "lineage": lineage,
            "run_dir": str(run_dir or directory)}

    @staticmethod
    def pictures(case, directory, vtk=False, only_missing=False, planned=None):
        if not (only_missing and (directory / "snapshot.png").exists()):
            (directory / "snapshot.png").write_text((directory / "final.dump").read_text())


def _lineage(directory: Path) -> str | None:
    """The lineage of a whole, unmixed result in ``directory``, None when there is none;
    a result that is there but mixed or partial fails the test."""
    if not (directory / "metrics.json").exists():
        return None
    lineage = json.loads((directory / "metrics.json").read_text())["lineage"]
    for name in [f"part-{k}" for k in range(1, PARTS + 1)] + ["final.dump", "snapshot.png",
                                                             "lineage"]:
        assert (directory / name).read_text() == lineage, f"{directory}: {name} is mixed"
    assert not list(directory.glob("restart-*"))
    return lineage


MUTATORS = [(os, "rename"), (os, "replace"), (os, "unlink"), (os, "rmdir"), (os, "mkdir")]


@contextmanager
def _fault_at(k: int, action):
    """Calls ``action`` at the ``k``-th change to the file system (a rename, a removal, a
    directory made, a file opened for writing), before it happens."""
    count = [0]
    saved = [(obj, name, getattr(obj, name)) for obj, name in MUTATORS]
    saved += [(io, "open", io.open), (sys.modules["builtins"], "open", open),
              (workspace, "_exchange", workspace._exchange)]

    def hit():
        count[0] += 1
        if count[0] == k:
            action()

    def wrap(real, writes_only=False):
        def wrapped(*args, **kw):
            mode = args[1] if len(args) > 1 else kw.get("mode", "r")
            if not writes_only or (isinstance(mode, str) and any(c in mode for c in "wax+")):
                hit()
            return real(*args, **kw)
        return wrapped

    try:
        for obj, name, real in saved:
            setattr(obj, name, wrap(real, writes_only=name == "open"))
        yield count
    finally:
        for obj, name, real in saved:
            setattr(obj, name, real)


def _interrupt():
    raise KeyboardInterrupt


def _killed(k: int, case: Case, root: Path, force: bool) -> None:
    """Run the case in a child process that dies as by SIGKILL at the ``k``-th change to the
    file system: no handler, no cleanup."""
    pid = os.fork()
    if pid == 0:
        code = 0
        try:
            with _fault_at(k, lambda: os._exit(137)):
                run_case(case, root, force=force, progress=False)
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    os.waitpid(pid, 0)


OPS = st.tuples(st.booleans(), st.sampled_from(["finish", "interrupt", "fail", "kill"]),
                st.integers(1, 45))


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(ops=st.lists(OPS, min_size=1, max_size=8), exchange=st.booleans())
def test_any_sequence_leaves_the_last_result_intact_or_a_resumable_staging_area(
        tmp_path_factory, ops, exchange):
    tmp = tmp_path_factory.mktemp("machine")
    root = tmp / "runs"
    with pytest.MonkeyPatch.context() as mp:
        case = _stub_case(mp)
        stub = Stub(tmp / "observed.jsonl")
        stub.install(mp)
        if not exchange:
            mp.setattr(workspace, "_exchange", lambda a, b: False)
        ws = Workspace(case.directory(root))
        committed, history = None, set()
        for force, outcome, k in ops:
            # What a plain call with nothing to serve must resume from: the whole restart
            # files of a staging area that is this case's (its state.json says so).
            resumable = ([p.name for p in ws.staging.glob("restart-lift.*.restart")
                          if p.read_text() == "whole"]
                         if (ws.staging / "state.json").exists() else [])
            n_observed = len(stub.observed())
            result = None
            if outcome == "kill":
                _killed(k, case, root, force)
            elif outcome == "interrupt":
                try:
                    with _fault_at(k, _interrupt):
                        result = run_case(case, root, force=force, progress=False)
                except KeyboardInterrupt:
                    pass
            else:
                stub.fail_at = k % (PARTS + 2) if outcome == "fail" else None
                try:
                    result = run_case(case, root, force=force, progress=False)
                except EngineError:
                    assert outcome == "fail"
                stub.fail_at = None
            ran = stub.observed()[n_observed:]

            # A run that had nothing to serve resumes from what the staging area kept.
            if ran and outcome != "kill" and not force and committed is None and resumable:
                assert ran[0] == {"resume": True, "restarts": sorted(
                    resumable, key=lambda n: int(n.split(".")[1]))}
            # A finished result is served, not run again, unless forced.
            if committed is not None and not force and outcome != "kill":
                assert not ran
                if result is not None:
                    assert result["cached"] is True

            # The finished result: whole, unmixed, servable; the last one committed or, when
            # the process was stopped, possibly the new one; never an older one.
            final = _lineage(ws.final)
            aside = _lineage(ws.old) if ws.old.exists() else None
            if final is not None:
                assert check_result(case, ws.final) is None
            now = final if final is not None else aside
            if result is not None:
                assert now == result["lineage"]
            if now != committed:
                assert now not in history, "an older result came back"
            left = ("no result" if now is None else "same result" if now == committed
                    else "new result")
            event(f"{outcome}{' --force' if force else ''}: {left}")
            if ws.old.exists():
                event("stopped inside a commit without an atomic swap: old result aside")
            if ran and ran[0]["resume"] and ran[0]["restarts"]:
                event("resumed from the staging area's restart files")
            if committed is not None:
                assert now is not None, "the finished result was lost"
            if now is not None:
                history.add(now)
                committed = now
            left = {p.name for p in root.iterdir()} if root.exists() else set()
            assert left <= {ws.final.name, ws.staging.name, ws.old.name}

        # Whatever the sequence left, the next plain call serves the last result or runs.
        n_observed = len(stub.observed())
        served = run_case(case, root, progress=False)
        if committed is not None:
            assert served["cached"] is True and len(stub.observed()) == n_observed
            assert served["lineage"] == committed or served["lineage"] not in history
        assert _lineage(ws.final) == served["lineage"] and not ws.old.exists()


@pytest.mark.parametrize("exchange", [True, False], ids=["swap", "two renames"])
def test_a_force_killed_at_any_change_to_the_disk_keeps_one_whole_result(
        tmp_path, monkeypatch, exchange):
    """Every point of a forced run, commit included: killed there, the directory holds the
    old result or the new one, whole, and the next plain call serves it."""
    case = _stub_case(monkeypatch)
    stub = Stub(tmp_path / "observed.jsonl")
    stub.install(monkeypatch)
    if not exchange:
        monkeypatch.setattr(workspace, "_exchange", lambda a, b: False)
    root = tmp_path / "runs"
    ws = Workspace(case.directory(root))
    old = run_case(case, root, progress=False)["lineage"]
    outcomes = []
    for k in range(1, 200):
        with _fault_at(10**9, lambda: None) as count:
            run_case(case, root, force=True, progress=False)
        total = count[0]
        if k > total:
            break
        old = _lineage(ws.final)
        _killed(k, case, root, force=True)
        now = _lineage(ws.final) or _lineage(ws.old)
        assert now is not None
        served = run_case(case, root, progress=False)
        assert served["cached"] is True and served["lineage"] == _lineage(ws.final)
        assert not ws.old.exists()
        outcomes.append("old" if served["lineage"] == old else "new")
    assert total > 10 and "old" in outcomes and "new" in outcomes
