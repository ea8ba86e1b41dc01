"""Each speed lever of a slump run on its own, then together, against the deck before them.

A lever changes the case (MPI ranks, the timestep fraction, a scene parameter, the sector
modelled) or the rendered deck (neighbour-list settings), never the contact model. "base"
is the deck before the levers (BEFORE), "preset" the preset as it stands; levers joined by
"+" apply together, on "base". Every variant runs the same mix, seed and fidelity on the
same engine, one after the other, in DIR/<lever>/; a variant whose result.json exists is
read back instead of run again, so the script resumes after a kill (state the conditions:
the machine's load decides the wall times). It prints per variant the engine's wall time,
its ratio to the first variant's, the time per stage, slump, slump flow and the largest
difference of the slump-flow curve from the first variant's, then each stage's split by
part of a step (the engine's own timing, benchmarks/stage_profile.py).

    python benchmarks/real_levers.py --out DIR [--mix B1] [--fidelity real] [--np 2]
        [--levers base,dt,skin,multi,insert,dt+insert,preset,preset+quarter]
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import pandas as pd

sys.path.insert(0, str(Path(__file__).parent))
from stage_profile import PARTS, profile  # noqa: E402

from dem_orch.case import Case  # noqa: E402
from dem_orch.dumps import read_frames  # noqa: E402
from dem_orch.engines import detect  # noqa: E402
from dem_orch.engines.base import stage_marker  # noqa: E402
from dem_orch.execute import run_engine  # noqa: E402
from dem_orch.fidelity import load_preset  # noqa: E402
from dem_orch.mixes import load_materials, load_mix, load_psd  # noqa: E402
from dem_orch.physics import G_EARTH  # noqa: E402
from dem_orch.run import calibrate_case  # noqa: E402
from dem_orch.scenes import load_scene  # noqa: E402
from dem_orch.stability import MAX_OVERLAP_FRACTION, max_overlap_fraction  # noqa: E402
from dem_orch.tradeoff import curve_deviation  # noqa: E402


@dataclass(frozen=True)
class Lever:
    """``case`` maps the baseline case to the lever's; ``deck`` maps (deck text, model) to
    the deck run."""

    name: str
    what: str
    case: Callable[[Case], Case] = lambda c: c
    deck: Callable[[str, object], str] = lambda text, model: text
    parts: tuple[str, ...] = field(default=())


def _neighbor(text: str, line: str) -> str:
    return re.sub(r"^neighbor\s+.*$", line, text, flags=re.M)


def skin(fraction: float) -> Callable[[str, object], str]:
    """The neighbour skin as ``fraction`` of the smallest diameter (the package: 0.5)."""
    return lambda text, model: _neighbor(
        text, f"neighbor        {fraction * 2 * model.r_min:.6g} bin")


def multi(text: str, model) -> str:
    """Neighbour lists by size collection: grains binned by radius into the size classes'
    intervals, each pair searched in the bins of its own collections (LAMMPS ≥ May 2021)."""
    # A collection's bound is on each grain's own cutoff (LAMMPS: its diameter plus, with
    # JKR, the pull-off distance beyond contact): two collections, the smaller half of the
    # classes and the rest, with room for the pull-off distance.
    diameters = sorted(model.psd.diameters)
    cut = diameters[len(diameters) // 2 - 1]
    line = (f"neighbor        {model.skin:.6g} multi\n"
            f"neigh_modify    collection/interval 2 {1.2 * cut:.6g} {1.2 * diameters[-1]:.6g}")
    return _neighbor(text, line)


def check_every(safety: float) -> Callable[[str, object], str]:
    """Neighbour lists checked every N steps, not every step: N the most steps in which the
    fastest grain (the fill's fall from its drop height) moves less than half the skin,
    divided by ``safety``. Between checks each rank skips the global reduction that decides
    whether any grain moved that far."""
    def deck(text: str, model) -> str:
        v = math.sqrt(2 * G_EARTH * model.case.scene.drop_height(model))
        n = max(1, int(model.skin / 2 / (v * model.dt) / safety))
        return re.sub(r"^neigh_modify\s+delay 0 every 1 check yes$",
                      f"neigh_modify    delay 0 every {n} check yes", text, flags=re.M)
    return deck


def scene(**changes) -> Callable[[Case], Case]:
    return lambda c: replace(c, scene=replace(c.scene, **changes))


def dt(fraction: float) -> Callable[[Case], Case]:
    return lambda c: replace(c, fidelity=c.fidelity.replace(name=f"{c.fidelity.name}+",
                                                            dt_fraction=fraction))


def sector(degrees: float) -> Callable[[Case], Case]:
    """The cone's sector of ``degrees`` between mirror planes (``Fidelity.sector``)."""
    return lambda c: replace(c, fidelity=c.fidelity.replace(
        name=f"{c.fidelity.name}+sector{degrees:g}", sector=degrees))


def ranks(n: int) -> Callable[[Case], Case]:
    return lambda c: replace(c, processes=n)


def chain(*fs):
    def run(x, *rest):
        for f in fs:
            x = f(x, *rest)
        return x
    return run


#: The deck before the levers, whatever the preset says now: the real preset's timestep of
#: 2026-12 (0.3 T_R) and the fill placed at a solid fraction of 0.30.
BEFORE = {"dt_fraction": 0.3, "insert_packing": 0.30}


def before(c: Case) -> Case:
    return replace(c, fidelity=c.fidelity.replace(dt_fraction=BEFORE["dt_fraction"]),
                   scene=replace(c.scene, insert_packing=BEFORE["insert_packing"]))


LEVERS = {
    "base": Lever("base", "before: dt 0.3 T_R, fill placed at 0.30"),
    "preset": Lever("preset", "the preset as it is now"),
    "serial": Lever("serial", "one rank", case=ranks(1)),
    "dt": Lever("dt", "timestep 0.45 T_R", case=dt(0.45)),
    "skin": Lever("skin", "skin 0.25 d_min", deck=skin(0.25)),
    "multi": Lever("multi", "neighbour lists by size collection", deck=multi),
    "every": Lever("every", "neighbour lists checked every N steps (fall within skin / 4)",
                   deck=check_every(2.0)),
    "insert": Lever("insert", "fill placed at 0.40 solid fraction",
                    case=scene(insert_packing=0.40)),
    "half": Lever("half", "half the cone, one mirror plane", case=sector(180.0)),
    "quarter": Lever("quarter", "a quarter of the cone, two mirror planes",
                     case=sector(90.0)),
}


def answer_cells(result: dict, directory: Path, ref_curve: pd.DataFrame) -> str:
    """A variant's slump, slump flow (mm), t500 (s) and the largest difference of its
    slump-flow curve from ``ref_curve`` (mm), as the cells of a Markdown row."""
    dev = curve_deviation(pd.read_csv(directory / "curve.csv"), ref_curve, "slump_flow")
    t500 = "—" if result["t500"] is None else f"{result['t500']:.2f}"
    return (f"{1e3 * result['slump']:.0f} | {1e3 * result['slump_flow']:.0f} | {t500} | "
            f"{1e3 * dev:.0f}")


def checks(case: Case, metrics: dict, frames) -> dict:
    """What the package's own checks say of a run's frames (from the lift on) and of its
    metrics: the largest overlap (``dem_orch.stability``; refused above its limit) and the
    scene's caveats (a fill that arched)."""
    return {"max_overlap": max(map(max_overlap_fraction, frames)),
            "caveats": case.scene.caveats(metrics)}


def refusal(result: dict) -> str | None:
    """Why the package would refuse the run's answer, or None."""
    if result["max_overlap"] > MAX_OVERLAP_FRACTION:
        return f"max overlap {result['max_overlap']:.1%} of R"
    return "; ".join(result["caveats"]) or None


def run_variant(base: Case, lever: Lever, directory: Path) -> dict:
    result_file = directory / "result.json"
    case = lever.case(base)
    if result_file.exists():
        result = json.loads(result_file.read_text())
        if "max_overlap" not in result:
            # A result from before the checks were recorded: checked from its frames now.
            model = case.resolve()
            frames = list(read_frames(directory / "frames.dump"))
            _, metrics = case.scene.analysis(model, case.scene.plan(model)).run(
                ((f.step - frames[0].step) * model.dt, f) for f in frames)
            result |= checks(case, metrics, frames)
            result_file.write_text(json.dumps(result, indent=1))
        return result
    model = case.resolve()
    plan = case.scene.plan(model)
    inputs = {k: v["input"] for k, v in calibrate_case(case, model).items()}
    deck = case.template.render(plan, model, inputs)
    directory.mkdir(parents=True, exist_ok=True)
    for name, content in deck.files.items():
        (directory / name).write_text(content)
    path = directory / "slump.in"
    path.write_text(lever.deck(deck.text, model))
    out, wall = run_engine(case.profile, path, processes=case.processes)
    starts = {s: step for kind, s, step in filter(None, map(stage_marker, out.splitlines()))
              if kind == "start"}
    lift = starts["lift"]
    frames = [f for f in read_frames(directory / "frames.dump") if f.step >= lift]
    curve, metrics = case.scene.analysis(model, plan).run(
        ((f.step - lift) * model.dt, f) for f in frames)
    curve.to_csv(directory / "curve.csv", index=False)
    stages = {k: dict(v) for k, v in profile(directory / case.template.LOG).items()}
    result = {"lever": lever.name, "what": lever.what, "wall": wall,
              "particles": len(plan.packing.radii), "processes": case.processes,
              "dt": model.dt, "slump": metrics["slump"], "slump_flow": metrics["slump_flow"],
              "t500": metrics.get("t500"), "stages": stages} | checks(case, metrics, frames)
    result_file.write_text(json.dumps(result, indent=1))
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--mix", default="B1")
    ap.add_argument("--fidelity", default="real")
    ap.add_argument("--np", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--levers", default="base,dt,skin,multi,insert")
    args = ap.parse_args()
    mats = load_materials()
    profile_ = detect("lammps")
    base = Case(load_mix(args.mix), load_scene("slump"), load_preset(args.fidelity), profile_,
                mats["glass"], mats["steel"], load_psd(), seed=args.seed, processes=args.np)
    names = args.levers.split(",")
    results = {}
    for name in names:
        levers = [LEVERS[n] for n in name.split("+")]
        # Every lever but the preset itself is applied to the deck before the levers.
        start = [] if "preset" in name.split("+") else [before]
        lever = Lever(name, " + ".join(lv.what for lv in levers),
                      case=chain(*start, *(lv.case for lv in levers)),
                      deck=chain(*(lv.deck for lv in levers)))
        results[name] = run_variant(base, lever, args.out / name)
        print(f"{name}: {results[name]['wall']:.0f} s", flush=True)
    ref = results[names[0]]
    ref_curve = pd.read_csv(args.out / names[0] / "curve.csv")
    print(f"\n{profile_.describe()}, mix {args.mix}, fidelity {args.fidelity}, seed {args.seed};"
          f" baseline: {names[0]}\n")
    print("| lever | ranks | grains | engine s | × | fill s | strike s | lift s | slump mm |"
          " slump flow mm | t500 s | max Δ curve mm |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in results.items():
        st = r["stages"]
        print(f"| {r['what']} | {r['processes']} | {r['particles']:,} | {r['wall']:.0f} | "
              f"{ref['wall'] / r['wall']:.2f} | "
              + " | ".join(f"{st.get(s, {}).get('seconds', 0):.0f}"
                           for s in ("fill", "strike", "lift"))
              + f" | {answer_cells(r, args.out / name, ref_curve)} |")
    print("\nper part of a step (share of each stage's engine seconds):\n")
    print("| lever | stage | steps | engine s | µs / particle-step | "
          + " | ".join(PARTS) + " |")
    print("|---|---|---|---|---|" + "---|" * len(PARTS))
    for name, r in results.items():
        for stage, s in r["stages"].items():
            if not s.get("steps"):
                continue
            share = " | ".join(f"{100 * s.get(p, 0) / s['seconds']:.0f} %" for p in PARTS)
            rate = 1e6 * s["seconds"] * r["processes"] / s["particle_steps"]
            print(f"| {name} | {stage} | {int(s['steps']):,} | {s['seconds']:.0f} | "
                  f"{rate:.2f} | {share} |")


if __name__ == "__main__":
    main()
