"""The speed–accuracy trade: a ladder of fidelities around a reference, each run's CPU time
against its distance from the reference in every metric and along the whole curve."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .fidelity import Fidelity  # noqa: E402


@dataclass(frozen=True)
class Rung:
    """One fidelity of the ladder and the knob it turns (for the plot's legend)."""

    knob: str
    fidelity: Fidelity


def _numbers(f: Fidelity) -> dict:
    return {k: v for k, v in f.as_dict().items() if k != "name"}


def ladder(base: Fidelity, reference: Fidelity, sizes=(2.5, 2.0, 1.5), moduli=(1e8,),
           dt_fractions=(0.15, 0.05), mesh_sizes=()) -> list[Rung]:
    """One knob at a time away from ``base``, plus the reference itself. A rung equal in
    every number to the reference is left out: it would run the reference twice.
    ``mesh_sizes`` (m) only matter to engines with mesh walls."""
    knobs = (("size scale", "size_scale", sizes, "s{:g}"),
             ("shear modulus", "shear_modulus", moduli, "G{:.0e}"),
             ("timestep", "dt_fraction", dt_fractions, "dt{:g}"),
             ("mesh size", "mesh_size", mesh_sizes, "mesh{:g}"))
    rungs = [Rung("base", base)]
    for knob, field_, values, name in knobs:
        rungs += [Rung(knob, base.replace(name=name.format(v), **{field_: v}))
                  for v in values if v != getattr(base, field_)]
    rungs = [r for r in rungs if _numbers(r.fidelity) != _numbers(reference)]
    rungs.append(Rung("reference", reference))
    return rungs


def curve_of(metrics: dict) -> pd.DataFrame:
    return pd.read_csv(Path(metrics["run_dir"]) / "curve.csv")


def curve_deviation(curve: pd.DataFrame, ref: pd.DataFrame) -> float:
    """Largest |slump flow − reference| (m) over the times both runs cover."""
    t_end = min(curve["t"].iloc[-1], ref["t"].iloc[-1])
    t = np.linspace(0.0, t_end, 200)
    return float(np.max(np.abs(np.interp(t, curve["t"], curve["slump_flow"])
                               - np.interp(t, ref["t"], ref["slump_flow"]))))


def table(rungs: list[Rung], results: list[dict]) -> pd.DataFrame:
    ref = results[-1]
    ref_curve = curve_of(ref)
    rows = []
    for rung, m in zip(rungs, results):
        f = rung.fidelity
        dt500 = (None if m["t500"] is None or ref["t500"] is None
                 else m["t500"] - ref["t500"])
        rows.append({
            "fidelity": f.name, "knob": rung.knob, "size_scale": f.size_scale,
            "shear_modulus": f.shear_modulus, "dt_fraction": f.dt_fraction,
            "particles": m["particles"], "cpu_s": m["engine_time"],
            "slump_mm": 1e3 * m["slump"], "slump_flow_mm": 1e3 * m["slump_flow"],
            "t500_s": m["t500"],
            "d_slump_mm": 1e3 * (m["slump"] - ref["slump"]),
            "d_slump_flow_mm": 1e3 * (m["slump_flow"] - ref["slump_flow"]),
            "d_t500_s": dt500,
            "max_curve_dev_mm": 1e3 * curve_deviation(curve_of(m), ref_curve)})
    return pd.DataFrame(rows)


def plot(df: pd.DataFrame, path: Path, title: str) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(12, 4), dpi=120)
    markers = {"base": "o", "size scale": "s", "shear modulus": "^", "timestep": "v",
               "mesh size": "D", "reference": "*"}
    for ax, col, label in zip(axes, ("d_slump_mm", "d_slump_flow_mm", "max_curve_dev_mm"),
                              ("|Δ slump| (mm)", "|Δ slump flow| (mm)",
                               "max |Δ curve| (mm)")):
        for knob, g in df.groupby("knob"):
            ax.scatter(g["cpu_s"], g[col].abs(), marker=markers.get(knob, "o"), label=knob)
            for _, r in g.iterrows():
                ax.annotate(r["fidelity"], (r["cpu_s"], abs(r[col])), fontsize=7,
                            textcoords="offset points", xytext=(3, 3))
        ax.set(xscale="log", xlabel="engine CPU time (s)", ylabel=label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
