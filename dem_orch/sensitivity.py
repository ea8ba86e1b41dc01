"""How much each contact parameter moves a scene's results: a Morris screening (SALib) of the
seven measured parameters of a mix, each over a range around the nine mixes' mean.

Each sample is a mix of its own (``<base>-m<k>``) run as an ordinary cached case, so the
design resumes where it stopped and runs through the batch executor. The elementary effects
are in the metric's own unit per factor range; ``over the mixes`` rescales them to the span
the nine measured mixes cover, the change that factor alone could make between the mixes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .mixes import Mix  # noqa: E402

#: the measured parameters of a mix, screened together (symbols for tables and plots)
FACTORS = {"mu_s_pp": "μ_s pp", "mu_s_pw": "μ_s pw", "mu_r_pp": "μ_r pp",
           "mu_r_pw": "μ_r pw", "gamma": "γ", "e_pp": "e pp", "e_pw": "e pw"}
#: each factor from (1 − SPREAD) to (1 + SPREAD) times its nine-mix mean: the mixes span only
#: 1–15 % of their mean (γ 0.361–0.373 J/m²), so a screening within them would measure the
#: seed scatter; half the mean either side reaches well beyond them and stays physical.
SPREAD = 0.5
#: grid levels of the Morris design (the SALib default)
LEVELS = 4


@dataclass(frozen=True)
class Factor:
    """One screened parameter: the design's range and the nine mixes' own."""

    name: str
    low: float
    high: float
    mix_low: float
    mix_high: float

    @property
    def share(self) -> float:
        """The mixes' span as a fraction of the design's range."""
        return (self.mix_high - self.mix_low) / (self.high - self.low)


def factors(mixes: dict[str, Mix], spread: float = SPREAD) -> list[Factor]:
    """The design's ranges around the mean of ``mixes`` (name → Mix)."""
    out = []
    for name in FACTORS:
        values = np.array([getattr(m, name) for m in mixes.values()])
        mean = float(values.mean())
        out.append(Factor(name, mean * (1 - spread), mean * (1 + spread), float(values.min()),
                          float(values.max())))
    return out


def problem(fs: list[Factor]) -> dict:
    return {"num_vars": len(fs), "names": [f.name for f in fs],
            "bounds": [[f.low, f.high] for f in fs]}


def design(fs: list[Factor], trajectories: int, seed: int) -> np.ndarray:
    """The Morris sample: ``trajectories`` × (factors + 1) rows of factor values."""
    from SALib.sample import morris
    return morris.sample(problem(fs), trajectories, num_levels=LEVELS, seed=seed)


def sample_mixes(base: Mix, fs: list[Factor], rows: np.ndarray) -> list[Mix]:
    """One mix a design row, named after ``base`` and the row's index."""
    names = [f.name for f in fs]
    width = len(str(len(rows) - 1))
    return [base.replace(name=f"{base.name}-m{k:0{width}d}",
                         **{n: float(v) for n, v in zip(names, row)})
            for k, row in enumerate(rows)]


def indices(fs: list[Factor], rows: np.ndarray, results: pd.DataFrame,
            metrics: list[str], seed: int = 1) -> pd.DataFrame:
    """Morris μ*, μ, σ and the 95 % confidence of μ* (bootstrapped, from ``seed``) per
    factor and metric, in the metric's unit per factor range, and μ* over the nine mixes'
    span."""
    from SALib.analyze import morris
    frames = []
    for metric in metrics:
        si = morris.analyze(problem(fs), rows, results[metric].to_numpy(dtype=float),
                            num_levels=LEVELS, print_to_console=False, seed=seed)
        share = np.array([f.share for f in fs])
        frames.append(pd.DataFrame({
            "metric": metric, "factor": [f.name for f in fs],
            "mu_star": si["mu_star"], "mu_star_conf": si["mu_star_conf"], "mu": si["mu"],
            "sigma": si["sigma"], "over_the_mixes": np.asarray(si["mu_star"]) * share}))
    out = pd.concat(frames, ignore_index=True)
    out["rank"] = out.groupby("metric")["mu_star"].rank(ascending=False).astype(int)
    return out


def noise_floor(sd: float) -> float:
    """The μ* (the metric's unit) the seed scatter alone gives a factor of no effect: each
    elementary effect is the difference of two runs, each scattering with ``sd``, over the
    design's grid step Δ = levels / (2 (levels − 1)) of the range, so it scatters with
    √2·sd/Δ, and the mean of its absolute value is √(2/π) of that."""
    delta = LEVELS / (2 * (LEVELS - 1))
    return math.sqrt(2 / math.pi) * math.sqrt(2) * sd / delta


def plot(table: pd.DataFrame, labels: dict[str, tuple[str, float, str]], path: Path,
         title: str, floors: dict[str, float] | None = None) -> None:
    """μ* with its confidence, one panel a metric; ``labels``: metric → (label, scale from
    SI, unit); ``floors``: metric → the μ* of the seed scatter alone (SI), drawn dashed."""
    metrics = list(dict.fromkeys(table["metric"]))
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.5 * len(metrics), 3.8), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        label, scale, unit = labels[metric]
        rows = table[table["metric"] == metric].sort_values("mu_star")
        y = np.arange(len(rows))
        ax.barh(y, scale * rows["mu_star"], xerr=scale * rows["mu_star_conf"], color="#4c72b0",
                label="over the design's range")
        ax.barh(y, scale * rows["over_the_mixes"], height=0.4, color="#dd8452",
                label="over the nine mixes' span")
        if floors and floors.get(metric) is not None:
            ax.axvline(scale * floors[metric], color="0.3", ls="--", lw=1,
                       label="the seed scatter alone")
        ax.set_yticks(y, [FACTORS[f] for f in rows["factor"]])
        ax.set_xlabel(f"Morris μ* of {label} ({unit})")
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].legend(loc="lower right", fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
