"""What an engineer reads: the printed table of a run and its curve, for any scene, driven by
the scene's metric and curve specs."""

from __future__ import annotations

import textwrap

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def summary_table(metrics: dict, scene) -> str:
    """A short table of one run's results: the scene's metrics, then the run's facts."""
    rows = [("mix", metrics["mix"]), ("scene", metrics["scene"]),
            ("fidelity", metrics["fidelity"]), ("engine", metrics["engine"])]
    if metrics.get("contact"):
        rows.append(("contact", metrics["contact"]))
    rows += [(m.label, m.show(metrics.get(m.name))) for m in scene.metrics
             if m.name in metrics]
    t0 = metrics["stages"][metrics["t0_stage"]]["start"] * metrics["dt"]
    rows += [("particles", f"{metrics['particles']}"),
             ("simulated", f"{metrics['simulated_time']:.2f} s "
                           f"({metrics['simulated_time'] - t0:.2f} s after the "
                           f"{metrics['t0_stage']} started)"),
             ("wall time", f"{metrics['wall_time']:.1f} s"
                           + (" (cached)" if metrics.get("cached") else "")),
             ("run", metrics["run_dir"])]
    if metrics.get("paired_run"):
        rows.insert(-1, ("paired run", metrics["paired_run"]))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def plot_curve(curves: dict[str, pd.DataFrame], spec, experiment: pd.DataFrame | None,
               path: Path, title: str) -> None:
    """The scene's curve (``spec``: a ``scenes.base.CurveSpec``) against time since t = 0,
    with measured points of the same quantity where known."""
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    col, k = spec.column, spec.scale
    pts = (experiment[experiment["quantity"] == spec.experiment] if experiment is not None
           else pd.DataFrame(columns=["time_s", "value"]))
    t_exp = float(pts["time_s"].max()) if len(pts) and pts["time_s"].notna().any() else 0.0
    for label, curve in curves.items():
        (line,) = ax.plot(curve["t"], k * curve[col], label=label)
        # The run ends at rest: its last value holds until the measured time.
        if len(curve) and curve["t"].iloc[-1] < t_exp:
            ax.plot([curve["t"].iloc[-1], t_exp], [k * curve[col].iloc[-1]] * 2,
                    ls=":", color=line.get_color())
    timed = pts.dropna(subset=["time_s"])
    if len(timed):
        ax.plot(timed["time_s"], k * timed["value"], "ks", label="experiment")
    for v in pts[pts["time_s"].isna()]["value"]:
        ax.axhline(k * v, color="k", ls=":", label="experiment (final)")
    if spec.line is not None:
        ax.axhline(k * spec.line, color="0.7", lw=0.8)
    ax.set_xlabel("time since t = 0 (s)")
    ax.set_ylabel(f"{spec.label} ({spec.unit})")
    # A title naming mix, engine build and preset outgrows the 6-inch figure: wrapped.
    ax.set_title("\n".join(textwrap.wrap(title, 60)), fontsize=10)
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_runs(run_dirs: dict[str, Path], spec, path: Path, title: str,
              measured=None) -> None:
    """Curves of finished runs of one scene (label → run directory) overlaid on one plot,
    each labelled with its final value, with ``measured`` points (``experiments.for_mix``)
    if given; e.g. one mix on two engines."""
    curves = {}
    for label, directory in run_dirs.items():
        curve = pd.read_csv(Path(directory) / "curve.csv")
        final = spec.scale * curve[spec.column].iloc[-1]
        # Two lines a label: the legend then stays clear of the curves.
        curves[f"{label}\n{spec.label} {final:.0f} {spec.unit}"] = curve
    plot_curve(curves, spec, measured, path, title)


def run_label(metrics: dict) -> str:
    """A finished run's engine build and preset, e.g. ``lammps 29 Sep 2021 update 2,
    default``: the engine string without the executable's path."""
    engine = str(metrics.get("engine", "?")).split(" (")[0]
    return f"{engine}, {metrics.get('fidelity', '?')}"


def overlay(run_dirs: list[Path], path: Path, title: str | None = None) -> Path:
    """The curves of finished runs of one scene on one plot (``dem-run plot``), each
    labelled by its engine build and preset; refuses a directory that holds no finished
    run and runs of different scenes, in one line."""
    import json

    from .errors import InputError
    from .scenes import load_scene
    metrics = {}
    for directory in map(Path, run_dirs):
        try:
            metrics[directory] = json.loads((directory / "metrics.json").read_text())
            (directory / "curve.csv").stat()
        except (OSError, ValueError):
            raise InputError(f"{directory}: not a finished run (no readable metrics.json "
                             "and curve.csv); give run directories that dem-run wrote") from None
    scenes = sorted({str(m.get("scene")) for m in metrics.values()})
    if len(scenes) != 1:
        raise InputError(f"the runs are of scenes {', '.join(scenes)}; one plot holds one "
                         "scene's curves")
    spec = load_scene(scenes[0]).curve
    labels = {}
    for directory, m in metrics.items():
        label = run_label(m)
        labels[label if label not in labels else f"{label} ({directory.name})"] = directory
    from .experiments import for_mix
    # The measured points of the first run's mix, read from the metrics already loaded.
    first = next(iter(metrics.values()))
    plot_runs(labels, spec, path, title or f"{first.get('mix', '?')}, {scenes[0]}: "
              f"{spec.label}", for_mix(first["mix"], first.get("kind", "slump")))
    return Path(path)
