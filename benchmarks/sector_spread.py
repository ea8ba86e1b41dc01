"""Where a sector's slump flow parts from the whole cone's: the spread's width direction by
direction, on the final heaps of finished runs.

The slump flow is read as a tape reads it: the largest diameter and the one perpendicular
to it. A heap unfolded from a quarter is mirror-symmetric about the two planes, so its
width along a direction near a plane is set by the grains that flowed along that plane.
This script prints, for each run, the grains it modelled (in whole-cone terms), the slump
flow, the mean width over all directions (the spread's mean diameter), and the mean width
within ``--band`` degrees of the planes' lines (the x and y axes for a quarter, the x axis
for a half) and away from them;
then the mean of each group with its standard error, and the sector's difference from the
whole. A whole cone has no planes: its two bands differ by chance alone, and tell how large
a difference chance makes.

    python benchmarks/sector_spread.py --size-scale 1 [--degrees 90|180] \
        --whole DIR... --sector DIR...

Each DIR is a finished slump run's directory (a ``dem-run`` run or a ``real_levers.py``
variant) holding ``final.dump``; ``--sector`` runs are quarters (two mirror planes, normal
to x and y) or, with ``--degrees 180``, halves (one, normal to y). Lengths are printed in
mm.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from dem_orch.dumps import read_frames
from dem_orch.metrics import main_body, slump_flow, spread_widths
from dem_orch.mixes import load_psd
from dem_orch.scenes import load_scene
from dem_orch.shapes import SECTOR_MIRRORS

QUARTER = 90.0
#: the direction (degrees from x) a mirror plane normal to each axis runs along
PLANE_DIRECTION = {"y": 0.0, "x": 90.0}


def measure(run: Path, mirrors: tuple[str, ...], planes: tuple[str, ...], gap: float,
            directions: int, band: float) -> dict:
    """One run's final heap, unfolded across ``mirrors``: grains (whole-cone terms), slump
    flow and widths (m), those near the planes' lines and away from them."""
    frame = read_frames(run / "final.dump")[-1].unfolded(mirrors)
    pos, r = frame.positions, frame["radius"]
    body = main_body(pos, r, gap)
    xy, rr = pos[body, :2], r[body]
    width = spread_widths(xy, rr, directions)
    angle = np.arange(directions) * 180.0 / directions
    # A plane normal to y runs along x (0°), one normal to x along y (90°). ``planes`` are
    # the sector's: a whole cone is split along the same lines, to tell what chance makes of
    # the split.
    lines = [PLANE_DIRECTION[a] for a in planes]
    off = np.min([np.abs((angle - line + 90.0) % 180.0 - 90.0) for line in lines], axis=0)
    near = off <= band
    return {"run": run.name, "grains": int(body.sum()),
            "slump_flow": slump_flow(xy, rr, directions), "mean": float(width.mean()),
            "near": float(width[near].mean()), "away": float(width[~near].mean())}


def summary(rows: list[dict], key: str) -> tuple[float, float]:
    """Mean and standard error of ``key`` over ``rows``."""
    v = np.array([row[key] for row in rows])
    se = v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else math.nan
    return float(v.mean()), float(se)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--whole", nargs="+", type=Path, required=True)
    ap.add_argument("--sector", nargs="+", type=Path, required=True)
    ap.add_argument("--size-scale", type=float, required=True,
                    help="the runs' fidelity size scale (it sets the heap's body gap)")
    ap.add_argument("--scene", default="slump")
    ap.add_argument("--band", type=float, default=5.0,
                    help="degrees either side of a plane's direction counted as near it")
    ap.add_argument("--degrees", type=float, default=QUARTER, choices=(90.0, 180.0),
                    help="the --sector runs' sector: 90 (a quarter) or 180 (a half)")
    args = ap.parse_args()
    scene = load_scene(args.scene)
    gap = scene.body_gap * load_psd().d_min * args.size_scale
    groups, planes = {}, SECTOR_MIRRORS[args.degrees]
    for name, dirs, mirrors in (("whole", args.whole, ()), ("sector", args.sector, planes)):
        groups[name] = [measure(d, mirrors, planes, gap, scene.spread_directions, args.band)
                        for d in dirs]
    keys = ("slump_flow", "mean", "near", "away")
    head = ("slump flow", "mean width", f"within {args.band:g}° of a plane", "away from them")
    print(f"{'run':58s} {'grains':>7s} " + " ".join(f"{h:>22s}" for h in head))
    for name, rows in groups.items():
        for row in rows:
            print(f"{row['run'][:58]:58s} {row['grains']:7d} "
                  + " ".join(f"{row[k] * 1e3:22.1f}" for k in keys))
    print()
    for name, rows in groups.items():
        cells = []
        for k in keys:
            m, se = summary(rows, k)
            cells.append(f"{m * 1e3:15.1f} ± {se * 1e3:4.1f}")
        grains = summary(rows, "grains")[0]
        print(f"{name + f', mean of {len(rows)} (± standard error)':58s} {grains:7.0f} "
              + " ".join(cells))
    (gw, _), (gq, _) = summary(groups["whole"], "grains"), summary(groups["sector"], "grains")
    cells = [f"{(gq / gw - 1) * 100:+6.1f} %"]
    for k in keys:
        (mw, sw), (mq, sq) = summary(groups["whole"], k), summary(groups["sector"], k)
        cells.append(f"{(mq - mw) * 1e3:+15.1f} ± {math.hypot(sw, sq) * 1e3:4.1f}")
    print(f"{'sector − whole':58s} " + " ".join(cells))
    for name, rows in groups.items():
        m, se = summary([{"d": r["near"] - r["away"]} for r in rows], "d")
        print(f"{name}: near the planes' directions − away from them {m * 1e3:+.1f} ± "
              f"{se * 1e3:.1f} mm")


if __name__ == "__main__":
    sys.exit(main())
