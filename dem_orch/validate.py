"""Simulated metrics next to the published experiments: deviations, their mean, the rank
correlation across mixes and the ratio of their ranges. Nothing is tuned to these numbers."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402

from .experiments import load_experiments  # noqa: E402

def quantities(scene) -> dict[str, str]:
    """Experiment quantity → the scene's metric it is compared with."""
    return {m.experiment: m.name for m in scene.metrics if m.experiment}


def compare(results: dict[str, dict], scene) -> pd.DataFrame:
    """One row per (mix, quantity) with a published value for the scene's test: simulated,
    measured (SI), relative deviation (simulated − measured) / measured."""
    wanted = quantities(scene)
    exp = load_experiments()
    exp = exp[(exp["test"] == scene.kind) & exp["quantity"].isin(wanted)]
    # The final value: rows with a time take the latest time per mix and quantity.
    exp = exp.sort_values("time_s", na_position="first").groupby(
        ["mix", "quantity"], as_index=False).last()
    rows = []
    for _, e in exp.iterrows():
        if e["mix"] not in results:
            continue
        sim = results[e["mix"]].get(wanted[e["quantity"]])
        if sim is None:
            continue
        rows.append({"mix": e["mix"], "quantity": e["quantity"], "simulated": sim,
                     "measured": e["value"], "deviation": (sim - e["value"]) / e["value"]})
    return pd.DataFrame(rows)


def statistics(df: pd.DataFrame) -> pd.DataFrame:
    """Per quantity: mixes compared, mean absolute relative deviation, mean relative
    deviation (bias), Spearman's rank correlation of simulated against measured, and the
    range ratio: the spread of the simulated values over the mixes (largest − smallest)
    over that of the measured ones, below 1 where the model tells the mixes apart less than
    the experiment does."""
    out = []
    for q, g in df.groupby("quantity"):
        rho = spearmanr(g["simulated"], g["measured"]).statistic if len(g) > 2 else float("nan")
        spread = float(np.ptp(g["measured"]))
        ratio = float(np.ptp(g["simulated"])) / spread if len(g) > 1 and spread > 0 \
            else float("nan")
        out.append({"quantity": q, "mixes": len(g), "mean_abs_deviation":
                    g["deviation"].abs().mean(), "mean_deviation": g["deviation"].mean(),
                    "rank_correlation": rho, "range_ratio": ratio})
    return pd.DataFrame(out)


def plot(df: pd.DataFrame, scene, path: Path, title: str) -> None:
    """Simulated against measured, one panel per compared quantity, in its display unit."""
    present = [q for q in quantities(scene) if q in set(df["quantity"])]
    fig, axes = plt.subplots(1, len(present), figsize=(4.5 * len(present), 4.2), dpi=120,
                             squeeze=False)
    for ax, q in zip(axes[0], present):
        spec = scene.spec(quantities(scene)[q])
        g = df[df["quantity"] == q]
        mm_sim, mm_exp = spec.scale * g["simulated"], spec.scale * g["measured"]
        ax.scatter(mm_exp, mm_sim, color="tab:blue")
        for m, x, y in zip(g["mix"], mm_exp, mm_sim):
            ax.annotate(m, (x, y), textcoords="offset points", xytext=(4, 3), fontsize=8)
        lo = min(mm_sim.min(), mm_exp.min()) * 0.9
        hi = max(mm_sim.max(), mm_exp.max()) * 1.1
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="identity")
        ax.set(xlim=(lo, hi), ylim=(lo, hi), xlabel=f"measured {spec.label} ({spec.unit})",
               ylabel=f"simulated {spec.label} ({spec.unit})")
        ax.set_aspect("equal")
        ax.legend(loc="upper left", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
