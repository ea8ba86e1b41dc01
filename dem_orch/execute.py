"""Running an engine on a written deck: subprocess, progress, the engine's own errors, and
a watchdog for an engine that falls silent."""

from __future__ import annotations

import ctypes
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

from .engines import template
from .engines.deck import Deck
from .engines.profiles import EngineProfile, engine_environment
from .errors import EngineError, EngineNotFound, InputError


_PR_SET_PDEATHSIG = 1

#: engine wall time per particle-step (s) the watchdog expects: the slowest build measured on
#: the 2-core development machine (docs/benchmarks.md: 0.43 to 0.62 µs), rounded up
COST_PER_PARTICLE_STEP = 1e-6
#: how many times the expected wall time between two output lines an engine may stay silent
#: before it counts as stalled: a busy shared core, a slow disk and a restart or dump write
#: all fit in it
STALL_FACTOR = 50
#: the shortest stall timeout (s): setting up (reading the packing, building neighbour lists,
#: meshing walls) prints nothing for a while on any scene
STALL_FLOOR = 300.0
#: seconds of silence after which the engine is stopped, instead of the derived timeout
STALL_ENV = "DEM_ORCH_STALL_TIMEOUT"
#: seconds a stopped engine gets to exit after SIGTERM before SIGKILL
STOP_GRACE = 10.0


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


def stall_timeout(expected_interval: float = 0.0) -> float:
    """Seconds of silence (no output line) after which an engine counts as stalled:
    ``STALL_FACTOR`` times the expected wall time between two of its output lines
    (``expected_interval``, s), at least ``STALL_FLOOR``; ``$DEM_ORCH_STALL_TIMEOUT`` (s)
    overrides both."""
    env = os.environ.get(STALL_ENV)
    if env is not None and env.strip():
        try:
            value = float(env)
        except ValueError:
            value = float("nan")
        if not value > 0 or value == float("inf"):
            raise InputError(f"{STALL_ENV}={env!r} is not a number of seconds > 0; unset it "
                             f"for the derived timeout (at least {STALL_FLOOR:.0f} s)")
        return value
    return max(STALL_FLOOR, STALL_FACTOR * expected_interval)


def _stop(proc: subprocess.Popen) -> None:
    """Stop the engine: SIGTERM (and SIGCONT, which a stopped process needs to act on it),
    then SIGKILL after ``STOP_GRACE`` s."""
    if proc.poll() is not None:
        return
    try:
        proc.terminate()
        os.kill(proc.pid, signal.SIGCONT)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=STOP_GRACE)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _read_lines(stream, lines: queue.Queue) -> None:
    """In a thread: the engine's output, line by line, then None at its end. The pipe is
    read here so that the main thread can wait with a deadline."""
    try:
        for line in stream:
            lines.put(line)
    except (OSError, ValueError):
        pass
    finally:
        lines.put(None)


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
               processes: int = 1, stall_timeout: float | None = None) -> tuple[str, float]:
    """Run the engine on ``deck_path`` in its directory; returns (screen output, wall s).

    The command line, the log (``log``, by default the engine's own name) and how thermo rows
    and errors read are the engine template's (``engines.template(profile.engine)``).

    ``progress`` receives the simulated time of each thermo row, ``monitor`` every line (an
    exception it raises stops the engine and propagates); ``timeout`` caps the wall
    time (s). ``stall_timeout`` (s) is the watchdog: an engine that prints no line for that
    long is stopped and EngineError names the stall (its restart files stay for a resume).
    A non-zero exit or an ERROR line raises EngineError quoting the engine's message and
    the log's path, with the screen output in its ``output`` attribute (empty for the
    watchdog and the cap). On any interruption (Ctrl-C included) the engine is stopped
    before the exception propagates. ``processes`` > 1 runs the engine under the MPI
    launcher of its build.
    """
    cwd = deck_path.parent
    tpl = template(profile.engine)
    log = log or tpl.LOG
    cmd = tpl.command(profile, deck_path.name, log)
    if processes > 1:
        cmd = mpi_launcher(profile, processes) + cmd
    t0 = time.perf_counter()
    lines: list[str] = []
    # Open MPI's session files in a tree of this engine's own (profiles.SESSION_DIR_ENV).
    session = tempfile.TemporaryDirectory(prefix="dem_orch-mpi-", ignore_cleanup_errors=True)
    try:
        # errors="replace": LIGGGHTS 3.8.0 may print stray bytes from a freed buffer after
        # its ERROR line; they must not hide the message.
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, text=True, errors="replace",
                                bufsize=1, preexec_fn=_die_with_parent,
                                env=engine_environment(processes, session.name))
    except OSError as exc:
        session.cleanup()
        raise EngineNotFound(f"cannot start {profile.executable}: {exc.strerror}; "
                             "reinstall the engine or pick another with --engine") from None
    assert proc.stdout is not None
    pending: queue.Queue = queue.Queue()
    reader = threading.Thread(target=_read_lines, args=(proc.stdout, pending), daemon=True,
                              name=f"{profile.engine} output")
    reader.start()
    last = t0
    try:
        while True:
            now = time.perf_counter()
            deadlines = [d for d in (stall_timeout and last + stall_timeout,
                                     timeout and t0 + timeout) if d]
            try:
                line = pending.get(timeout=max(0.0, min(deadlines) - now)
                                   if deadlines else None)
            except queue.Empty:
                now = time.perf_counter()
                if timeout and now - t0 >= timeout:
                    _stop(proc)
                    raise EngineError(f"{profile.engine} exceeded its wall-time cap of "
                                      f"{timeout:.0f} s; raise the cap or lower the "
                                      f"fidelity; log: {cwd / log}") from None
                if stall_timeout and now - last >= stall_timeout:
                    _stop(proc)
                    _save_screen(cwd, log, lines, quiet=True)
                    raise EngineError(
                        f"{profile.engine} stalled: no output for {stall_timeout:g} s, so "
                        "it was stopped; its restart files are "
                        "kept: run the case again to resume, or set "
                        f"{STALL_ENV} to more seconds if it is only slow; log: "
                        f"{cwd / log}") from None
                continue
            if line is None:
                break
            last = time.perf_counter()
            lines.append(line)
            if monitor is not None:
                monitor(line)
            if progress is not None:
                t = tpl.progress_time(line)
                if t is not None:
                    progress(t)
        proc.wait()
    except BaseException:
        _stop(proc)
        raise
    finally:
        reader.join(timeout=STOP_GRACE)
        session.cleanup()
    text = "".join(lines)
    _save_screen(cwd, log, lines)
    err = tpl.engine_error(text)
    if err or proc.returncode != 0:
        exc = EngineError(f"{profile.engine} failed: {err or _exit_reason(proc.returncode)}"
                          f"; log: {cwd / log}")
        exc.output = text
        raise exc
    return text, time.perf_counter() - t0


def _save_screen(cwd: Path, log: str, lines: list[str], quiet: bool = False) -> None:
    """The engine's screen output beside its log; ``quiet``: not at the cost of the error
    already on its way."""
    try:
        (cwd / (Path(log).stem + ".screen")).write_text("".join(lines))
    except OSError:
        if not quiet:
            raise


def run_scratch(profile: EngineProfile, deck: Deck) -> str:
    """Run a small deck in a throw-away directory and return its screen output."""
    with tempfile.TemporaryDirectory(prefix="dem_orch-") as tmp:
        path = deck.write(Path(tmp))
        text, _ = run_engine(profile, path, timeout=600, stall_timeout=stall_timeout())
        return text
