"""Where a LAMMPS run's seconds go, per stage and per part of a step, from its own log.

Reads the engine's timing of every `run` (``Loop time of T on P procs for S steps with A
atoms``) and, where the run printed it, the breakdown of that time (Pair, Neigh, Comm,
Output, Modify, Other), and sums them per stage (the DEMORCH_STAGE_START markers). A run
with ``post no`` (the drained stage's short runs) prints no breakdown: its seconds count in
the stage's total, under "unsplit". Prints a markdown table.

    python benchmarks/stage_profile.py RUN_DIR/log.lammps [...]
"""

from __future__ import annotations

import argparse
import re
from collections import defaultdict
from pathlib import Path

LOOP = re.compile(r"^Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
PART = re.compile(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|(.*)$")
STAGE = re.compile(r"^DEMORCH_STAGE_START (\w+) ")
PARTS = ("Pair", "Neigh", "Comm", "Output", "Modify", "Other")


def profile(log: Path) -> dict[str, dict]:
    """Stage → {"seconds", "steps", "particle_steps", part → seconds, "unsplit"}."""
    stages: dict[str, dict] = defaultdict(lambda: defaultdict(float))
    stage, last = "setup", None
    for line in log.read_text(errors="replace").splitlines():
        if m := STAGE.match(line):
            stage = m.group(1)
        elif m := LOOP.match(line):
            seconds, steps, atoms = float(m.group(1)), int(m.group(3)), int(m.group(4))
            rec = stages[stage]
            rec["seconds"] += seconds
            rec["steps"] += steps
            rec["particle_steps"] += steps * atoms
            rec["unsplit"] += seconds
            last = (rec, seconds)
        elif (m := PART.match(line)) and last is not None:
            rec, seconds = last
            cells = [c.strip() for c in m.group(2).split("|")]
            # min | avg | max | %varavg | %total: the average over the ranks ("Other" has it
            # alone in the avg column).
            avg = float(cells[1] if cells[1] else cells[0])
            rec[m.group(1)] += avg
            rec["unsplit"] -= avg
    return stages


def table(stages: dict[str, dict]) -> str:
    head = ["stage", "steps", "engine s", "µs / particle-step", *PARTS, "unsplit"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, r in stages.items():
        if not r["steps"]:
            continue
        share = [f"{100 * r[p] / r['seconds']:.0f} %" if r["seconds"] else "—"
                 for p in (*PARTS, "unsplit")]
        rows.append(f"| {name} | {int(r['steps']):,} | {r['seconds']:.0f} | "
                    f"{1e6 * r['seconds'] / r['particle_steps']:.2f} | " + " | ".join(share)
                    + " |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", nargs="+", type=Path)
    for log in ap.parse_args().logs:
        print(f"{log}\n")
        print(table(profile(log)))
        print()


if __name__ == "__main__":
    main()
