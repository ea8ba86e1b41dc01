"""What an engine start costs, with Open MPI's singleton defaults and with
``dem_orch.engines.profiles.SINGLETON_ENV``, in one invocation on the same machine.

For each engine build found (or the ones named): the median wall time of starting the engine
on an empty deck, and the wall time of calibrating one mix's pp and pw contacts from an empty
cache (every trial a fresh engine start), both ways. Prints the ratios, the trials taken and
that both ways calibrate to the same inputs (the settings change nothing but the start-up).

    python benchmarks/engine_start.py [--mix B1] [--scene slump] [--fidelity ci] [--starts 10]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import tempfile
import time
from unittest import mock

from dem_orch.case import Case
from dem_orch.engines import find_engines, profiles, template
from dem_orch.engines.profiles import probe
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_psd
from dem_orch.run import calibrate_case
from dem_orch.scenes import load_scene


def start_time(profile, starts: int) -> float:
    """Median wall time (s) of the engine reading an empty deck from a file and exiting."""
    with tempfile.TemporaryDirectory() as tmp:
        deck = os.path.join(tmp, "empty.in")
        open(deck, "w").close()
        cmd = template(profile.engine).command(profile, deck, "log.none")
        times = []
        for _ in range(starts):
            t0 = time.perf_counter()
            subprocess.run(cmd, cwd=tmp, env=profiles.engine_environment(1),
                           stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, check=True)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def calibration(case: Case) -> tuple[float, dict]:
    """Wall time (s) of calibrating the case from an empty cache, and its result."""
    with tempfile.TemporaryDirectory() as tmp, mock.patch.dict(os.environ,
                                                                XDG_CACHE_HOME=tmp):
        t0 = time.perf_counter()
        cal = calibrate_case(case)
        return time.perf_counter() - t0, cal


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mix", default="B1")
    ap.add_argument("--scene", default="slump")
    ap.add_argument("--fidelity", default="ci")
    ap.add_argument("--starts", type=int, default=10)
    ap.add_argument("--engines", default="lammps,liggghts")
    args = ap.parse_args()
    mats = load_materials()
    singleton = dict(profiles.SINGLETON_ENV)
    print(f"mix {args.mix}, scene {args.scene}, fidelity {args.fidelity}; "
          f"'defaults': Open MPI's, 'singleton': {singleton}")
    for engine in args.engines.split(","):
        for exe in find_engines(engine):
            profile = probe(engine, exe)
            case = Case(load_mix(args.mix), load_scene(args.scene),
                        load_preset(args.fidelity, args.scene), profile, mats["glass"],
                        mats["steel"], load_psd())
            got = {}
            for label, env in (("defaults", {}), ("singleton", singleton)):
                profiles.SINGLETON_ENV = env
                got[label] = (start_time(profile, args.starts), *calibration(case))
            profiles.SINGLETON_ENV = singleton
            (s0, c0, cal0), (s1, c1, cal1) = got["defaults"], got["singleton"]
            same = all(cal0[k]["input"] == cal1[k]["input"] for k in cal0)
            trials = "+".join(str(cal1[k]["runs"]) for k in ("pp", "pw"))
            print(f"{profile.describe()}\n  start    defaults {s0:6.3f} s  singleton {s1:6.3f} s"
                  f"  ratio {s0 / s1:5.2f}x\n  calibrate defaults {c0:6.1f} s  singleton "
                  f"{c1:6.1f} s  ratio {c0 / c1:5.2f}x  ({trials} trials; same inputs: "
                  f"{'yes' if same else 'NO'})")


if __name__ == "__main__":
    main()
