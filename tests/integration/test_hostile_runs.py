"""Faults a real engine can be made to produce on demand: Ctrl-C during a forced run, an engine
stopped dead (SIGSTOP), a disk that fills up and a read-only output directory (private tmpfs
mounts, where this machine allows them)."""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.engine

CLI = [sys.executable, "-m", "dem_orch.cli", "slump", "--mix", "B1", "--scene", "slump_small",
       "--fidelity", "test"]


def _error(stderr: str) -> str:
    """The one error line of a failed call. Notices may come before it (a calibration that
    misses its target by less than half a JKR step says so), each one line of its own; no
    traceback, no second error."""
    lines = stderr.strip().splitlines()
    errors = [x for x in lines if x.startswith("dem-run: error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0], stderr
    assert all(x.startswith("dem-run: ") for x in lines), stderr
    return errors[0]


def _as_from_a_terminal():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(out, *extra, env=None):
    return subprocess.Popen(CLI + ["--out", str(out), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_as_from_a_terminal, env=env)


def _wait_for_lift_restart(out, proc, timeout=300):
    t0 = time.time()
    while time.time() - t0 < timeout:
        found = list(out.glob("*/restart-lift.*.restart"))
        if found:
            time.sleep(0.2)
            return found[0].parent
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("no lift restart written")


def _digest(directory):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(directory.iterdir()) if p.is_file() and p.name != ".lock"}


def test_ctrl_c_during_force_keeps_the_finished_result(tmp_path, first_lammps, finished_b1):
    # The CLI's own case, finished once for the session: a first invocation's result.
    finished = Path(finished_b1(first_lammps)["run_dir"])
    shutil.copytree(finished, tmp_path / finished.name)
    (final,) = tmp_path.iterdir()
    before = _digest(final)
    proc = _start(tmp_path, "--force")
    staging = _wait_for_lift_restart(tmp_path, proc)
    assert staging.name == f".{final.name}.staging"
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err
    assert _digest(final) == before
    assert json.loads((staging / "status.json").read_text())["state"] == "interrupted"
    again = subprocess.run(CLI + ["--out", str(tmp_path)], capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0 and "(cached)" in again.stdout, again.stderr
    assert _digest(final) == before


def test_a_stopped_engine_is_stopped_by_the_watchdog_and_resumed(tmp_path):
    env = dict(os.environ, DEM_ORCH_STALL_TIMEOUT="5")
    proc = _start(tmp_path, env=env)
    staging = _wait_for_lift_restart(tmp_path, proc)
    engine = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                            text=True).stdout.split()
    os.kill(int(engine[0]), signal.SIGSTOP)
    t0 = time.time()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 4 and time.time() - t0 < 60
    line = _error(err)
    assert "stalled: no output for 5 s" in line and "DEM_ORCH_STALL_TIMEOUT" in line
    with pytest.raises(ProcessLookupError):
        os.kill(int(engine[0]), 0)
    assert json.loads((staging / "status.json").read_text())["state"] == "failed"
    assert list(staging.glob("restart-lift.*.restart"))
    again = subprocess.run(CLI + ["--out", str(tmp_path)], capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    (directory,) = tmp_path.iterdir()
    assert json.loads((directory / "metrics.json").read_text())["resumed_from"]["stage"] == \
        "lift"


def _private_mount() -> bool:
    """Whether this process may mount a tmpfs in a mount namespace of its own."""
    if os.geteuid() != 0 or not shutil.which("unshare"):
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs -o size=1m tmpfs "
                            "/mnt && umount /mnt"], capture_output=True)
    return probe.returncode == 0


needs_mount = pytest.mark.skipif(not _private_mount(),
                                 reason="needs root and mount namespaces (unshare -m)")


def _in_tmpfs(mount, options: str, *shell: str) -> subprocess.CompletedProcess:
    """Run dem-run with --out on a tmpfs mounted with ``options`` in a private namespace; the
    mount vanishes with the process."""
    script = " && ".join([f"mount -t tmpfs -o {options} tmpfs {mount}", *shell])
    return subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True,
                          text=True, timeout=600)


@needs_mount
def test_a_full_disk_gives_one_line(tmp_path):
    mount = tmp_path / "small"
    mount.mkdir()
    cli = " ".join(CLI + ["--out", str(mount)])
    done = _in_tmpfs(mount, "size=320k", f"{cli}; echo exit $?")
    assert done.stdout.strip().splitlines()[-1] == "exit 2", done.stderr
    line = _error(done.stderr)
    assert line.startswith("dem-run: error: cannot write to ") and "No space left" in line
    assert "Traceback" not in done.stderr


@needs_mount
def test_a_full_disk_during_force_keeps_the_finished_result(tmp_path, first_lammps,
                                                           finished_b1):
    mount = tmp_path / "small"
    mount.mkdir()
    cli = " ".join(CLI + ["--out", str(mount)])
    sums = f"(cd {mount}/slump_small-* && sha256sum $(ls))"
    # A finished run (the CLI's own case, finished once for the session, copied in), then
    # the disk filled up to 300 kB short of full: the forced run fills the rest.
    finished = finished_b1(first_lammps)["run_dir"]
    fill = (f"dd if=/dev/zero of={mount}/filler bs=1024 count=$(( $(df --output=avail -k "
            f"{mount} | tail -1) - 300 )) status=none")
    done = _in_tmpfs(mount, "size=3m", f"cp -a {finished} {mount}/", fill,
                     f"{sums} > {tmp_path}/before",
                     f"{{ {cli} --force 2> {tmp_path}/force.err; echo $? > {tmp_path}/rc; }}",
                     f"{sums} > {tmp_path}/after", f"{cli} > {tmp_path}/plain")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "rc").read_text().strip() == "2"
    line = _error((tmp_path / "force.err").read_text())
    assert "No space left on device" in line and "free space" in line
    assert "metrics.json" in (tmp_path / "before").read_text()
    assert (tmp_path / "before").read_text() == (tmp_path / "after").read_text()
    assert "(cached)" in (tmp_path / "plain").read_text()


@needs_mount
def test_a_read_only_out_gives_one_line(tmp_path):
    mount = tmp_path / "ro"
    mount.mkdir()
    cli = " ".join(CLI + ["--out", str(mount / "runs")])
    done = _in_tmpfs(mount, "ro,size=1m", f"{cli}; echo exit $?")
    assert done.stdout.strip().splitlines()[-1] == "exit 2", done.stderr
    line = _error(done.stderr)
    assert line == (f"dem-run: error: cannot write to {mount}: Read-only file system; make it "
                    "writable or pick another --out")
