"""Engine profiles: find an executable, read its version and styles, look up what that
version can do. Version quirks live in CAPABILITIES, not in ``if`` chains elsewhere."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass, field
from datetime import date, datetime

from ..errors import EngineNotFound, InputError
from ..paths import ROOT


@dataclass(frozen=True)
class Capabilities:
    """What a build can do for a granular scene, as measured on the builds named in ``seen``.

    damping        normal damping model to use with JKR cohesion
    wall_cohesion  cohesion law the wall fixes survive with ("jkr", "dmt")
    wall_modulus   how a wall fix turns its one E and ν into a pair modulus
    """

    seen: str
    damping: str
    wall_cohesion: str
    wall_modulus: str


# Keyed by the first release date each row applies from. 2021: tsuji+JKR is accepted but JKR
# walls give KE = -nan at the first wall contact, and the wall modulus is E/(2(1-ν)).
# 2025: tsuji and coeff_restitution are refused with JKR/DMT; walls follow the docs.
CAPABILITIES: dict[str, list[tuple[date, Capabilities]]] = {
    "lammps": [
        (date(2020, 1, 1), Capabilities("LAMMPS 29 Sep 2021 update 2 (Debian)", "tsuji",
                                        "dmt", "2(1-nu)")),
        (date(2023, 1, 1), Capabilities("LAMMPS 22 Jul 2025 update 4 (PyPI)", "viscoelastic",
                                        "jkr", "2(1-nu^2)")),
    ],
}

REQUIRED_STYLES = {"lammps": {"pair": {"granular"},
                              "fix": {"wall/gran", "wall/gran/region", "halt", "nve/sphere"}}}

EXECUTABLES = {"lammps": ("lmp", "lmp_serial", "lmp_mpi")}
ENV_OVERRIDE = {"lammps": "DEM_ORCH_LMP"}
#: project-local environments where setup.sh puts pip-only builds, searched after PATH
LOCAL_BUILDS = {"lammps": (ROOT / ".venv-lammps" / "bin" / "lmp",)}


@dataclass(frozen=True)
class EngineProfile:
    """One engine executable on this machine."""

    engine: str
    executable: str
    version: str
    released: date
    styles: dict = field(compare=False, repr=False)
    capabilities: Capabilities

    @property
    def key(self) -> str:
        """A short, filename-safe identity of engine and build, e.g. ``lammps-20210929u2``."""
        return f"{self.engine}-{self.released:%Y%m%d}" + _update_suffix(self.version)

    def describe(self) -> str:
        return f"{self.engine} {self.version} ({self.executable})"

    def as_dict(self) -> dict:
        return {"engine": self.engine, "executable": self.executable, "version": self.version,
                "released": self.released.isoformat(), "capabilities": vars(self.capabilities)}


def _update_suffix(version: str) -> str:
    m = re.search(r"[Uu]pdate\s*(\d+)", version)
    return f"u{m.group(1)}" if m else ""


_VERSION = re.compile(r"Simulator\s*-\s*(\d{1,2} \w{3} \d{4})(?:\s*-\s*(Update \d+))?")


def _parse_lammps_help(text: str) -> tuple[str, date, dict]:
    m = _VERSION.search(text)
    if not m:
        raise EngineNotFound("cannot read a LAMMPS version from `lmp -h`; is this LAMMPS?")
    released = datetime.strptime(m.group(1), "%d %b %Y").date()
    version = m.group(1) + (f" {m.group(2).lower()}" if m.group(2) else "")
    styles: dict[str, set] = {}
    current = None
    for line in text.splitlines():
        h = re.match(r"\* (\w[\w ]*?) styles", line)
        if h:
            current = h.group(1).split()[0].lower()
            styles[current] = set()
        elif current and line.strip() and not line.startswith(("*", "-")):
            styles[current].update(line.split())
        elif current and not line.strip() and styles[current]:
            current = None
    return version, released, styles


def capabilities_for(engine: str, released: date) -> Capabilities:
    rows = [c for since, c in CAPABILITIES[engine] if released >= since]
    if not rows:
        raise EngineNotFound(f"{engine} released {released} is older than any build this "
                             "toolkit was measured on; install LAMMPS 2021 or newer")
    return rows[-1]


def probe(engine: str, executable: str) -> EngineProfile:
    """Run ``executable -h`` and build its profile; refuses a build lacking required styles."""
    try:
        out = subprocess.run([executable, "-h"], capture_output=True, text=True, timeout=60,
                             stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise EngineNotFound(f"cannot run {executable}: {exc}; check the path or reinstall "
                             "the engine") from None
    version, released, styles = _parse_lammps_help(out.stdout + out.stderr)
    for kind, needed in REQUIRED_STYLES[engine].items():
        missing = needed - styles.get(kind, set())
        if missing:
            raise EngineNotFound(f"{executable} ({version}) lacks {kind} styles "
                                 f"{sorted(missing)}; use a build with the GRANULAR package")
    return EngineProfile(engine, executable, version, released, styles,
                         capabilities_for(engine, released))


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
                                 "to an installed lmp")
        return probe(engine, executable)
    found = find_engines(engine)
    if not found:
        raise EngineNotFound(f"no {engine} executable found (looked for "
                             f"{', '.join(EXECUTABLES[engine])} and ${ENV_OVERRIDE[engine]});"
                             " install it with `apt-get install lammps`")
    return probe(engine, found[0])
