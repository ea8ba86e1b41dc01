"""Running an engine on a written deck: subprocess, progress, the engine's own errors."""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

from .engines import template
from .engines.deck import Deck
from .engines.profiles import EngineProfile
from .errors import EngineError, EngineNotFound


_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child, before exec: have the kernel kill the engine if dem-run dies (even by
    SIGKILL), so no orphaned engine keeps writing into a run directory that a later
    invocation resumes."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def _exit_reason(code: int) -> str:
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"killed by {name}"
    return f"exit code {code}"


def mpi_launcher(profile: EngineProfile, processes: int) -> list[str]:
    """The command prefix that starts ``processes`` ranks of the profile's build: the
    launcher installed beside the executable (PyPI's MPICH in its environment, Debian's
    Open MPI in /usr/bin), else the first on PATH."""
    beside = Path(profile.executable).resolve().parent / "mpiexec"
    launcher = str(beside) if os.access(beside, os.X_OK) else shutil.which("mpiexec")
    if not launcher:
        raise EngineNotFound(f"--np {processes}: no MPI launcher (mpiexec) found for "
                             f"{profile.executable}; install openmpi-bin or use --np 1")
    version = subprocess.run([launcher, "--version"], capture_output=True, text=True,
                             stdin=subprocess.DEVNULL).stdout
    # Open MPI refuses to start as root unless told; MPICH has no such flag.
    open_mpi = any(w in version for w in ("Open MPI", "OpenRTE", "open-mpi.org"))
    extra = ["--allow-run-as-root"] if open_mpi and os.geteuid() == 0 else []
    return [launcher, *extra, "-n", str(processes)]


def run_engine(profile: EngineProfile, deck_path: Path, *, total_time: float | None = None,
               progress: Callable[[float], None] | None = None,
               monitor: Callable[[str], None] | None = None,
               timeout: float | None = None, log: str | None = None,
               processes: int = 1) -> tuple[str, float]:
    """Run the engine on ``deck_path`` in its directory; returns (screen output, wall s).

    The command line, the log (``log``, by default the engine's own name) and how thermo rows
    and errors read are the engine template's (``engines.template(profile.engine)``).

    ``progress`` receives the simulated time of each thermo row, ``monitor`` every line (an
    exception it raises stops the engine and propagates); ``timeout`` caps the wall
    time (s). A non-zero exit or an ERROR line raises EngineError quoting the engine's
    message and the log's path, with the screen output in its ``output`` attribute. On any
    interruption (Ctrl-C included) the engine is stopped before the exception propagates.
    ``processes`` > 1 runs the engine under the MPI launcher of its build.
    """
    cwd = deck_path.parent
    tpl = template(profile.engine)
    log = log or tpl.LOG
    cmd = tpl.command(profile, deck_path.name, log)
    if processes > 1:
        cmd = mpi_launcher(profile, processes) + cmd
    t0 = time.perf_counter()
    lines: list[str] = []
    try:
        # errors="replace": LIGGGHTS 3.8.0 may print stray bytes from a freed buffer after
        # its ERROR line; they must not hide the message.
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, text=True, errors="replace",
                                bufsize=1, preexec_fn=_die_with_parent)
    except OSError as exc:
        raise EngineNotFound(f"cannot start {profile.executable}: {exc.strerror}; "
                             "reinstall the engine or pick another with --engine") from None
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if monitor is not None:
                monitor(line)
            if progress is not None:
                t = tpl.progress_time(line)
                if t is not None:
                    progress(t)
            if timeout and time.perf_counter() - t0 > timeout:
                proc.kill()
                raise EngineError(f"{profile.engine} exceeded its wall-time cap of "
                                  f"{timeout:.0f} s; raise the cap or lower the fidelity; "
                                  f"log: {cwd / log}")
        proc.wait()
    except BaseException:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        raise
    text = "".join(lines)
    (cwd / (Path(log).stem + ".screen")).write_text(text)
    err = tpl.engine_error(text)
    if err or proc.returncode != 0:
        exc = EngineError(f"{profile.engine} failed: {err or _exit_reason(proc.returncode)}"
                          f"; log: {cwd / log}")
        exc.output = text
        raise exc
    return text, time.perf_counter() - t0


def run_scratch(profile: EngineProfile, deck: Deck) -> str:
    """Run a small deck in a throw-away directory and return its screen output."""
    with tempfile.TemporaryDirectory(prefix="dem_orch-") as tmp:
        path = deck.write(Path(tmp))
        text, _ = run_engine(profile, path, timeout=600)
        return text
