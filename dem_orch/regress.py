"""The regression over the mixes: metrics compared with goldens stored per engine build, with
tolerances from the measured seed-to-seed scatter."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from datetime import date
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import InputError
from .paths import CASES

GOLDENS = CASES / "goldens"
#: slump flow (m) read off the curve at these times (s) after the lift starts
CURVE_TIMES = (0.5, 1.0, 1.5)
#: a metric passes within this many seed-to-seed standard deviations (3: a false alarm in
#: about 1 of 370 comparisons if the scatter is normal)
K_SIGMA = 3.0
#: t500 is only compared when both runs pass 500 mm by more than this (m): near the level a
#: small change in the spread decides whether it is reached at all
T500_MARGIN = 0.01


def summary(metrics: dict) -> dict:
    """The compared quantities of one run (m, s): slump, slump flow, t500 and curve points."""
    curve = pd.read_csv(Path(metrics["run_dir"]) / "curve.csv")
    out = {"slump": metrics["slump"], "slump_flow": metrics["slump_flow"],
           "t500": metrics["t500"]}
    for t in CURVE_TIMES:
        out[f"flow_at_{t:g}s"] = float(np.interp(t, curve["t"], curve["slump_flow"]))
    return out


def _name(kind: str, scene: str, preset: str, profile_key: str) -> Path:
    return GOLDENS / f"{kind}-{scene}-{preset}-{profile_key}.json"


def golden_path(scene: str, preset: str, profile_key: str) -> Path:
    return _name("golden", scene, preset, profile_key)


def scatter_path(scene: str, preset: str, profile_key: str) -> Path:
    return _name("scatter", scene, preset, profile_key)


def _load(path: Path, what: str, command: str) -> dict:
    if not path.exists():
        raise InputError(f"no {what} for this engine build and preset ({path.name}); create "
                         f"them with `{command}`")
    return json.loads(path.read_text())


def write_scatter(path: Path, per_seed: dict[str, list[dict]], command: str,
                  profile: dict) -> dict:
    """Pooled seed-to-seed standard deviation per metric over all mixes."""
    keys = [k for k in next(iter(per_seed.values()))[0] if k != "t500"]
    pooled = {}
    for k in keys:
        # Pool the within-mix variances (equal seed counts): the scatter of one mix's result.
        variances = [np.var([r[k] for r in runs], ddof=1) for runs in per_seed.values()]
        pooled[k] = float(math.sqrt(np.mean(variances)))
    t500s = [np.var([r["t500"] for r in runs], ddof=1) for runs in per_seed.values()
             if all(r["t500"] is not None for r in runs)]
    pooled["t500"] = float(math.sqrt(np.mean(t500s))) if t500s else None
    data = {"command": command, "created": date.today().isoformat(), "engine": profile,
            "seeds": len(next(iter(per_seed.values()))), "sd": pooled,
            "per_mix": per_seed}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))
    return data


def write_goldens(path: Path, results: dict[str, dict], command: str, profile: dict,
                  seed: int) -> None:
    data = {"command": command, "created": date.today().isoformat(), "engine": profile,
            "seed": seed, "mixes": results}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))


@dataclass
class Check:
    mix: str
    metric: str
    value: float | None
    golden: float | None
    tolerance: float | None
    passed: bool

    @property
    def deviation(self) -> float | None:
        if self.value is None or self.golden is None:
            return None
        return self.value - self.golden


def compare(mix: str, got: dict, golden: dict, sd: dict) -> list[Check]:
    checks = []
    for metric, want in golden.items():
        value = got.get(metric)
        tol = None if sd.get(metric) is None else K_SIGMA * sd[metric]
        if metric == "t500":
            near = any(abs(f - 0.5) <= T500_MARGIN for f in (got["slump_flow"],
                                                            golden.get("slump_flow", 0.0)))
            if value is None or want is None or tol is None:
                passed = (value is None) == (want is None) or near
            else:
                passed = abs(value - want) <= tol
        else:
            passed = value is not None and abs(value - want) <= tol
        checks.append(Check(mix, metric, value, want, tol, bool(passed)))
    return checks


def load_reference(scene: str, preset: str, profile_key: str) -> tuple[dict, dict]:
    cmd = f"dem-run regress --scene {scene} --preset {preset} --update-goldens"
    goldens = _load(golden_path(scene, preset, profile_key), "goldens", cmd)
    scatter = _load(scatter_path(scene, preset, profile_key), "seed scatter",
                    f"dem-run scatter --scene {scene} --preset {preset}")
    return goldens, scatter


def table(checks: list[Check]) -> pd.DataFrame:
    """One row per mix: value, deviation and tolerance per metric, and pass/fail."""
    rows: dict[str, dict] = {}
    for c in checks:
        row = rows.setdefault(c.mix, {"mix": c.mix, "pass": True})
        unit = 1e3 if c.metric != "t500" else 1.0
        row[c.metric] = None if c.value is None else round(unit * c.value, 1 if unit > 1 else 2)
        dev = c.deviation
        row[f"Δ{c.metric}"] = None if dev is None else round(unit * dev, 1 if unit > 1 else 2)
        row["pass"] &= c.passed
        if not c.passed:
            row.setdefault("failed", []).append(c.metric)
    df = pd.DataFrame(rows.values())
    df["failed"] = (df["failed"].apply(lambda v: ",".join(v) if isinstance(v, list) else "")
                    if "failed" in df else "")
    order = ["mix", "pass"] + [c for c in df if c not in ("mix", "pass", "failed")] + ["failed"]
    return df[order]


def tolerance_line(sd: dict) -> str:
    parts = []
    for k, v in sd.items():
        if v is None:
            continue
        parts.append(f"{k} ±{K_SIGMA * v * (1e3 if k != 't500' else 1):.1f}"
                     f"{' mm' if k != 't500' else ' s'}")
    return "tolerances (3 sd of the seed scatter): " + ", ".join(parts)
