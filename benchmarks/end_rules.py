"""How much of a flow stage another end rule would save, and what it would change, read
from finished runs: no run is made.

A slump run's last stage ends when the rms grain speed falls below the scene's rest speed
(checked every check interval from its minimum time on). Every frame of the stage is in the
run's curve (curve.csv, one row a frame) and every check's rms speed in its log, so any other
rule checked at the same instants (the slump writes a frame at every check, each 0.05 s)
can be replayed on the same run: where it would have ended
the stage, what fraction of the run's steps that saves, and how far the slump and slump flow
at that instant are from the run's own final answer.

Rules replayed (besides the run's own, as a check that the replay finds where it ended):
- ``rest V``: the rms speed below V m/s;
- ``still D``: the slump and the slump flow each moved less than D m over the last
  ``--window`` s.

    python benchmarks/end_rules.py RUN_DIR [RUN_DIR ...] [--window 0.1]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from dem_orch.engines.base import EngineTemplate
from dem_orch.scenes import load_scene


def lift_checks(run: Path, metrics: dict) -> pd.DataFrame:
    """The t0 stage's frames (t from its start, s; slump and slump flow, m) joined to the
    rms speed (m/s) the engine printed at the same step; ``metrics`` is the run's
    metrics.json."""
    dt = metrics["dt"]
    start = metrics["stages"][metrics["t0_stage"]]["start"]
    rows = []
    for log in sorted(run.glob("log.*")):
        if log.name.startswith("log.screen"):
            continue
        for line in log.read_text(errors="replace").splitlines():
            row = EngineTemplate.thermo_row(line)
            if row is not None and row[0] >= start:
                rows.append(((row[0] - start) * dt, row[4]))
    vrms = (pd.DataFrame(rows, columns=["t", "vrms"]).drop_duplicates("t", keep="last")
            .sort_values("t"))
    curve = pd.read_csv(run / "curve.csv").sort_values("t")
    # The curve's times are the frames' own (written to fewer digits): the nearest thermo
    # row within half a step is the same step.
    return pd.merge_asof(curve, vrms, on="t", direction="nearest", tolerance=dt / 2)


def replay(frames: pd.DataFrame, min_time: float, rule: str, value: float,
           window: float) -> int:
    """Row of ``frames`` at which ``rule`` ends the stage (the last row if it never does)."""
    t = frames["t"].to_numpy()
    for i in range(len(frames)):
        if t[i] <= min_time + 1e-9:
            continue
        if rule == "rest":
            v = frames["vrms"].iloc[i]
            if not math.isnan(v) and v < value:
                return i
        else:
            back = np.flatnonzero(t <= t[i] - window + 1e-9)
            if not len(back):
                continue
            j = back[-1]
            moved = max(abs(frames["slump"].iloc[i] - frames["slump"].iloc[j]),
                        abs(frames["slump_flow"].iloc[i] - frames["slump_flow"].iloc[j]))
            if moved < value:
                return i
    return len(frames) - 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--window", type=float, default=0.1,
                    help="seconds over which a 'still' rule looks back")
    ap.add_argument("--scene", default="slump", help="scene whose rest rule the runs used")
    args = ap.parse_args()
    scene = load_scene(args.scene)
    own = scene.rest_speed
    rules = [("rest", own), ("rest", 2 * own), ("rest", 4 * own),
             ("still", 0.001), ("still", 0.002)]
    out = []
    for run in args.runs:
        metrics = json.loads((run / "metrics.json").read_text())
        frames = lift_checks(run, metrics)
        steps = metrics["stages"][metrics["t0_stage"]]["end"]
        dt = metrics["dt"]
        last = frames.iloc[-1]
        for rule, value in rules:
            i = replay(frames, scene.rest_min_time, rule, value, args.window)
            at = frames.iloc[i]
            out.append({"run": run.name, "rule": f"{rule} {value * 1e3:g} mm" +
                        ("/s" if rule == "rest" else f" in {args.window:g} s"),
                        "end_s": at["t"], "saved": (last["t"] - at["t"]) / dt / steps,
                        "d_slump_mm": (at["slump"] - last["slump"]) * 1e3,
                        "d_flow_mm": (at["slump_flow"] - last["slump_flow"]) * 1e3})
    table = pd.DataFrame(out)
    summary = table.groupby("rule", sort=False).agg(
        runs=("run", "size"), saved_mean=("saved", "mean"), saved_max=("saved", "max"),
        slump_rms=("d_slump_mm", lambda d: float(np.sqrt((d ** 2).mean()))),
        slump_max=("d_slump_mm", lambda d: float(d.abs().max())),
        flow_rms=("d_flow_mm", lambda d: float(np.sqrt((d ** 2).mean()))),
        flow_max=("d_flow_mm", lambda d: float(d.abs().max())))
    print(f"{len(args.runs)} runs; the rest rule as run: {own * 1e3:g} mm/s from "
          f"{scene.rest_min_time:g} s; 'saved' is the share of the run's steps after the end "
          "the rule would have made")
    print("| rule | runs | steps saved, mean | max | Δ slump rms / max mm "
          "| Δ slump flow rms / max mm |")
    print("|---|---|---|---|---|---|")
    for rule, r in summary.iterrows():
        print(f"| {rule} | {int(r.runs)} | {r.saved_mean:.1%} | {r.saved_max:.1%} | "
              f"{r.slump_rms:.1f} / {r.slump_max:.1f} | {r.flow_rms:.1f} / {r.flow_max:.1f} |")
    replayed = table[table["rule"] == table["rule"].iloc[0]]
    off = replayed[replayed["saved"].abs() > 1e-9]
    print(f"the run's own rule replayed ends {len(replayed) - len(off)} of {len(replayed)} "
          "runs where they ended" + ("" if off.empty else f"; not: {', '.join(off['run'])}"))


if __name__ == "__main__":
    main()
