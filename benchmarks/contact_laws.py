"""The contact laws the study does not fix, each tried over the mixes: how much of the
measured spread between the mixes the model gives with each.

The study names its laws (Hertz–Mindlin, JKR, a rolling torque μ_r·F_n·R_i) but not how an
engine realises the rolling torque, nor whether a contact resists twisting. A variant edits
the rendered deck (or the case) of every mix the same way, so that the mixes' own parameters
still set every number:

- ``as-rendered``      the deck as the package writes it (LAMMPS ``rolling sds``, LIGGGHTS
                       ``rolling_friction epsd2``)
- ``kroll0.1``, ``kroll10``  LAMMPS: the rolling spring 10 times softer or stiffer (its
                       damping scaled by the square root, the damping ratio kept), so the
                       cap μ_roll·F_n·R* is reached after 10 times more or less rotation
- ``rolldamp0``        LAMMPS: the rolling spring undamped
- ``twist``            LAMMPS: with ``twisting marshall`` (stiffness, damping and cap from
                       the tangential model), a resistance to spinning about the normal
- ``linear-tangential``  LAMMPS: Mindlin's tangential spring, which stiffens with the contact
                       radius, swapped for a linear one of Mindlin's stiffness at an overlap
                       of 1 % of R*
- ``G4``               the particles' model shear modulus × 4 (the timestep follows, T_R ∝
                       1/√G): a stiffer tangential spring as well as a stiffer normal one
- ``absolute``         LAMMPS: the study's own law between grains, the torque μ_r·F_n·R_i
                       against each grain's own spin (``--rolling own-spin``,
                       ``dem_orch.case.ROLLING_LAWS``), a case of its own rather than an edit
- ``cdt``              LIGGGHTS: ``rolling_friction cdt``, a constant torque μ_r·F_n·R*
                       against the relative spin, with no spring

Every (variant, mix) is the slump of one seed and fidelity, run in DIR/<variant>/<mix>/ by
benchmarks/real_levers.py's runner; a run whose result.json exists is read back, so the
script resumes. Prints per variant each mix's slump and slump flow and, against the study's
measured mixes, the statistics ``dem-run validate`` prints (dem_orch.validate), leaving out
a run the package's checks refuse (an overlap above the limit, a fill that arched).

    python benchmarks/contact_laws.py --out DIR [--engine lammps] [--fidelity ci]
        [--variants as-rendered,kroll10,...] [--mixes all] [--jobs 2]
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Callable

sys.path.insert(0, str(Path(__file__).parent))
from real_levers import Lever, refusal, run_variant  # noqa: E402

from dem_orch.case import Case  # noqa: E402
from dem_orch.engines import detect  # noqa: E402
from dem_orch.fidelity import load_preset  # noqa: E402
from dem_orch.mixes import load_materials, load_mix, load_mixes, load_psd  # noqa: E402
from dem_orch.scenes import load_scene  # noqa: E402
from dem_orch.validate import compare, statistics  # noqa: E402

_SDS = re.compile(r"rolling sds (\S+) (\S+) (\S+)")


def rolling_spring(stiffness: float, damping: float) -> Callable[[str, object], str]:
    """Every ``rolling sds`` k_roll × ``stiffness`` and γ_roll × ``damping``."""
    def edit(text: str, model) -> str:
        def one(m: re.Match) -> str:
            k, g, mu = (float(v) for v in m.groups())
            return f"rolling sds {k * stiffness:.6g} {g * damping:.6g} {mu:.6g}"
        out, n = _SDS.subn(one, text)
        if not n:
            raise SystemExit("the deck has no rolling sds to change")
        return out
    return edit


def twisting(text: str, model) -> str:
    out, n = _SDS.subn(lambda m: m.group(0) + " twisting marshall", text)
    if not n:
        raise SystemExit("the deck has no rolling sds to add twisting after")
    return out


_MINDLIN = re.compile(r"tangential mindlin (\S+)")


def linear_tangential(text: str, model) -> str:
    """Mindlin's tangential spring (k_t = 8G*·a, stiffening with the contact radius a) swapped
    for a linear one of fixed stiffness, Mindlin's at a = √(R*·δ) for an overlap δ of 1 % of
    R*: the mean grain pair's R* between grains, the mean grain's on a wall. Damping ratio and
    friction cap as rendered."""
    r = model.psd.d_mean_volume / 2

    def line(m: re.Match) -> str:
        r_eff = r / 2 if m.group(0).startswith("pair_coeff") else r
        return _MINDLIN.sub(lambda t: f"tangential linear_history "
                            f"{float(t.group(1)) * 0.1 * r_eff:.6g}", m.group(0))
    out, n = re.subn(r"^(pair_coeff|fix) .*tangential mindlin .*$", line, text, flags=re.M)
    if not n:
        raise SystemExit("the deck has no tangential mindlin to replace")
    return out


def cdt(text: str, model) -> str:
    out, n = re.subn(r"rolling_friction epsd2", "rolling_friction cdt", text)
    if not n:
        raise SystemExit("the deck has no rolling_friction epsd2 to replace")
    return out


VARIANTS = {
    "as-rendered": ("any", Lever("as-rendered", "as rendered")),
    "kroll0.1": ("lammps", Lever("kroll0.1", "rolling spring ×0.1",
                                 deck=rolling_spring(0.1, math.sqrt(0.1)))),
    "kroll10": ("lammps", Lever("kroll10", "rolling spring ×10",
                                deck=rolling_spring(10.0, math.sqrt(10.0)))),
    "rolldamp0": ("lammps", Lever("rolldamp0", "rolling spring undamped",
                                  deck=rolling_spring(1.0, 0.0))),
    "twist": ("lammps", Lever("twist", "twisting marshall", deck=twisting)),
    "linear-tangential": ("lammps", Lever("linear-tangential", "linear tangential spring",
                                          deck=linear_tangential)),
    "G4": ("any", Lever("G4", "model modulus × 4",
                        case=lambda c: replace(c, fidelity=replace(
                            c.fidelity, shear_modulus=4 * c.fidelity.shear_modulus)))),
    "absolute": ("lammps", Lever("absolute", "rolling against each grain's own spin (pp)",
                                 case=lambda c: replace(c, rolling="own-spin"))),
    "cdt": ("liggghts", Lever("cdt", "rolling_friction cdt", deck=cdt)),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--engine", default="lammps")
    ap.add_argument("--engine-path", default=None)
    ap.add_argument("--fidelity", default="ci")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--mixes", default="all")
    ap.add_argument("--variants", default=None,
                    help="comma-separated (default: every variant the engine takes)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    names = [v for v, (eng, _) in VARIANTS.items() if eng in ("any", args.engine)] \
        if args.variants is None else args.variants.split(",")
    for v in names:
        if v not in VARIANTS or VARIANTS[v][0] not in ("any", args.engine):
            raise SystemExit(f"no variant {v!r} for {args.engine}: choose from "
                             + ", ".join(k for k, (e, _) in VARIANTS.items()
                                         if e in ("any", args.engine)))
    mixes = list(load_mixes()) if args.mixes == "all" else args.mixes.split(",")
    mats = load_materials()
    profile = detect(args.engine, args.engine_path)
    scene = load_scene("slump")
    fidelity = load_preset(args.fidelity)
    cases = {m: Case(load_mix(m), scene, fidelity, profile, mats["glass"], mats["steel"],
                     load_psd(), seed=args.seed) for m in mixes}
    # Variant by variant, so the runs side by side are of two mixes, never one mix's
    # calibration asked twice at once.
    todo = [(v, m) for v in names for m in mixes]
    with ThreadPoolExecutor(args.jobs) as pool:
        done = dict(zip(todo, pool.map(
            lambda vm: run_variant(cases[vm[1]], VARIANTS[vm[0]][1],
                                   args.out / vm[0] / vm[1]), todo)))
    print(f"{profile.describe()}, slump, fidelity {args.fidelity}, seed {args.seed}; "
          f"slump / slump flow in mm\n")
    print("| variant | " + " | ".join(mixes) + " | engine s |")
    print("|---|" + "---|" * (len(mixes) + 1))
    refused = {(v, m): why for (v, m), r in done.items() if (why := refusal(r))}
    for v in names:
        cells = [f"{1e3 * done[v, m]['slump']:.0f} / {1e3 * done[v, m]['slump_flow']:.0f}"
                 + (" *" if (v, m) in refused else "") for m in mixes]
        wall = sum(done[v, m]["wall"] for m in mixes)
        print(f"| {VARIANTS[v][1].what} | " + " | ".join(cells) + f" | {wall:.0f} |")
    if refused:
        # As `dem-run validate` does: a refused answer is shown, not compared.
        print("\n* refused by the package's checks, left out of the statistics below: "
              + "; ".join(f"{VARIANTS[v][1].what} {m}: {why}" for (v, m), why in refused.items()))
    print("\nagainst the measured mixes (mean absolute deviation, bias, rank correlation, "
          "range ratio):\n")
    print("| variant | quantity | mixes | deviation | bias | rank | range ratio |")
    print("|---|---|---|---|---|---|---|")
    for v in names:
        stats = statistics(compare({m: done[v, m] for m in mixes if (v, m) not in refused},
                                   scene))
        for _, s in stats.iterrows():
            print(f"| {VARIANTS[v][1].what} | {s['quantity']} | {s['mixes']} | "
                  f"{100 * s['mean_abs_deviation']:.1f} % | {100 * s['mean_deviation']:+.1f} % "
                  f"| {s['rank_correlation']:.2f} | {s['range_ratio']:.2f} |")


if __name__ == "__main__":
    main()
