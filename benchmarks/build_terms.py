"""Term by term, where the two LAMMPS builds part: the package's contacts for one mix and
fidelity on both builds, each probe of ``dem_orch.probes`` run on each, every step's force
and torque compared.

Both builds get the same damping (viscoelastic, with the 2025 build's calibrated inputs) and
the same wall law (``--wall``); the decks differ only in the wall modulus each build needs
typed in for the same contact stiffness. For every probe and quantity the script prints the
largest value on each build and the largest difference, and where a build's force stops being
a number; for the wall slides it prints the tangential force's plateau over μ|F_n|, and
(|F_n| + 2 F_pulloff)/|F_n|, the cap the 2025 build's source gives every cohesive contact.

    python benchmarks/build_terms.py --lmp-2025 PATH [--lmp-2021 PATH] [--mix B1]
        [--fidelity ci] [--wall dmt] [--probes pair-normal,...] [--weights 10]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from dem_orch import physics as ph
from dem_orch import probes
from dem_orch.case import Case
from dem_orch.engines import detect
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.run import calibrate_case
from dem_orch.scenes import load_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lmp-2025", required=True, help="the 2025 build's lmp")
    ap.add_argument("--lmp-2021", default=None, help="the 2021 build's lmp (default: on PATH)")
    ap.add_argument("--mix", default="B1")
    ap.add_argument("--fidelity", default="ci")
    ap.add_argument("--wall", default="dmt", choices=("dmt", "jkr"))
    ap.add_argument("--probes", default=",".join(probes.PROBES))
    ap.add_argument("--weights", type=float, default=probes.LOAD,
                    help="mean-grain weights pressing the probed contacts")
    args = ap.parse_args()
    mats = load_materials()
    builds = {"2021": detect("lammps", args.lmp_2021), "2025": detect("lammps", args.lmp_2025)}
    cases = {b: Case(load_mix(args.mix), load_scene("slump"), load_preset(args.fidelity),
                     probes.same_model(p, args.wall), mats["glass"], mats["steel"], load_psd())
             for b, p in builds.items()}
    model = cases["2025"].resolve()
    inputs = {k: v["input"] for k, v in calibrate_case(cases["2025"], model).items()}
    contacts = {b: c.template.contacts(c.resolve(), inputs) for b, c in cases.items()}
    pp, pw = contacts["2025"]["pp"], contacts["2025"]["pw"]
    g = probes.geometry(model, pp, pw, args.weights)
    po_pw = ph.pulloff_force(cases["2025"].mix.gamma, g.r_mean, "study")
    print(f"mix {args.mix}, fidelity {args.fidelity}; grains {2e3 * g.r_small:.2f} and "
          f"{2e3 * g.r_mean:.2f} mm, overlaps {1e6 * g.overlap_pp:.2f} µm (pair) and "
          f"{1e6 * g.overlap_pw:.2f} µm (wall) under {args.weights:g} weights; walls {args.wall}; "
          f"viscoelastic damping, inputs {inputs['pp']:.7g} / {inputs['pw']:.7g}\n")
    print("| probe | quantity | max, 2021 | max, 2025 | max difference | of the max |")
    print("|---|---|---|---|---|---|")
    caps = {}
    for name in args.probes.split(","):
        data = {}
        for b in builds:
            deck = probes.render(name, g, contacts[b]["pp"], contacts[b]["pw"])
            data[b] = probes.run(builds[b], deck)
        a, b = data["2021"], data["2025"]
        n = min(len(a), len(b))
        for j, q in enumerate(probes.COLUMNS):
            x, y = np.abs(a[:n, j]), np.abs(b[:n, j])
            bad = {k: int(np.argmax(np.isnan(d[:n, j]))) for k, d in data.items()
                   if np.isnan(d[:n, j]).any()}
            top = np.nanmax(np.concatenate([x, y, [0.0]]))
            if top == 0 and not bad:
                continue   # a quantity this probe does not load
            diff = np.nanmax(np.concatenate([np.abs(a[:n, j] - b[:n, j]), [0.0]]))
            note = "; ".join(f"{k}: not a number from step {s}" for k, s in bad.items())
            share = f"{diff / top:.1%}" if top else "—"
            print(f"| {name} | {q} | {np.nanmax(x, initial=0):.4g} | "
                  f"{np.nanmax(y, initial=0):.4g} | {diff:.3g} | "
                  f"{share}{' (' + note + ')' if note else ''} |")
        if name.endswith("slide") and not name.startswith("pair"):
            plateaus = {k: probes.slide_plateau(d) for k, d in data.items()}
            caps[name] = {k: ft / (pw.mu_s * fn) for k, (ft, fn) in plateaus.items()}
            caps[name]["load"] = plateaus["2025"][1]
    if caps:
        print("\n| probe | plateau ÷ μ·abs(F_n), 2021 | 2025 | abs(F_n), N |"
              " (abs(F_n) + 2 F_pulloff) ÷ abs(F_n) |")
        print("|---|---|---|---|---|")
        for name, c in caps.items():
            print(f"| {name} | {c['2021']:.4f} | {c['2025']:.4f} | {c['load']:.4g} | "
                  f"{(c['load'] + 2 * po_pw) / c['load']:.4f} |")


if __name__ == "__main__":
    sys.exit(main())
