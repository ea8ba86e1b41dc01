"""Where the two LAMMPS builds part: each build as the package runs it, and each with the one
model choice it makes differently swapped for the other build's.

The 2021 build (Debian) runs Tsuji damping and DMT walls, because its JKR walls crash; the
2025 build runs viscoelastic damping and JKR walls, because it refuses Tsuji with JKR
(dem_orch/engines/profiles.py). Both builds take viscoelastic damping and DMT walls, so two swaps
split the gap between them:

- ``2021``           the 2021 build as the package renders it (Tsuji, DMT walls)
- ``2021-visco``     the 2021 build with viscoelastic damping (calibrated like the 2025 one)
- ``2025``           the 2025 build as the package renders it (viscoelastic, JKR walls)
- ``2025-dmt``       the 2025 build with DMT walls (γ scaled to JKR's pull-off force)
- ``2021-visco-hertzwall``, ``2025-dmt-hertzwall``  the same model on both builds, with walls
  that do not cohere (Hertz walls; the grains still cohere with each other)

Why the last two: the builds cap a cohesive wall contact's friction and rolling torque
differently. 2025 caps a DMT wall at μ·|F_ne + 2F_pulloff|, as both builds cap a JKR pair;
2021 caps a DMT wall at μ·|F_n|, the net force alone (benchmarks/build_terms.py measures
both). Walls without cohesion have one cap, μ·|F_n|, on both builds.

Every variant is the slump of one mix, seed and fidelity, run one after the other in
DIR/<variant>/ by benchmarks/real_levers.py's runner (a variant whose result.json exists is
read back, so the script resumes). Prints each variant's damping, wall law, grains, engine
time, slump, slump flow, t500 and the largest difference of its slump-flow curve from the
first variant's.

    python benchmarks/build_gap.py --out DIR --lmp-2025 PATH [--mix B1] [--fidelity default]
        [--variants 2021,2021-visco,2025,2025-dmt,2021-visco-hertzwall,2025-dmt-hertzwall]
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).parent))
from real_levers import Lever, answer_cells, run_variant  # noqa: E402

from dem_orch.case import Case  # noqa: E402
from dem_orch.engines import detect  # noqa: E402
from dem_orch.fidelity import load_preset  # noqa: E402
from dem_orch.mixes import load_materials, load_mix, load_psd  # noqa: E402
from dem_orch.scenes import load_scene  # noqa: E402

#: a wall fix's cohesive contact: law, modulus, damping input, Poisson ratio, surface energy
_WALL_COHESION = re.compile(r"(wall/gran\S* granular) (?:dmt|jkr) (\S+) (\S+) (\S+) \S+ ")


def hertz_walls(text: str, model) -> str:
    """The deck with every wall's cohesion taken out, its Hertz law and inputs kept."""
    return _WALL_COHESION.sub(r"\1 hertz/material \2 \3 \4 ", text)


def as_rendered(text: str, model) -> str:
    return text


#: variant → (build, the capability swapped in, if any, and what is done to the deck)
VARIANTS = {
    "2021": ("2021", {}, as_rendered),
    "2021-visco": ("2021", {"damping": "viscoelastic"}, as_rendered),
    "2025": ("2025", {}, as_rendered),
    "2025-dmt": ("2025", {"wall_cohesion": "dmt"}, as_rendered),
    "2021-visco-hertzwall": ("2021", {"damping": "viscoelastic"}, hertz_walls),
    "2025-dmt-hertzwall": ("2025", {"wall_cohesion": "dmt"}, hertz_walls),
}


def swapped(changes: dict):
    def case(c: Case) -> Case:
        caps = replace(c.profile.capabilities, **changes)
        return replace(c, profile=replace(c.profile, capabilities=caps))
    return case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--lmp-2025", required=True, help="the 2025 build's lmp")
    ap.add_argument("--lmp-2021", default=None, help="the 2021 build's lmp (default: on PATH)")
    ap.add_argument("--mix", default="B1")
    ap.add_argument("--fidelity", default="default")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--variants", default="2021,2021-visco,2025,2025-dmt")
    args = ap.parse_args()
    mats = load_materials()
    profiles = {"2021": detect("lammps", args.lmp_2021), "2025": detect("lammps", args.lmp_2025)}
    names = args.variants.split(",")
    results, caps, walls = {}, {}, {}
    for name in names:
        build, changes, deck = VARIANTS[name]
        base = Case(load_mix(args.mix), load_scene("slump"), load_preset(args.fidelity),
                    profiles[build], mats["glass"], mats["steel"], load_psd(), seed=args.seed)
        what = ", ".join([f"{k} {v}" for k, v in changes.items()]
                         + ([] if deck is as_rendered else ["walls without cohesion"]))
        lever = Lever(name, what or "as rendered", case=swapped(changes), deck=deck)
        caps[name] = lever.case(base).profile.capabilities
        walls[name] = caps[name].wall_cohesion if deck is as_rendered else "none"
        results[name] = run_variant(base, lever, args.out / name)
        print(f"{name}: {results[name]['wall']:.0f} s", flush=True)
    ref_curve = pd.read_csv(args.out / names[0] / "curve.csv")
    print(f"\nmix {args.mix}, fidelity {args.fidelity}, seed {args.seed}, one rank; "
          f"baseline: {names[0]}\n")
    print("| variant | build | damping | wall cohesion | grains | engine s | slump mm |"
          " slump flow mm | t500 s | max Δ curve mm |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, r in results.items():
        print(f"| {name} | {profiles[VARIANTS[name][0]].version} | {caps[name].damping} | "
              f"{walls[name]} | {r['particles']:,} | {r['wall']:.0f} | "
              f"{answer_cells(r, args.out / name, ref_curve)} |")


if __name__ == "__main__":
    main()
