"""Where a step's seconds go inside the engine, function by function, grouped by role.

The engine's own timing (benchmarks/stage_profile.py) puts the walls, the integration and
gravity together under Modify, and the contact law and its maths under Pair. This samples the
engine's call stack instead (``perf record -e cpu-clock``, a software clock that works where
the hardware counters are not exposed) while it runs each deck given, and sums the samples of
each function into its role: the grain–grain contact law, the maths library under it (JKR's
cube roots), the walls' contact law, the walls' geometry (regions, or LIGGGHTS' meshes), the
neighbour lists, integration and gravity. Each deck runs in a copy of its directory, one
after the other, on one core; each must be a deck that runs on its own (a run directory, or
a resumed deck with its restart file as benchmarks/contact_cost.py writes them). The engine
is the one the deck's header names. Prints engine seconds per role and each role's share.

    python benchmarks/function_profile.py DECK_DIR [DECK_DIR ...]
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from stage_profile import profile  # noqa: E402

from dem_orch.engines import detect, template  # noqa: E402

# In the order the table shows them, each with its rank in matching: the first role (by
# rank) whose pattern a function's name matches takes it. LIGGGHTS' contact-law terms
# (``ContactModels::``) serve its wall contacts too; they count as grain contacts, its
# ``Walls::`` and mesh history as wall contacts.
ROLES = (
    ("grain contacts", 3, re.compile(r"::Pair\w*::|::PairStyles::|::ContactModels::")),
    ("maths library (cbrt, pow)", 0, re.compile(r"^libm")),
    ("wall contacts", 1, re.compile(r"::FixWall\w*::|::Walls::|FixContactHistoryMesh")),
    ("wall geometry (regions, meshes)", 2,
     re.compile(r"::Reg\w*::|::Region::|::TriMesh::|MultiNodeMesh|FixNeighlistMesh|::FixMesh")),
    ("neighbour lists", 4,
     re.compile(r"::N(Pair|Bin|Stencil)\w*::|::Neighbor::|NeighHistory|FixContactHistory")),
    ("integration, gravity", 5, re.compile(r"::FixNVE\w*::|::FixGravity::")),
)
SAMPLE = re.compile(r"^\s*([\d.]+)%\s+(\S+)\s+\[[.k]\]\s+(.+?)\s*$")


def role(dso: str, symbol: str) -> str:
    for name, _, pattern in sorted(ROLES, key=lambda r: r[1]):
        if pattern.search(symbol) or pattern.search(dso):
            return name
    return "the rest"


def engine_of(deck: Path) -> str:
    """The engine a rendered deck is for, from the header line naming its build."""
    head = deck.read_text(errors="replace").splitlines()[:5]
    return "liggghts" if any("LIGGGHTS" in line for line in head) else "lammps"


def sampled(deck_dir: Path) -> tuple[float, int, Counter]:
    """Run the deck in a copy of ``deck_dir`` under perf; (loop s, particle-steps, role → %)."""
    deck = next(deck_dir.glob("*.in"))
    prof = detect(engine_of(deck))
    tpl = template(prof.engine)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / "deck"
        shutil.copytree(deck_dir, work, ignore=shutil.ignore_patterns(
            "*.dump", "log.*", "contact-cost", "runs"))
        data = work / "perf.data"
        cmd = ["perf", "record", "-q", "-e", "cpu-clock", "-F", "2000", "-o", str(data), "--"]
        subprocess.run(cmd + tpl.command(prof, deck.name, tpl.LOG), cwd=work, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        report = subprocess.run(["perf", "report", "-i", str(data), "--sort", "dso,symbol",
                                 "--stdio"], capture_output=True, text=True, check=True).stdout
        stages = profile(work / tpl.LOG).values()
    seconds = sum(r["seconds"] for r in stages)
    particle_steps = sum(r["particle_steps"] for r in stages)
    shares: Counter = Counter()
    for line in report.splitlines():
        if m := SAMPLE.match(line):
            shares[role(m.group(2), m.group(3))] += float(m.group(1))
    return seconds, particle_steps, shares


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("decks", type=Path, nargs="+")
    args = ap.parse_args()
    if shutil.which("perf") is None:
        raise SystemExit("perf not found: install Debian's linux-perf (apt-get install "
                         "linux-perf) to sample the engine")
    names = [name for name, _, _ in ROLES] + ["the rest"]
    print("| deck | engine s | µs / particle-step | " + " | ".join(names) + " |")
    print("|---|---|---|" + "---|" * len(names))
    for d in args.decks:
        seconds, particle_steps, shares = sampled(d)
        total = sum(shares.values()) or 1.0
        cells = [f"{seconds * shares[n] / total:.2f} s ({100 * shares[n] / total:.0f} %)"
                 for n in names]
        print(f"| {d.resolve().name} | {seconds:.2f} | {1e6 * seconds / particle_steps:.3f} | "
              + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
