"""What each part of the contact model costs per step, on a heap in mid-flow.

Resumes a finished slump run (a directory of benchmarks/real_levers.py, which keeps its
restart files) from one restart of its lift stage, with the run's own deck, and runs a fixed
number of steps, once as rendered and once per variant that drops or swaps one part of the
model: JKR cohesion (Hertz without adhesion, or DMT's adhesion at the same pull-off force),
the rolling resistance, Tsuji's damping (viscoelastic), Mindlin's tangential history (a
linear one), and the walls; and, last, the whole grain contact swapped for the engine's
granular benchmark's law, once in the general ``granular`` style and once in the
benchmark's own ``gran/hooke/history`` (the same law in both, so their ratio is the general
style's price). The variants change the physics: they measure the price of each part, not a
lever. Every variant runs alone, one after the other; prints the engine's seconds and its
Pair and Modify shares, and µs per pair of grains in the neighbour list per step.

    python benchmarks/contact_cost.py RUN_DIR [--mix B1] [--fidelity ci] [--steps 3000]
"""

from __future__ import annotations

import argparse
import math
import re
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from stage_profile import profile  # noqa: E402

from dem_orch import physics as ph  # noqa: E402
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


def dmt(text: str) -> str:
    """JKR swapped for DMT at the same pull-off force: LAMMPS' JKR pulls off at 3πγR*, its DMT
    at 4πγR*, so γ × 3/4. The damping input stays JKR's calibrated one."""
    def swap(m: re.Match) -> str:
        return f"{m.group(1)}dmt {m.group(2)} {0.75 * float(m.group(3)):g}"
    return re.sub(r"^(pair_coeff\s+\S+\s+\S+\s+)jkr (\S+ \S+ \S+) (\S+)", swap, text,
                  flags=re.M)


def no_walls(text: str) -> str:
    """Only the plate stays: the cone is unfixed as the resumed lift starts."""
    return re.sub(r"^(fix\s+(cone|funnel|collar)\s+all wall/gran/region.*)$",
                  r"\1\nunfix           \2", text, flags=re.M)


def chute(style: str, r: float, density: float, e: float = 0.3):
    """The deck's grain contact swapped for the engine benchmark's model: a linear spring,
    velocity damping and a linear tangential history, no adhesion, no rolling resistance, in
    the general ``granular`` style or the specialised ``gran/hooke/history``. The two are the
    same law term by term (an oblique two-grain collision ends within 0.04 % in its normal
    and 0.3 % in its tangential velocity in the two codes, the friction cap's details), so
    their ratio is the general style's own price. kn is Hertz's stiffness (the deck's E and
    ν) at an overlap of 1 % of R* for two grains of radius r (m); the damping gives
    restitution e for that pair."""
    def change(text: str) -> str:
        coeff = re.search(r"^pair_coeff\s+\* \* \S+ (\S+) \S+ (\S+).*$", text, flags=re.M)
        e_eff = ph.effective_modulus(float(coeff.group(1)), float(coeff.group(2)))
        r_eff = ph.effective_radius(r, r)
        # Hertz's secant stiffness F/δ = (4/3)E*√(R*δ) at δ = 0.01 R*
        kn = 4 / 3 * e_eff * math.sqrt(r_eff * 0.01 * r_eff)
        m = ph.sphere_mass(r, density)
        m_eff = ph.effective_mass(m, m)
        gamma_n = 2 * math.sqrt(kn / m_eff) * abs(ph.tsuji_beta(e))
        kt, mu = 2 / 7 * kn, float(re.search(r"tangential mindlin \S+ \S+ (\S+)",
                                             coeff.group(0)).group(1))
        if style == "granular":
            new = (f"pair_style      granular\npair_coeff      * * hooke {kn:g} {gamma_n:g} "
                   f"tangential linear_history {kt:g} 0.5 {mu:g} damping mass_velocity")
        else:
            new = (f"pair_style      gran/hooke/history {kn:g} {kt:g} {gamma_n:g} "
                   f"{0.5 * gamma_n:g} {mu:g} 1\npair_coeff      * *")
        return text[:coeff.start()] + new + text[coeff.end():]
    return change


VARIANTS = {
    "as rendered": lambda t: t,
    "Hertz, no JKR adhesion": hertz,
    "DMT adhesion at JKR's pull-off force": dmt,
    "no rolling resistance": no_rolling,
    "viscoelastic damping": lambda t: _pair(t, "damping tsuji", "damping viscoelastic"),
    "linear tangential history": lambda t: _pair(t, "tangential mindlin",
                                                 "tangential linear_history"),
    "no cone wall": no_walls,
}
CHUTE = ("the benchmark's law in `granular`", "the benchmark's law in `gran/hooke/history`")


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
    r = model.psd.d_mean_volume / 2
    variants = dict(VARIANTS)
    variants[CHUTE[0]] = chute("granular", r, case.glass.density)
    variants[CHUTE[1]] = chute("gran/hooke/history", r, case.glass.density)
    for name, change in variants.items():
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
