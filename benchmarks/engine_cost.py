"""Engine cost and orchestration overhead, measured in one fresh run per engine build.

For each engine found (or the ones named), runs one slump case from scratch in a temporary
directory and prints: engine µs per particle-step (engine wall time over the sum of grains ×
steps read from the thermo rows, so the fuller fill stage counts at its own size), and the
orchestration overhead: (total wall time − engine wall time) / total wall time, where the
total covers calibration lookup, packing, deck rendering, dump parsing, metrics and plots.
Before the timed run the case's grain placement and contact calibrations are made, or read
back, into their caches, so that the overhead is that of a scene and seed's second run on:
a first run also places the grains and calibrates, once per machine.

    python benchmarks/engine_cost.py [--scene slump] [--fidelity default] [--mix B1]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from dem_orch.engines import find_engines, template
from dem_orch.engines.profiles import probe
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.case import Case
from dem_orch.run import calibrate_case, run_case
from dem_orch.scenes import load_scene


def particle_steps(log: Path, engine: str) -> int:
    """Σ grains × steps over the thermo rows (step, time, atoms, ke, vrms) of a run's log."""
    tpl = template(engine)
    rows = [(r[0], int(r[2])) for r in map(tpl.thermo_row,
                                           log.read_text(errors="replace").splitlines()) if r]
    return sum((s1 - s0) * n0 for (s0, n0), (s1, _) in zip(rows, rows[1:]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="slump")
    ap.add_argument("--fidelity", default="default")
    ap.add_argument("--mix", default="B1")
    ap.add_argument("--engines", default="lammps,liggghts")
    args = ap.parse_args()
    mats = load_materials()
    print(f"scene {args.scene}, fidelity {args.fidelity}, mix {args.mix}")
    print(f"{'build':<48}{'grains':>7}{'wall s':>8}{'engine s':>9}{'µs/p-step':>10}"
          f"{'overhead':>9}")
    for engine in args.engines.split(","):
        for exe in find_engines(engine):
            profile = probe(engine, exe)
            case = Case(load_mix(args.mix), load_scene(args.scene), load_preset(args.fidelity),
                        profile, mats["glass"], mats["steel"], load_psd())
            model = case.resolve()
            case.scene.plan(model)
            calibrate_case(case, model)
            with tempfile.TemporaryDirectory() as tmp:
                m = run_case(case, Path(tmp), progress=False)
                log = Path(m["run_dir"]) / template(engine).LOG
                us = 1e6 * m["engine_time"] / particle_steps(log, engine)
            overhead = 1 - m["engine_time"] / m["wall_time"]
            print(f"{profile.describe()[:47]:<48}{m['particles']:7d}{m['wall_time']:8.1f}"
                  f"{m['engine_time']:9.1f}{us:10.3f}{overhead:9.1%}")


if __name__ == "__main__":
    main()
