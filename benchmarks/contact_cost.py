"""What each part of the contact model costs per step, on a heap in mid-flow.

Resumes a finished slump run (a directory of benchmarks/real_levers.py, which keeps its
restart files) from one restart of its lift stage, with the run's own deck, and runs a fixed
number of steps, once as rendered and once per variant that drops or swaps one part of the
model: JKR cohesion (Hertz without adhesion), the rolling resistance, Tsuji's damping
(viscoelastic), Mindlin's tangential history (a linear one), and the walls. The variants
change the physics: they measure the price of each part, not a lever. Every variant runs
alone, one after the other; prints the engine's seconds and its Pair and Modify shares, and
µs per pair of grains in the neighbour list per step.

    python benchmarks/contact_cost.py RUN_DIR [--mix B1] [--fidelity ci] [--steps 3000]
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from stage_profile import profile  # noqa: E402

from dem_orch.case import Case  # noqa: E402
from dem_orch.engines import detect  # noqa: E402
from dem_orch.engines.base import Resume  # noqa: E402
from dem_orch.execute import run_engine  # noqa: E402
from dem_orch.fidelity import load_preset  # noqa: E402
from dem_orch.mixes import load_materials, load_mix, load_psd  # noqa: E402
from dem_orch.run import calibrate_case  # noqa: E402
from dem_orch.scenes import load_scene  # noqa: E402

MARK = re.compile(r"^DEMORCH_STAGE_START (\w+) (\d+)$", re.M)
NEIGHS = re.compile(r"^Total # of neighbors = (\d+)$", re.M)


def _pair(text: str, old: str, new: str) -> str:
    """``old`` → ``new`` in the grain–grain contact only."""
    return re.sub(r"^(pair_coeff .*)$", lambda m: m.group(1).replace(old, new), text,
                  flags=re.M)


def no_rolling(text: str) -> str:
    return re.sub(r"^(pair_coeff .*?) rolling sds \S+ \S+ \S+", r"\1", text, flags=re.M)


def hertz(text: str) -> str:
    """JKR's adhesion off: the same modulus and damping as Hertz/material."""
    return re.sub(r"^(pair_coeff\s+\S+\s+\S+\s+)jkr (\S+ \S+ \S+) \S+", r"\1hertz/material \2",
                  text, flags=re.M)


def no_walls(text: str) -> str:
    """Only the plate stays: the cone is unfixed as the resumed lift starts."""
    return re.sub(r"^(fix\s+(cone|funnel|collar)\s+all wall/gran/region.*)$",
                  r"\1\nunfix           \2", text, flags=re.M)


VARIANTS = {
    "as rendered": lambda t: t,
    "Hertz, no JKR adhesion": hertz,
    "no rolling resistance": no_rolling,
    "viscoelastic damping": lambda t: _pair(t, "damping tsuji", "damping viscoelastic"),
    "linear tangential history": lambda t: _pair(t, "tangential mindlin",
                                                 "tangential linear_history"),
    "no cone wall": no_walls,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--mix", default="B1")
    ap.add_argument("--fidelity", default="ci")
    ap.add_argument("--steps", type=int, default=3000)
    args = ap.parse_args()
    mats = load_materials()
    prof = detect("lammps")
    case = Case(load_mix(args.mix), load_scene("slump"), load_preset(args.fidelity), prof,
                mats["glass"], mats["steel"], load_psd())
    model = case.resolve()
    plan = case.scene.plan(model)
    inputs = {k: v["input"] for k, v in calibrate_case(case, model).items()}
    log = (args.run_dir / case.template.LOG).read_text()
    starts = {name: int(step) for name, step in MARK.findall(log)}
    restarts = sorted(args.run_dir.glob("restart-lift.*.restart"),
                      key=lambda p: int(p.name.split(".")[1]))
    chosen = restarts[len(restarts) // 2]
    step = int(chosen.name.split(".")[1])
    point = Resume(chosen.name, "lift", step, starts)
    deck = case.template.render(plan, model, inputs, point).text
    deck = re.sub(r"^fix\s+halt_\w+.*\n", "", deck, flags=re.M)
    deck = re.sub(r"^restart\s+\d+ .*\n", "", deck, flags=re.M)
    deck = re.sub(r"^run\s+\$\(v_s_lift\+\d+\) upto$", f"run             {args.steps}", deck,
                  flags=re.M)
    deck = deck[:deck.index(f"run             {args.steps}")] + f"run             {args.steps}\n"
    print(f"{prof.describe()}, mix {args.mix}, fidelity {args.fidelity}; {args.steps} steps "
          f"of the lift from step {step} ({(step - starts['lift']) * model.dt:.2f} s after "
          f"it began)\n")
    print("| variant | engine s | × | Pair | Modify | µs / neighbour pair-step |")
    print("|---|---|---|---|---|---|")
    first = None
    work = args.run_dir / "contact-cost"
    for name, change in VARIANTS.items():
        d = work / re.sub(r"\W+", "-", name)
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
        shutil.copy(chosen, d / chosen.name)
        (d / "slump.in").write_text(change(deck))
        run_engine(prof, d / "slump.in")
        rec = next(iter(profile(d / case.template.LOG).values()))
        pairs = int(NEIGHS.findall((d / case.template.LOG).read_text())[-1])
        first = first or rec["seconds"]
        print(f"| {name} | {rec['seconds']:.1f} | {first / rec['seconds']:.2f} | "
              f"{100 * rec['Pair'] / rec['seconds']:.0f} % | "
              f"{100 * rec['Modify'] / rec['seconds']:.0f} % | "
              f"{1e6 * rec['Pair'] / (args.steps * pairs):.3f} |", flush=True)


if __name__ == "__main__":
    main()
