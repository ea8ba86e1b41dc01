"""What an engineer reads: the printed table and the slump-flow–time plot."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def _mm(v) -> str:
    return "—" if v is None else f"{1e3 * v:.0f} mm"


def summary_table(metrics: dict) -> str:
    """A short table of one run's results."""
    t500 = metrics["t500"]
    rows = [("mix", metrics["mix"]), ("fidelity", metrics["fidelity"]),
            ("engine", metrics["engine"]),
            ("slump", _mm(metrics["slump"])), ("slump flow", _mm(metrics["slump_flow"])),
            ("t500", "not reached" if t500 is None else f"{t500:.2f} s"),
            ("particles", f"{metrics['particles']}"),
            ("simulated", f"{metrics['simulated_time']:.2f} s "
                          f"(flow {metrics['flow_time']:.2f} s after the lift starts)"),
            ("wall time", f"{metrics['wall_time']:.1f} s"
                          + (" (cached)" if metrics.get("cached") else "")),
            ("run", metrics["run_dir"])]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def plot_curve(curves: dict[str, pd.DataFrame], experiment: pd.DataFrame | None,
               path: Path, title: str) -> None:
    """Slump flow against time since the lift started, with measured points where known."""
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    t_exp = 0.0
    if experiment is not None and len(experiment):
        t_exp = float(experiment["time_s"].max()) if experiment["time_s"].notna().any() else 0.0
    for label, curve in curves.items():
        (line,) = ax.plot(curve["t"], 1e3 * curve["slump_flow"], label=label)
        # The heap is at rest when the run ends: its spread holds until the measured time.
        if len(curve) and curve["t"].iloc[-1] < t_exp:
            ax.plot([curve["t"].iloc[-1], t_exp], [1e3 * curve["slump_flow"].iloc[-1]] * 2,
                    ls=":", color=line.get_color())
    if experiment is not None and len(experiment):
        pts = experiment[experiment["quantity"] == "slump_flow"]
        timed = pts.dropna(subset=["time_s"])
        ax.plot(timed["time_s"], 1e3 * timed["value"], "ks", label="experiment")
        for v in pts[pts["time_s"].isna()]["value"]:
            ax.axhline(1e3 * v, color="k", ls=":", label="experiment (final)")
    ax.axhline(500, color="0.7", lw=0.8)
    ax.set_xlabel("time since the lift started (s)")
    ax.set_ylabel("slump flow (mm)")
    ax.set_title(title)
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_runs(run_dirs: dict[str, Path], path: Path, title: str) -> None:
    """Slump-flow curves of finished runs (label → run directory) overlaid on one plot, each
    labelled with its final slump and slump flow, with the measured points of the first
    run's mix; e.g. one mix on two engines."""
    import json

    from .experiments import for_mix
    curves, mixes = {}, []
    for label, directory in run_dirs.items():
        directory = Path(directory)
        m = json.loads((directory / "metrics.json").read_text())
        mixes.append(m["mix"])
        # Two lines a label: the legend then stays clear of the curves.
        curves[f"{label}\nslump {_mm(m['slump'])}, flow {_mm(m['slump_flow'])}"] = \
            pd.read_csv(directory / "curve.csv")
    plot_curve(curves, for_mix(mixes[0]) if mixes else None, path, title)
