"""Nine mixes on their own fills against the same mixes on one mix's fill, on one machine.

Every case is an ordinary cached run under --out (so the script resumes, and a second call
costs nothing): first each mix filled with its own contacts, then each on the fill of
--fill-from re-settled with its own. Prints per mix the engine time of both, slump and
slump flow of both and their differences, and the totals; the differences are set against
the seed scatter of the scene and preset (cases/goldens/scatter-*), the scatter two
packings of one size distribution have anyway.

    python benchmarks/shared_fill.py --out DIR [--scene slump] [--preset ci] [--fill-from B1]
        [--mixes all] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from dem_orch.batch import run_batch
from dem_orch.case import Case
from dem_orch.engines import detect
from dem_orch.fidelity import load_preset
from dem_orch.mixes import load_materials, load_mix, load_mixes, load_psd
from dem_orch.paths import CASES
from dem_orch.scenes import load_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--scene", default="slump")
    ap.add_argument("--preset", default="ci")
    ap.add_argument("--fill-from", default="B1")
    ap.add_argument("--mixes", default="all")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    names = list(load_mixes()) if args.mixes == "all" else args.mixes.split(",")
    mats = load_materials()
    profile = detect("lammps")
    base = Case(load_mix(names[0]), load_scene(args.scene),
                load_preset(args.preset, args.scene), profile, mats["glass"], mats["steel"],
                load_psd())
    own = [replace(base, mix=load_mix(n)) for n in names]
    fill = load_mix(args.fill_from)
    shared = [replace(c, fill_mix=fill) for c in own if c.mix.name != fill.name]
    results = {}
    for label, cases in (("own", own), ("shared", shared)):
        for o in run_batch(cases, args.out, jobs=args.jobs, desc=label):
            if o.error:
                raise SystemExit(f"{o.case.mix.name} ({label}): {o.error}")
            results[(label, o.case.mix.name)] = o.metrics
    scatter_file = CASES / "goldens" / f"scatter-{args.scene}-{args.preset}-{profile.key}.json"
    sd = json.loads(scatter_file.read_text())["sd"] if scatter_file.exists() else {}
    print(f"{profile.describe()}, scene {args.scene}, preset {args.preset}, fill from "
          f"{args.fill_from}; engine s of each run, lengths mm\n")
    print("| mix | engine s own | engine s shared | × | slump own | slump shared | Δ |"
          " slump flow own | slump flow shared | Δ |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    tot = [0.0, 0.0]
    dev = {"slump": [], "slump_flow": []}
    for n in names:
        a = results[("own", n)]
        b = results.get(("shared", n), a)
        tot[0] += a["engine_time"]
        tot[1] += b["engine_time"] if n != fill.name else a["engine_time"]
        cells = [n, f"{a['engine_time']:.0f}",
                 "(the fill)" if n == fill.name else f"{b['engine_time']:.0f}",
                 "—" if n == fill.name else f"{a['engine_time'] / b['engine_time']:.2f}"]
        for k in ("slump", "slump_flow"):
            d = 1e3 * (b[k] - a[k])
            if n != fill.name:
                dev[k].append(d)
            cells += [f"{1e3 * a[k]:.0f}", f"{1e3 * b[k]:.0f}", f"{d:+.1f}"]
        print("| " + " | ".join(cells) + " |")
    print(f"\nnine mixes: {tot[0]:.0f} engine s on own fills, {tot[1]:.0f} s on one fill "
          f"({tot[0] / tot[1]:.2f}x)")
    for k, ds in dev.items():
        rms = (sum(d * d for d in ds) / len(ds)) ** 0.5
        s = sd.get(k)
        ref = "" if s is None else (f"; seed sd {1e3 * s:.1f} mm, so two packings differ by "
                                    f"{1e3 * s * 2 ** 0.5:.1f} mm rms")
        print(f"{k}: rms difference {rms:.1f} mm, mean {sum(ds) / len(ds):+.1f} mm{ref}")


if __name__ == "__main__":
    main()
