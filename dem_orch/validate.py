"""Simulated metrics next to the published experiments: deviations, their mean, the rank
correlation across mixes, the ratio of their ranges, and the highest rank correlation the
mixes' measured parameters allow. Nothing is tuned to these numbers."""

from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.stats import rankdata, spearmanr  # noqa: E402

from .experiments import load_experiments  # noqa: E402

#: The contact parameters that can only hold grains back, more of any of them never freeing a
#: mix: sliding and rolling friction on grains and walls, and cohesion. Restitution is left
#: out: its effect has no sign fixed by the physics, and it screens within the seed scatter
#: (docs/sensitivity.md) and least in the study.
STIFFENING = ("mu_s_pw", "mu_s_pp", "mu_r_pw", "mu_r_pp", "gamma")
#: orders of this many mixes at most are searched for the ceiling (9! = 362,880 of them)
CEILING_MAX_MIXES = 9


def stiffer_pairs(params: pd.DataFrame) -> list[tuple[int, int]]:
    """Positions (a, b) in ``params`` (one row a mix, the :data:`STIFFENING` columns) where
    mix b is at least as stiff as mix a in every parameter and stiffer in one."""
    x = params[list(STIFFENING)].to_numpy(dtype=float)
    return [(a, b) for a in range(len(x)) for b in range(len(x))
            if a != b and (x[a] <= x[b]).all() and (x[a] < x[b]).any()]


def rank_ceiling(measured, params: pd.DataFrame) -> float:
    """The highest Spearman correlation with ``measured`` (one value a mix, in the order of
    ``params``' rows) that any model can reach whose answer moves one way with each
    stiffening parameter: the same way for all of them, as a slump falls and an outflow
    time rises with friction and cohesion, whichever way that is. Such a model must order
    every pair of :func:`stiffer_pairs` one way, whatever its scales. Its answers are
    continuous, so they never tie, and every strict order of the mixes that obeys the pairs
    is tried. NaN for fewer than 3 mixes, more than :data:`CEILING_MAX_MIXES`, or measured
    values that are all equal."""
    y = rankdata(np.asarray(measured, dtype=float))
    n = len(y)
    if n < 3 or n > CEILING_MAX_MIXES or np.ptp(y) == 0:
        return float("nan")
    # rank[k, i]: the rank order k gives mix i
    rank = np.array(list(itertools.permutations(range(n))), dtype=np.int8)
    yc = y - y.mean()
    rc = rank - (n - 1) / 2
    rho = rc @ yc / np.sqrt((rc[0] ** 2).sum() * (yc ** 2).sum())
    pairs = stiffer_pairs(params)
    best = float("-inf")
    for sign in (1, -1):
        # sign 1: the stiffer mix of each pair ranks lower (a slump); -1: higher (a time)
        ok = np.ones(len(rank), dtype=bool)
        for a, b in pairs:
            ok &= sign * (rank[:, a] - rank[:, b]) > 0
        if ok.any():
            best = max(best, float(rho[ok].max()))
    return best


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


def statistics(df: pd.DataFrame, mixes: dict | None = None) -> pd.DataFrame:
    """Per quantity: mixes compared, mean absolute relative deviation, mean relative
    deviation (bias), Spearman's rank correlation of simulated against measured, and the
    range ratio: the spread of the simulated values over the mixes (largest − smallest)
    over that of the measured ones, below 1 where the model tells the mixes apart less than
    the experiment does. With ``mixes`` (name → Mix, as measured or all scaled by one
    model's factors, which keeps their order), also the rank correlation's ceiling
    (:func:`rank_ceiling`): above it no model of these parameters can rank the mixes."""
    out = []
    for q, g in df.groupby("quantity"):
        rho = spearmanr(g["simulated"], g["measured"]).statistic if len(g) > 2 else float("nan")
        spread = float(np.ptp(g["measured"]))
        ratio = float(np.ptp(g["simulated"])) / spread if len(g) > 1 and spread > 0 \
            else float("nan")
        out.append({"quantity": q, "mixes": len(g), "mean_abs_deviation":
                    g["deviation"].abs().mean(), "mean_deviation": g["deviation"].mean(),
                    "rank_correlation": rho, "range_ratio": ratio})
        if mixes is not None:
            params = pd.DataFrame([{k: getattr(mixes[m], k) for k in STIFFENING}
                                   for m in g["mix"]])
            out[-1]["rank_ceiling"] = rank_ceiling(g["measured"], params)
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
