"""Killed and interrupted runs: nothing finished is lost, and the next invocation resumes."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dem_orch.run import run_case

pytestmark = pytest.mark.engine

CLI = [sys.executable, "-m", "dem_orch.cli", "slump", "--mix", "B1", "--scene", "slump_small",
       "--fidelity", "test"]


def _as_from_a_terminal():
    # A shell's background job inherits SIGINT ignored; a terminal's foreground job does not.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(out, profile=None):
    # Own session: the signal goes to dem-run, as from a terminal, not to pytest.
    engine = ["--engine-path", profile.executable] if profile else []
    return subprocess.Popen(CLI + engine + ["--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_as_from_a_terminal)


def _wait_for_lift_restart(out, proc, min_restarts=2, timeout=300):
    """Block until the run has written lift-stage restarts (it is midway through the flow)."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        found = list(out.glob("*/restart-lift.*.restart"))
        steps = {int(p.name.split(".")[1]) for p in found}
        if len(steps) >= min_restarts:
            time.sleep(0.2)     # let the newest file finish being written
            return next(out.iterdir())
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("no lift restart written")


def test_sigkill_midway_then_resume(make_case, lammps_profile, finished_b1, tmp_path,
                                    check_resumed_past):
    case = make_case(lammps_profile)
    whole = finished_b1(lammps_profile)

    proc = _start(tmp_path / "killed", lammps_profile)
    directory = _wait_for_lift_restart(tmp_path / "killed", proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (directory / "metrics.json").exists()
    assert json.loads((directory / "status.json").read_text())["state"] == "running"

    resumed = run_case(case, tmp_path / "killed", progress=False)
    assert resumed["resumed_from"]["stage"] == "lift"
    # Not bit-identical: the first step after read_restart differs (kinetic energy by ~0.1 %),
    # and the chaotic flow amplifies it. So the resumed metrics must lie within the
    # seed-to-seed scatter: seeds 1–6 on this scene gave slump 108–117 mm (sd 2.9 %) and
    # slump flow 225–252 mm (sd 4.0 %); 10 % is 2.5 sd (docs/reliability.md).
    for key in ("slump", "slump_flow"):
        assert resumed[key] == pytest.approx(whole[key], rel=0.10), key
    assert resumed["particles"] == whole["particles"]
    check_resumed_past(resumed, whole, "lammps")
    final = Path(resumed["run_dir"])
    assert not list(final.glob("restart-*"))


def test_ctrl_c_stops_the_engine_and_keeps_the_restarts(make_case, lammps_profile, tmp_path):
    proc = _start(tmp_path, lammps_profile)
    directory = _wait_for_lift_restart(tmp_path, proc, min_restarts=1)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "interrupted" in err and "Traceback" not in err
    status = json.loads((directory / "status.json").read_text())
    assert status["state"] == "interrupted"
    assert list(directory.glob("restart-lift.*.restart"))
    # No engine left running in the directory.
    assert subprocess.run(["pgrep", "-f", f"lmp.*{directory.name}"]).returncode != 0
    resumed = run_case(make_case(lammps_profile), tmp_path, progress=False)
    assert resumed["resumed_from"]["stage"] == "lift"


def test_two_invocations_of_one_case_share_one_run(tmp_path):
    procs = [_start(tmp_path) for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [e for _, e in outs]
    tables = [o for o, _ in outs]
    assert sum("(cached)" in t for t in tables) == 1
    # Same numbers in both tables (all rows but the wall time).
    strip = [[line for line in t.splitlines() if not line.startswith("wall time")]
             for t in tables]
    assert strip[0] == strip[1]
    (directory,) = tmp_path.iterdir()
    assert len(list(directory.glob("log*.lammps"))) == 1
