"""Calibration of a few declared model factors against the published experiments, with the
error it makes on mixes it was not fitted on.

A factor is a scale on measured mix parameters (:data:`FACTORS`: ``gamma`` scales γ, ``mu_r``
both rolling frictions, and so on); a :class:`Model` holds fitted scales and is applied to a
mix explicitly (``--model calibrated.toml``), never by default. Its runs are ordinary runs of
the scaled mixes: their parameters, and so their run directories' hashes, differ from the
measured mix's, so a fitted run never passes for a raw one.

The fit (:func:`fit`) searches the factors' ranges (log-uniform: a factor scales) with
Optuna's TPE sampler, seeded, minimising the mean absolute relative deviation from the
experiments over the chosen mixes and quantities (``validate.compare``). Each trial is one
batch of cached runs, so a fit that is killed resumes by asking the same seeded questions and
finding their answers on disk. A trial a run of which fails (an unstable setting, a factor
that leaves a parameter's physical range) is recorded as failed and the search goes on.

Cross-validation (:func:`cross_validate`): the mixes are dealt into k folds; each fold is
predicted by factors fitted on the other folds, and the mean absolute deviation of those
held-out predictions is the error a user should expect on a new mix. The factors reported
are fitted on all the mixes, with their spread over the k fold fits as their uncertainty.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import InputError
from .mixes import Mix
from .validate import compare

#: factor name → the mix parameters it scales
FACTORS = {"gamma": ("gamma",), "mu_r": ("mu_r_pp", "mu_r_pw"),
           "mu_s": ("mu_s_pp", "mu_s_pw"), "e": ("e_pp", "e_pw")}
#: what a model file's format is; bump when its meaning changes
MODEL_VERSION = 1

#: the objective a failed trial reports to the sampler, beside its infeasibility: worse
#: than any deviation a run that finished gives (1000 %)
FAILED_ERROR = 10.0
#: factors → {mix name: metrics, or None where that mix's run failed}
Evaluate = Callable[[dict[str, float], list[str]], dict[str, dict | None]]


@dataclass(frozen=True)
class Factor:
    """A factor and the range (low < high, both > 0) the fit searches."""

    name: str
    low: float
    high: float

    def __post_init__(self) -> None:
        if self.name not in FACTORS:
            raise InputError(f"unknown factor {self.name!r}; factors: {', '.join(FACTORS)}")
        if not (math.isfinite(self.low) and math.isfinite(self.high)
                and 0 < self.low < self.high):
            raise InputError(f"factor {self.name}: range {self.low:g}:{self.high:g} is out of "
                             "order; give low:high with 0 < low < high")

    @classmethod
    def parse(cls, text: str) -> "Factor":
        """``name=low:high``, e.g. ``gamma=0.25:4``."""
        try:
            name, span = text.split("=", 1)
            low, high = (float(v) for v in span.split(":"))
        except ValueError:
            raise InputError(f"factor {text!r}: give name=low:high, e.g. gamma=0.25:4") from None
        return cls(name.strip(), low, high)


@dataclass(frozen=True)
class Model:
    """Fitted factors (scales on mix parameters), their spread over the folds' fits, the
    held-out error and what they were fitted on."""

    factors: dict[str, float]
    spread: dict[str, float] = field(default_factory=dict)
    held_out_error: float | None = None
    raw_error: float | None = None
    fitted_on: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, value in self.factors.items():
            if name not in FACTORS:
                raise InputError(f"model: unknown factor {name!r}; factors: "
                                 f"{', '.join(FACTORS)}")
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"model: factor {name} = {value!r} is out of range; allowed: "
                                 "> 0")

    def apply(self, mix: Mix) -> Mix:
        """``mix`` with its parameters scaled (InputError if one leaves its range)."""
        changes = {p: getattr(mix, p) * v for name, v in self.factors.items()
                   for p in FACTORS[name]}
        return mix.replace(**changes) if changes else mix

    def write(self, path: Path) -> None:
        lines = [f"# dem_orch fitted model factors (dem-run fit); apply with --model "
                 f"{Path(path).name}",
                 f"version = {MODEL_VERSION}", "", "[factors]"]
        lines += [f"{k} = {v:.6g}" for k, v in self.factors.items()]
        lines += ["", "[spread]  # standard deviation over the folds' fits"]
        lines += [f"{k} = {v:.6g}" for k, v in self.spread.items()]
        lines += ["", "[errors]  # mean absolute relative deviation from the experiments"]
        for key in ("held_out_error", "raw_error"):
            value = getattr(self, key)
            if value is not None:
                lines.append(f"{key.removesuffix('_error')} = {value:.6g}")
        lines += ["", "[fitted_on]"]
        for k, v in self.fitted_on.items():
            lines.append(f"{k} = {_toml_value(v)}")
        tmp = Path(path).with_name(Path(path).name + ".tmp")
        tmp.write_text("\n".join(lines) + "\n")
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> "Model":
        try:
            data = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise InputError(f"model file {path} not found; write one with dem-run fit") from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise InputError(f"model file {path}: unreadable ({exc}); write it again with "
                             "dem-run fit") from None
        if data.get("version") != MODEL_VERSION:
            raise InputError(f"model file {path}: version {data.get('version')!r}, this "
                             f"dem_orch reads {MODEL_VERSION}; fit it again")
        errors = data.get("errors", {})
        return cls(dict(data.get("factors", {})), dict(data.get("spread", {})),
                   errors.get("held_out"), errors.get("raw"), dict(data.get("fitted_on", {})))


def _toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def error(results: dict[str, dict], scene) -> float:
    """Mean absolute relative deviation from the experiments of ``results`` (mix → metrics)
    over every compared quantity of ``scene``; NaN when nothing is compared."""
    df = compare(results, scene)
    return float(df["deviation"].abs().mean()) if len(df) else float("nan")


@dataclass
class Fit:
    """The best factors found, their error, and every trial (factors, error, failed mixes)."""

    factors: dict[str, float]
    error: float
    trials: pd.DataFrame


def fit(evaluate: Evaluate, mixes: list[str], factors: list[Factor], scene, trials: int,
        seed: int = 1) -> Fit:
    """Factors minimising the error on ``mixes`` over ``trials`` seeded TPE trials."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    rows = []

    def objective(trial):
        values = {f.name: trial.suggest_float(f.name, f.low, f.high, log=True)
                  for f in factors}
        results = evaluate(values, mixes)
        failed = sorted(m for m, r in results.items() if r is None)
        err = error({m: r for m, r in results.items() if r is not None}, scene)
        bad = bool(failed) or not math.isfinite(err)
        rows.append(values | {"error": float("nan") if bad else err,
                              "failed": ",".join(failed)})
        # A failed trial is infeasible to the sampler, which then learns to avoid its
        # region (a trial merely dropped would leave that region looking unexplored, and
        # TPE samples it again and again); it is never the best.
        trial.set_user_attr("failed", bad)
        trial.set_constraint("failed", 1.0 if bad else 0.0)
        return FAILED_ERROR if bad else err

    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(5, trials))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.optimize(objective, n_trials=trials)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE
            and not t.user_attrs["failed"]]
    if not done:
        raise InputError(f"every one of the {trials} trials failed (see the runs' errors); "
                         "narrow the factors' ranges")
    best = min(done, key=lambda t: t.value)
    return Fit(dict(best.params), float(best.value), pd.DataFrame(rows))


def folds(mixes: list[str], k: int) -> list[list[str]]:
    """``mixes`` dealt into ``k`` folds, in order (2 ≤ k ≤ the number of mixes)."""
    if not 2 <= k <= len(mixes):
        raise InputError(f"--folds {k}: needs 2 to {len(mixes)} (the mixes with "
                         "experiments)")
    return [mixes[i::k] for i in range(k)]


@dataclass
class CrossValidation:
    """The model fitted on all mixes, each fold's fit, and the held-out predictions."""

    model: Model
    fold_fits: list[Fit]
    held_out: dict[str, dict]
    raw: dict[str, dict]


def cross_validate(evaluate: Evaluate, mixes: list[str], factors: list[Factor], scene,
                   trials: int, k: int, seed: int = 1, fitted_on: dict | None = None
                   ) -> CrossValidation:
    """Fit on all but one fold, predict that fold, for each of ``k`` folds; then fit on all
    ``mixes`` (module docstring)."""
    parts = folds(mixes, k)
    fold_fits, held = [], {}
    for i, test in enumerate(parts):
        train = [m for m in mixes if m not in test]
        f = fit(evaluate, train, factors, scene, trials, seed + 1 + i)
        fold_fits.append(f)
        held |= {m: r for m, r in evaluate(f.factors, test).items() if r is not None}
    final = fit(evaluate, mixes, factors, scene, trials, seed)
    raw = {m: r for m, r in evaluate({}, mixes).items() if r is not None}
    spread = {f.name: float(np.std([ff.factors[f.name] for ff in fold_fits], ddof=1))
              for f in factors}
    model = Model(final.factors, spread, error(held, scene), error(raw, scene),
                  (fitted_on or {}) | {"mixes": list(mixes), "folds": k, "trials": trials,
                                       "seed": seed, "error": final.error})
    return CrossValidation(model, fold_fits, held, raw)
