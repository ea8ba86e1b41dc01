"""How the grains of every size rebound on each LAMMPS build: the head-on collisions of the
calibration, run for the smallest grain, the reference (the volume-mean grain the damping
is calibrated on) and the largest, each with itself (pp) and on the steel (pw), at three
impact speeds, once with the one calibrated damping input and once with the input the deck
gives that size class (``engines.lammps.class_contacts``; the same on a build whose damping
does not depend on size).

    python benchmarks/class_rebound.py [--lmp PATH ...] [--mix B1] [--fidelity default]
        [--speeds 0.25,0.5,1.0]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

from dem_orch.calibration import measure_restitution
from dem_orch.case import Case
from dem_orch.engines import detect, lammps
from dem_orch.engines.profiles import find_engines
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.run import calibrate_case, calibration_conditions
from dem_orch.scenes import load_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lmp", action="append", default=None,
                    help="a LAMMPS executable (repeatable; default: every build found)")
    ap.add_argument("--mix", default="B1")
    ap.add_argument("--fidelity", default="default")
    ap.add_argument("--speeds", default="0.25,0.5,1.0", help="impact speeds, m/s")
    args = ap.parse_args()
    mats = load_materials()
    speeds = [float(v) for v in args.speeds.split(",")]
    print(f"{'build':20s} kind  radius mm  speed m/s  one input  per class")
    for path in args.lmp or find_engines("lammps"):
        profile = detect("lammps", path)
        case = Case(load_mix(args.mix), load_scene("slump"), load_preset(args.fidelity),
                    profile, mats["glass"], mats["steel"], load_psd())
        model = case.resolve()
        cond = calibration_conditions(case, model)
        inputs = {k: v["input"] for k, v in calibrate_case(case, model).items()}
        pair = case.template.contacts(model, inputs)
        psd = model.psd
        radii = [psd.d_min / 2, psd.d_mean_volume / 2, psd.d_max / 2]
        classes = lammps.class_contacts(pair, radii, model)
        for kind in ("pp", "pw"):
            for k, r in enumerate(radii):
                own = pair[kind] if classes is None else (
                    classes.pp[k][k] if kind == "pp" else classes.pw[k])
                for v in speeds:
                    at = replace(cond, radius=r, speed=v)
                    one = measure_restitution(profile, kind, pair[kind], at)
                    per = measure_restitution(profile, kind, own, at)
                    print(f"{profile.key:20s} {kind:4s} {r * 1e3:9.2f} {v:10.2f} {one:10.3f} "
                          f"{per:10.3f}", flush=True)


if __name__ == "__main__":
    main()
