"""What a sector's mirror planes do to the grains beside them: two probes.

    python benchmarks/sector_planes.py images DIR...
    python benchmarks/sector_planes.py run [--rolling-factor F] [--damping MODEL]
        [--walls-without-cohesion] [--all-damping MODEL] --out DIR -- SLUMP-ARGS...

``images`` reads each quarter run's first and last frames (``frames.dump``), unfolds them
across the planes, and counts the contacts the planes stand for: a grain with its own image
(a plane contact), and a grain with another grain's image, which no plane gives it. It
prints, per frame, the grains, those touching a plane and both counts.

``run`` runs ``dem-run slump SLUMP-ARGS`` with every mirror plane's rolling coefficient
μ_r (and so its cap μ_r·|F_n|) multiplied by F, and with ``--damping`` its normal damping
model replaced by MODEL (a LAMMPS ``damping`` keyword), its input calibrated so that a grain
rebounds off the plane at the pair's restitution; the rest of the planes' contact is as the
package derives it. ``--walls-without-cohesion`` takes the cohesion out of the plate's and
the cone's contact (Hertz walls, whose friction and rolling every build caps at μ·|F_n|),
the planes' kept. ``--all-damping`` gives every contact of the run (grains, walls and
planes) the damping model MODEL, each calibrated as the package calibrates its own; it
applies to whole cones too (the run's printed contact line still names the build's own
model). The run's directory is named as an unchanged run's, so ``--out`` must
be a directory of its own for each variant.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from dem_orch.dumps import read_frames
from dem_orch.shapes import SECTOR_MIRRORS

QUARTER = 90.0


def image_contacts(path: Path) -> list[dict]:
    """For the first and last frame of ``path``: grains, grains touching a plane, own-image
    contacts and contacts with another grain's image."""
    frames = read_frames(path)
    rows = []
    for frame in (frames[0], frames[-1]):
        n = len(frame)
        whole = frame.unfolded(SECTOR_MIRRORS[QUARTER])
        pos, r = whole.positions, whole["radius"]
        pairs = cKDTree(pos).query_pairs(2.0 * float(r.max()), output_type="ndarray")
        a, b = pairs[:, 0], pairs[:, 1]
        touching = np.linalg.norm(pos[a] - pos[b], axis=1) < r[a] + r[b]
        # The unfolded frame holds the quarter's grains, then their images: index mod n is
        # the grain, index // n the copy. Contacts within the quarter (both copy 0) are
        # the engine's own pairs.
        across = touching & ((a < n) ^ (b < n))
        own = across & (a % n == b % n)
        p, rq = frame.positions, frame["radius"]
        rows.append({"step": frame.step, "grains": n,
                     "at_plane": int(((p[:, 0] < rq) | (p[:, 1] < rq)).sum()),
                     "own": int(own.sum()), "neighbour": int((across & ~own).sum())})
    return rows


def run(factor: float, damping: str | None, bare_walls: bool, all_damping: str | None,
        slump_args: list[str]) -> int:
    import dem_orch.engines.lammps as lammps
    from dem_orch.calibration import calibrate
    from dem_orch.cli import main as dem_run
    from dem_orch.run import calibration_conditions

    derived = lammps.LammpsTemplate.contacts

    def varied(self, model, damping_input=None):
        out = derived(self, model, damping_input)
        pm = replace(out["pm"], mu_roll=out["pm"].mu_roll * factor)
        # Without damping inputs these are the calibration decks' own contacts.
        if damping and damping_input is not None:
            case = model.case
            pm = replace(pm, damping=damping, restitution=case.mix.e_pp)
            got = calibrate(case.profile, "pw", pm, calibration_conditions(case, model))
            print(f"planes: damping {damping} {got['input']:.6g}, rebound "
                  f"{got['measured']:.4f} (the pair's restitution {got['target']})", flush=True)
            pm = replace(pm, damping_input=got["input"])
        # A contact without surface energy renders as hertz/material.
        pw = replace(out["pw"], gamma=0.0) if bare_walls else out["pw"]
        return out | {"pm": pm, "pw": pw}

    lammps.LammpsTemplate.contacts = varied
    if all_damping:
        build_contacts = lammps.contacts

        def swapped(*args):
            *head, profile = args[:6]
            caps = replace(profile.capabilities, damping=all_damping)
            return build_contacts(*head, replace(profile, capabilities=caps), *args[6:])

        lammps.contacts = swapped
    dem_run(["slump", *slump_args])
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="probe", required=True)
    im = sub.add_parser("images")
    im.add_argument("runs", nargs="+", type=Path)
    rn = sub.add_parser("run")
    rn.add_argument("--rolling-factor", type=float, default=1.0)
    rn.add_argument("--damping", help="the planes' normal damping model, e.g. viscoelastic")
    rn.add_argument("--walls-without-cohesion", action="store_true")
    rn.add_argument("--all-damping", help="every contact's damping model, e.g. viscoelastic")
    rn.add_argument("--out", type=Path, required=True)
    rn.add_argument("slump_args", nargs=argparse.REMAINDER)
    args = ap.parse_args()
    if args.probe == "run":
        rest = [a for a in args.slump_args if a != "--"]
        return run(args.rolling_factor, args.damping, args.walls_without_cohesion,
                   args.all_damping, [*rest, "--out", str(args.out)])
    print(f"{'run':58s} {'step':>7s} {'grains':>7s} {'at a plane':>10s} "
          f"{'own image':>10s} {'another image':>13s}")
    for d in args.runs:
        for row in image_contacts(d / "frames.dump"):
            print(f"{d.name[:58]:58s} {row['step']:7d} {row['grains']:7d} "
                  f"{row['at_plane']:10d} {row['own']:10d} {row['neighbour']:13d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
