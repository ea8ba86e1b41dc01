"""Engine profiles: find an executable, read its version and styles, look up what that
version can do. Version quirks live in CAPABILITIES, not in ``if`` chains elsewhere."""

from __future__ import annotations

import functools
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field, replace
from datetime import date, datetime
from pathlib import Path

from ..errors import EngineNotFound, InputError
from ..physics import SIZE_DEPENDENT_DAMPING
from ..paths import ROOT


@dataclass(frozen=True)
class Capabilities:
    """What a build can do for a granular scene, as measured on the builds named in ``seen``.

    damping             normal damping model to use with JKR cohesion
    wall_cohesion       cohesion law the wall fixes survive with ("jkr", "dmt")
    wall_modulus        how a wall fix turns its one E and ν into a pair modulus
    wall_friction_load  the normal force a cohesive wall contact's friction and rolling
                        torque are capped at μ times: "net" (|F_n|) or "net+2pulloff"
                        (|F_n + 2 F_pulloff|, as every JKR contact of both builds)
    """

    seen: str
    damping: str
    wall_cohesion: str
    wall_modulus: str
    wall_friction_load: str

    def summary(self) -> str:
        """One line on how this build's decks model a contact: its damping and its walls."""
        cap = {"net": "μ·|F_n|", "net+2pulloff": "μ·|F_n + 2F_pulloff|"}
        per_class = (" (its input per pair of size classes)"
                     if self.damping in SIZE_DEPENDENT_DAMPING else "")
        return (f"{self.damping} damping{per_class}; {self.wall_cohesion.upper()} walls, "
                f"friction and rolling capped at {cap[self.wall_friction_load]} (grain "
                f"contacts: {cap['net+2pulloff']})")


@dataclass(frozen=True)
class GranCapabilities:
    """What a LIGGGHTS build can do, as measured on the builds named in ``seen``.

    damping               what the hertz model's damping is set by (calibrated like LAMMPS')
    hard_particles_above  Young's modulus (Pa) above which the build refuses a material
                          unless ``hard_particles yes`` is given
    soft_particles_below  Young's modulus (Pa) below which it needs ``soft_particles yes``
    cohesion, rolling     cohesion and rolling-friction models of ``pair gran`` in this build
    mesh_walls            whether STL walls (``fix mesh/surface`` + ``fix wall/gran … mesh``,
                          moved by ``fix move/mesh``) are compiled in

    The last three are read from the build's own style list at run time.
    """

    seen: str
    damping: str
    hard_particles_above: float
    soft_particles_below: float
    cohesion: tuple[str, ...] = ()
    rolling: tuple[str, ...] = ()
    mesh_walls: bool = False


# Keyed by the first release date each row applies from. 2021: tsuji+JKR is accepted but JKR
# walls give KE = -nan at the first wall contact (their force stops being a number as a
# grain's neck stretches beyond contact), and the wall modulus is E/(2(1-ν)); its DMT walls
# cap friction at μ|F_n|, so a grain resting on the plate with its weight W holds μW where a
# JKR contact holds μ(W + 2 F_pulloff). 2025: tsuji and coeff_restitution are refused with
# JKR/DMT; walls follow the docs, DMT ones capped as JKR's. (benchmarks/build_terms.py)
# LIGGGHTS prints no release date, so its rows are keyed by version number. 3.8.0 checks E
# against 5e6–1e9 Pa in SI units (its own ERROR names the override commands).
CAPABILITIES: dict[str, list[tuple]] = {
    "lammps": [
        (date(2020, 1, 1), Capabilities("LAMMPS 29 Sep 2021 update 2 (Debian)", "tsuji",
                                        "dmt", "2(1-nu)", "net")),
        (date(2023, 1, 1), Capabilities("LAMMPS 22 Jul 2025 update 4 (PyPI)", "viscoelastic",
                                        "jkr", "2(1-nu^2)", "net+2pulloff")),
    ],
    "liggghts": [
        ((3, 8, 0), GranCapabilities("LIGGGHTS-PUBLIC 3.8.0 (Debian)", "coefficientRestitution",
                                     1e9, 5e6)),
    ],
}

REQUIRED_STYLES = {"lammps": {"pair": {"granular"},
                              "fix": {"wall/gran", "wall/gran/region", "halt", "nve/sphere"}},
                   "liggghts": {"pair": {"gran"}, "normal": {"hertz"},
                                "tangential": {"history"}, "cohesion": {"sjkr"},
                                "rolling": {"epsd2"},
                                "fix": {"wall/gran", "nve/sphere", "property/global", "move"}}}

#: styles a LIGGGHTS build needs for STL walls that can move.
MESH_WALL_FIXES = {"mesh/surface", "wall/gran", "move/mesh"}

EXECUTABLES = {"lammps": ("lmp", "lmp_serial", "lmp_mpi"), "liggghts": ("liggghts",)}
ENV_OVERRIDE = {"lammps": "DEM_ORCH_LMP", "liggghts": "DEM_ORCH_LIGGGHTS"}
INSTALL_HINT = {"lammps": "install it with `apt-get install lammps`",
                "liggghts": "install it with `apt-get install liggghts`"}
OLDEST = {"lammps": "LAMMPS 2021", "liggghts": "LIGGGHTS 3.8.0"}
#: project-local environments where setup.sh puts pip-only builds, searched after PATH
LOCAL_BUILDS = {"lammps": (ROOT / ".venv-lammps" / "bin" / "lmp",)}


@dataclass(frozen=True)
class EngineProfile:
    """One engine executable on this machine."""

    engine: str
    executable: str
    version: str
    released: date | None      # None: the build prints no date (LIGGGHTS), see ``key``
    styles: dict = field(compare=False, repr=False)
    capabilities: Capabilities

    @property
    def key(self) -> str:
        """A short, filename-safe identity of engine and build, e.g. ``lammps-20210929u2``
        or ``liggghts-3.8.0``."""
        if self.released is None:
            return f"{self.engine}-{_version_number(self.version)}"
        return f"{self.engine}-{self.released:%Y%m%d}" + _update_suffix(self.version)

    def describe(self) -> str:
        return f"{self.engine} {self.version} ({self.executable})"

    def contact_summary(self) -> str | None:
        """How this build's decks model a contact (``Capabilities.summary``); None where
        the build's capabilities do not say (LIGGGHTS)."""
        summary = getattr(self.capabilities, "summary", None)
        return summary() if summary else None

    def as_dict(self) -> dict:
        return {"engine": self.engine, "executable": self.executable, "version": self.version,
                "released": self.released.isoformat() if self.released else None,
                "capabilities": vars(self.capabilities)}


def _update_suffix(version: str) -> str:
    m = re.search(r"[Uu]pdate\s*(\d+)", version)
    return f"u{m.group(1)}" if m else ""


def _version_number(version: str) -> str:
    m = re.search(r"\d+(?:\.\d+)+", version)
    return m.group(0) if m else re.sub(r"[^0-9A-Za-z.]+", "", version)


_VERSION = re.compile(r"Simulator\s*-\s*(\d{1,2} \w{3} \d{4})(?:\s*-\s*(Update \d+))?")


def _style_sections(text: str, header: str) -> dict[str, set]:
    """Style names under each ``* <Kind> …`` heading of a ``-h`` listing, keyed by kind."""
    styles: dict[str, set] = {}
    current = None
    for line in text.splitlines():
        h = re.match(header, line)
        if h:
            current = h.group(1).split()[0].lower()
            styles[current] = set()
        elif current and line.strip() and not line.startswith(("*", "-")):
            styles[current].update(line.split())
        elif current and not line.strip() and styles[current]:
            current = None
    return styles


def _parse_lammps_help(text: str) -> tuple[str, date, dict]:
    m = _VERSION.search(text)
    if not m:
        raise EngineNotFound("cannot read a LAMMPS version from `lmp -h`; is this LAMMPS?")
    released = datetime.strptime(m.group(1), "%d %b %Y").date()
    version = m.group(1) + (f" {m.group(2).lower()}" if m.group(2) else "")
    return version, released, _style_sections(text, r"\* (\w[\w ]*?) styles")


# e.g. "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022-01-26-19:42:32 by buildd, …)"
_LIGGGHTS_VERSION = re.compile(r"LIGGGHTS \(Version (LIGGGHTS-[\w-]+ \d+(?:\.\d+)+)")


def _parse_liggghts_help(text: str) -> tuple[str, tuple[int, ...], dict]:
    """Version string, version number and style lists from ``liggghts -h``. Its headings
    are "* Fix styles" and "* Cohesion models for pair gran:" (models keyed by first word)."""
    m = _LIGGGHTS_VERSION.search(text)
    if not m:
        raise EngineNotFound("cannot read a LIGGGHTS version from `liggghts -h`; is this "
                             "LIGGGHTS?")
    version = m.group(1)
    number = tuple(int(p) for p in _version_number(version).split("."))
    return version, number, _style_sections(text, r"\* (\w+) (?:styles|models)")


def _with_styles(row, styles: dict):
    """A measured row completed with what this build lists (LIGGGHTS rows only)."""
    if not isinstance(row, GranCapabilities):
        return row
    return replace(row, cohesion=tuple(sorted(styles.get("cohesion", ()))),
                   rolling=tuple(sorted(styles.get("rolling", ()))),
                   mesh_walls=MESH_WALL_FIXES <= styles.get("fix", set()))


def _read_help(engine: str, text: str) -> tuple[str, date | None, object, dict]:
    """(version, release date or None, the key CAPABILITIES rows compare, styles)."""
    if engine == "liggghts":
        version, number, styles = _parse_liggghts_help(text)
        return version, None, number, styles
    version, released, styles = _parse_lammps_help(text)
    return version, released, released, styles


def capabilities_for(engine: str, released):
    """The row of CAPABILITIES for a build: ``released`` is a date (LAMMPS) or a version
    number tuple (LIGGGHTS)."""
    rows = [c for since, c in CAPABILITIES[engine] if released >= since]
    if not rows:
        shown = ".".join(map(str, released)) if isinstance(released, tuple) else released
        raise EngineNotFound(f"{engine} {shown} is older than any build this toolkit was "
                             f"measured on; install {OLDEST[engine]} or newer")
    return rows[-1]


#: Open MPI settings for an engine started without a launcher (one rank). By default such a
#: singleton starts a runtime daemon and probes every transport, which costs Debian's
#: LAMMPS and LIGGGHTS 0.35–0.4 s a start (an empty deck: 0.50 s → 0.08 s and 0.54 s → 0.15 s,
#: benchmarks/engine_start.py), while a one-rank run talks to nobody. The calibration and the
#: tests start engines by the hundred. MPICH ignores them; a user's own values win.
SINGLETON_ENV = {"OMPI_MCA_ess_singleton_isolated": "1", "OMPI_MCA_pml": "ob1",
                 "OMPI_MCA_btl": "self"}


#: Open MPI's base of the session directory tree. Every Open MPI process makes its session
#: directory in one tree under $TMPDIR, and a finishing process removes the tree's shared
#: top while a starting one makes its own below it: with engines started side by side (the
#: tests, a batch, the calibration) 2 of 60 LIGGGHTS starts failed in MPI_Init
#: ("orte_session_dir failed", exit code 1), none of 120 with a tree per engine (four at a
#: time, both cores busy).
SESSION_DIR_ENV = "OMPI_MCA_orte_tmpdir_base"


def engine_environment(processes: int, session_dir: str | None = None) -> dict[str, str]:
    """The environment an engine runs in: this process's, plus ``SINGLETON_ENV`` where it
    runs as one rank without a launcher, and ``session_dir`` (a directory of this engine's
    own) as Open MPI's session tree."""
    env = dict(os.environ)
    if processes == 1:
        for name, value in SINGLETON_ENV.items():
            env.setdefault(name, value)
    if session_dir is not None:
        env.setdefault(SESSION_DIR_ENV, session_dir)
    return env


def probe(engine: str, executable: str) -> EngineProfile:
    """Run ``executable -h`` and build its profile; refuses a build lacking required styles."""
    try:
        # In a scratch directory: LIGGGHTS writes a log file even for -h.
        # A relative path must not change meaning in the scratch directory.
        exe = os.path.abspath(executable) if os.sep in executable else executable
        with tempfile.TemporaryDirectory(prefix="dem_orch-probe-") as scratch:
            out = subprocess.run([exe, "-h"], capture_output=True, text=True,
                                 timeout=60, stdin=subprocess.DEVNULL, cwd=scratch,
                                 env=engine_environment(1, scratch))
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise EngineNotFound(f"cannot run {executable}: {exc}; check the path or reinstall "
                             "the engine") from None
    version, released, since, styles = _read_help(engine, out.stdout + out.stderr)
    for kind, needed in REQUIRED_STYLES[engine].items():
        missing = needed - styles.get(kind, set())
        if missing:
            raise EngineNotFound(f"{executable} ({version}) lacks {kind} styles "
                                 f"{sorted(missing)}; use a build with the GRANULAR package")
    caps = _with_styles(capabilities_for(engine, since), styles)
    return EngineProfile(engine, exe, version, released, styles, caps)


#: what the own-spin rolling law's embedded function imports (templates/lammps/_lib.j2),
#: after printing the embedded interpreter's version and the prefix its packages come from
_PYTHON_PROBE = '''python probe here """
import sys
print("embedded-python", sys.version.split()[0], sys.prefix, flush=True)
import ctypes
import numpy
def probe():
    pass
"""
'''


def embedded_python_problem(executable: str) -> str | None:
    """Why ``executable``'s embedded Python cannot run the own-spin law's function, in a
    sentence, or None if it can. That interpreter links the engine's Python version but takes
    its packages from the first ``python3`` on PATH (an active environment of another
    version has no numpy it can load), so the answer depends on the environment too."""
    env = engine_environment(1)
    return _probe_python(executable, *(env.get(k, "") for k in
                                       ("PATH", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")))


@functools.lru_cache(maxsize=None)
def _probe_python(executable: str, *environment: str) -> str | None:
    try:
        with tempfile.TemporaryDirectory(prefix="dem_orch-probe-") as scratch:
            Path(scratch, "in.probe").write_text(_PYTHON_PROBE)
            out = subprocess.run([executable, "-in", "in.probe", "-log", "none",
                                  "-echo", "none"], capture_output=True, text=True,
                                 timeout=60, stdin=subprocess.DEVNULL, cwd=scratch,
                                 env=engine_environment(1, scratch))
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"cannot run {executable}: {exc}"
    if out.returncode == 0:
        return None
    found = re.search(r"^embedded-python (\S+) (.*)$", out.stdout, re.M)
    lines = [ln.strip() for ln in out.stderr.splitlines() if ln.strip()]
    # The Python exception, last line of its traceback, else the engine's own ERROR line.
    why = next((ln for ln in reversed(lines) if re.match(r"\w+(Error|Exception)\b", ln)),
               next((ln for ln in (out.stdout + out.stderr).splitlines()
                     if ln.startswith("ERROR")), f"exit status {out.returncode}"))
    if not found:
        return f"its embedded Python does not start ({why})"
    return (f"its embedded Python {found[1]}, with the packages of {found[2]}, cannot import "
            f"numpy ({why})")


def find_engines(engine: str = "lammps") -> list[str]:
    """Executables of ``engine`` on this machine: the environment override first, then PATH."""
    found = []
    override = os.environ.get(ENV_OVERRIDE[engine])
    if override:
        found.append(override)
    for name in EXECUTABLES[engine]:
        path = shutil.which(name)
        if path and os.path.realpath(path) not in map(os.path.realpath, found):
            found.append(path)
    for local in LOCAL_BUILDS.get(engine, ()):
        if os.access(local, os.X_OK) and str(local) not in found:
            found.append(str(local))
    return found


def detect(engine: str = "lammps", executable: str | None = None) -> EngineProfile:
    """The profile of ``executable`` or of the first ``engine`` found on this machine."""
    if engine not in EXECUTABLES:
        raise InputError(f"unknown engine {engine!r}; engines: {', '.join(EXECUTABLES)}")
    if executable:
        if not shutil.which(executable):
            raise EngineNotFound(f"engine executable {executable!r} not found; give a path "
                                 f"to an installed {EXECUTABLES[engine][0]}")
        return probe(engine, executable)
    found = find_engines(engine)
    if not found:
        raise EngineNotFound(f"no {engine} executable found (looked for "
                             f"{', '.join(EXECUTABLES[engine])} and ${ENV_OVERRIDE[engine]});"
                             f" {INSTALL_HINT[engine]}")
    return probe(engine, found[0])
