"""Calibration of a few declared model factors against the published experiments, with the
error it makes on mixes it was not fitted on.

A factor is a scale on measured mix parameters (:data:`FACTORS`: ``gamma`` scales γ, ``mu_r``
both rolling frictions, and so on); a :class:`Model` holds fitted scales and is applied to a
mix explicitly (``--model calibrated.toml``), never by default. Its runs are ordinary runs of
the scaled mixes: their parameters, and so their run directories' hashes, differ from the
measured mix's, so a fitted run never passes for a raw one.

The fit (:func:`fit`) minimises the mean absolute relative deviation from the experiments
over the chosen mixes and quantities (``validate.compare``), searching the factors' ranges
log-uniformly (a factor scales). Every question it asks is one batch of cached runs, so a
fit that is killed resumes by asking the same seeded questions and finding their answers on
disk. A run that fails (an unstable setting, a factor that leaves a parameter's physical
range) is recorded as failed and the search goes on. Two methods (:data:`METHODS`):

``surface`` (the default) runs a scrambled Sobol design (``scipy.stats.qmc``, seeded) of
``trials`` points, fits each mix's compared metrics by a quadratic response surface in the
logarithms of the factors (a power law is a plane there), and minimises the error the
surfaces predict (``scipy.optimize``); the optimum is then run. The design does not depend
on the mixes, so every fit with the same seed asks the same design questions, and a surface
averages the seed-to-seed scatter that picking the best single run would fit.

``tpe`` runs Optuna's tree-structured Parzen estimator, seeded: every trial is a run of the
mixes, and it adapts to their answers, so each fold's fit asks questions of its own.

Cross-validation (:func:`cross_validate`): the mixes are dealt into k folds; each fold is
predicted by factors fitted on the other folds, and the mean absolute deviation of those
held-out predictions, run, is the error a user should expect on a new mix. The factors
reported are fitted on all the mixes, with their spread over the k fold fits as their
uncertainty. The fit on all mixes runs first; with ``surface`` each fold's design is then on
disk, and a cross-validated fit costs (trials + 3) × mixes runs (design, the optimum, the
held-out predictions, the measured parameters), against about (k + 1) × trials × mixes with
``tpe``. At ``ci`` a full slump is one to two minutes a run.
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
#: the fit's methods (module docstring)
METHODS = ("surface", "tpe")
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
        law = self.fitted_on.get("rolling", "relative")
        lines = [f"# dem_orch fitted model factors (dem-run fit); apply with --model "
                 f"{Path(path).name}" + ("" if law == "relative" else f" --rolling {law}"),
                 f"version = {MODEL_VERSION}", "", "[factors]"]
        # Every digit of a factor: applied, the model then asks the fit's own runs again (a
        # factor off in the seventh digit is another state point, whose chaotic flow lands
        # anywhere in the seed scatter).
        lines += [f"{k} = {float(v)!r}" for k, v in self.factors.items()]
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
    """The best factors found, their error (run; NaN where the optimum was not run), the
    error the surfaces predicted for them (``surface`` only), and every question asked
    (factors, error, failed mixes, kind: design, optimum or trial)."""

    factors: dict[str, float]
    error: float
    trials: pd.DataFrame
    predicted_error: float = float("nan")


def fit(evaluate: Evaluate, mixes: list[str], factors: list[Factor], scene, trials: int,
        seed: int = 1, method: str = "surface", run_optimum: bool = True) -> Fit:
    """Factors minimising the error on ``mixes``, by ``method`` (one of :data:`METHODS`)
    with ``trials`` seeded questions; with ``surface``, the optimum is run when
    ``run_optimum``."""
    check_trials(method, trials, len(factors))
    if method == "surface":
        return _fit_surface(evaluate, mixes, factors, scene, trials, seed, run_optimum)
    return _fit_tpe(evaluate, mixes, factors, scene, trials, seed)


def check_trials(method: str, trials: int, n_factors: int) -> None:
    """InputError unless ``trials`` questions are enough for ``method`` with ``n_factors``:
    a response surface needs two runs more than a plane has coefficients."""
    if method not in METHODS:
        raise InputError(f"fit method {method!r} is not known; use one of {', '.join(METHODS)}")
    least = n_factors + 3 if method == "surface" else 1
    if trials < least:
        raise InputError(f"--trials {trials}: the {method} method needs at least {least} for "
                         f"{n_factors} factor{'s' * (n_factors != 1)}; raise --trials")


def _ask(evaluate: Evaluate, values: dict, mixes: list[str], scene, kind: str
         ) -> tuple[dict, dict]:
    """The answers to one question, and its row of the trials table."""
    results = evaluate(values, mixes)
    failed = sorted(m for m, r in results.items() if r is None)
    err = error({m: r for m, r in results.items() if r is not None}, scene)
    bad = bool(failed) or not math.isfinite(err)
    return results, values | {"error": float("nan") if bad else err,
                              "failed": ",".join(failed), "kind": kind}


def _no_success(trials: int) -> InputError:
    return InputError(f"every one of the {trials} trials failed (see the runs' errors); "
                      "narrow the factors' ranges")


def design(factors: list[Factor], n: int, seed: int) -> list[dict[str, float]]:
    """``n`` points of a scrambled Sobol design over the factors' ranges, log-uniform;
    the same for the same factors, ``n`` and ``seed``."""
    import warnings

    from scipy.stats import qmc

    with warnings.catch_warnings():
        # A length that is not a power of two balances the design a little less.
        warnings.simplefilter("ignore")
        u = qmc.Sobol(d=len(factors), scramble=True, seed=seed).random(n)
    lo = np.log([f.low for f in factors])
    hi = np.log([f.high for f in factors])
    return [{f.name: float(np.exp(v)) for f, v in zip(factors, lo + row * (hi - lo))}
            for row in u]


def _terms(x: np.ndarray, quadratic: bool) -> np.ndarray:
    """The response surface's regressors of log-factor rows ``x``: 1, x_i and, when
    ``quadratic``, x_i·x_j for i ≤ j."""
    cols = [np.ones(len(x))] + [x[:, i] for i in range(x.shape[1])]
    if quadratic:
        cols += [x[:, i] * x[:, j] for i in range(x.shape[1]) for j in range(i, x.shape[1])]
    return np.column_stack(cols)


@dataclass
class Surface:
    """Each mix's compared metrics as exp(polynomial in the log factors), least squares
    over the runs that gave a positive finite value. Quadratic where the runs outnumber its
    coefficients by two, linear where they outnumber the plane's by two, else that metric
    is not predicted (and drops out of the error, as a missing metric does)."""

    names: list[str]
    fits: dict[str, dict[str, tuple[np.ndarray, bool]]]

    @classmethod
    def from_runs(cls, points: list[dict], answers: list[dict], metrics: list[str]
                  ) -> "Surface":
        names = list(points[0])
        x_all = np.log([[p[n] for n in names] for p in points])
        d = len(names)
        fits: dict[str, dict] = {}
        for mix in answers[0]:
            fits[mix] = {}
            for metric in metrics:
                y = np.array([a[mix].get(metric, np.nan) if a.get(mix) else np.nan
                              for a in answers], dtype=float)
                ok = np.isfinite(y) & (y > 0)
                n = int(ok.sum())
                for quadratic, size in ((True, 1 + d + d * (d + 1) // 2), (False, 1 + d)):
                    if n >= size + 2:
                        coef, *_ = np.linalg.lstsq(_terms(x_all[ok], quadratic),
                                                   np.log(y[ok]), rcond=None)
                        fits[mix][metric] = (coef, quadratic)
                        break
        return cls(names, fits)

    def predict(self, values: dict[str, float]) -> dict[str, dict]:
        x = np.log([[values[n] for n in self.names]])
        return {mix: {metric: float(np.exp(_terms(x, quad) @ coef)[0])
                      for metric, (coef, quad) in per.items()}
                for mix, per in self.fits.items()}


def _fit_surface(evaluate, mixes, factors, scene, trials, seed, run_optimum) -> Fit:
    from scipy.optimize import minimize

    from .validate import quantities

    points = design(factors, trials, seed)
    asked = [_ask(evaluate, p, mixes, scene, "design") for p in points]
    rows = [row for _, row in asked]
    done = [(p, row) for p, row in zip(points, rows) if math.isfinite(row["error"])]
    if not done:
        raise _no_success(trials)
    surface = Surface.from_runs(points, [res for res, _ in asked],
                                list(quantities(scene).values()))
    lo = np.log([f.low for f in factors])
    hi = np.log([f.high for f in factors])

    def predicted(x):
        err = error(surface.predict({f.name: float(np.exp(v)) for f, v in zip(factors, x)}),
                    scene)
        return err if math.isfinite(err) else FAILED_ERROR

    # The error is a mean of absolute values: a derivative-free search, started from the
    # design point the surfaces rate best, inside the ranges.
    x0 = min((np.log([p[f.name] for f in factors]) for p, _ in done), key=predicted)
    res = minimize(predicted, x0, method="Powell", bounds=list(zip(lo, hi)))
    x = res.x if res.fun <= predicted(x0) else x0
    best = {f.name: float(np.exp(v)) for f, v in zip(factors, np.clip(x, lo, hi))}
    guess = predicted(np.log([best[f.name] for f in factors]))
    if not run_optimum:
        return Fit(best, float("nan"), pd.DataFrame(rows), guess)
    _, row = _ask(evaluate, best, mixes, scene, "optimum")
    rows.append(row)
    if not math.isfinite(row["error"]):
        # The surfaces' optimum failed where it was run: the best design run stands.
        best, row = min(done, key=lambda pr: pr[1]["error"])
    return Fit(best, float(row["error"]), pd.DataFrame(rows), guess)


def _fit_tpe(evaluate, mixes, factors, scene, trials, seed) -> Fit:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    rows = []

    def objective(trial):
        values = {f.name: trial.suggest_float(f.name, f.low, f.high, log=True)
                  for f in factors}
        _, row = _ask(evaluate, values, mixes, scene, "trial")
        rows.append(row)
        bad = not math.isfinite(row["error"])
        # A failed trial is infeasible to the sampler, which then learns to avoid its
        # region (a trial merely dropped would leave that region looking unexplored, and
        # TPE samples it again and again); it is never the best.
        trial.set_user_attr("failed", bad)
        trial.set_constraint("failed", 1.0 if bad else 0.0)
        return FAILED_ERROR if bad else row["error"]

    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(5, trials))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.optimize(objective, n_trials=trials)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE
            and not t.user_attrs["failed"]]
    if not done:
        raise _no_success(trials)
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
                   trials: int, k: int, seed: int = 1, fitted_on: dict | None = None,
                   method: str = "surface") -> CrossValidation:
    """Fit on all ``mixes``; then, for each of ``k`` folds, fit on the other folds and run
    that fold at the factors found (module docstring)."""
    parts = folds(mixes, k)
    final = fit(evaluate, mixes, factors, scene, trials, seed, method)
    fold_fits, held = [], {}
    for test in parts:
        train = [m for m in mixes if m not in test]
        # A fold's own optimum is not run on its training mixes: only its prediction of
        # the held-out ones is.
        f = fit(evaluate, train, factors, scene, trials, seed, method, run_optimum=False)
        fold_fits.append(f)
        held |= {m: r for m, r in evaluate(f.factors, test).items() if r is not None}
    raw = {m: r for m, r in evaluate({}, mixes).items() if r is not None}
    spread = {f.name: float(np.std([ff.factors[f.name] for ff in fold_fits], ddof=1))
              for f in factors}
    model = Model(final.factors, spread, error(held, scene), error(raw, scene),
                  (fitted_on or {}) | {"mixes": list(mixes), "folds": k, "trials": trials,
                                       "seed": seed, "method": method,
                                       "error": final.error})
    return CrossValidation(model, fold_fits, held, raw)
