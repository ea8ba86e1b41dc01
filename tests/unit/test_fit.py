"""The fit of model factors and its cross-validation, on a response whose best factor is
known; the model file; the refusals."""

import pytest

from dem_orch import fit as ft
from dem_orch.errors import InputError
from dem_orch.experiments import load_experiments
from dem_orch.mixes import load_mix
from dem_orch.scenes import load_scene
from dem_orch.validate import quantities

SCENE = load_scene("slump")
WANTED = quantities(SCENE)                      # experiment quantity → metric
EXP = load_experiments()
EXP = EXP[(EXP["test"] == "slump") & EXP["time_s"].isna()]
MIXES = sorted(set(EXP["mix"]) - {"B1"})        # B1's final values have a time


def measured(mix):
    rows = EXP[EXP["mix"] == mix]
    return {WANTED[q]: v for q, v in zip(rows["quantity"], rows["value"])}


def response(calls=None, bias=1.1, power=-0.5, unstable_above=None):
    """A model 10 % high on every mix that a factor g on γ brings down as g^power: its
    error vanishes at g = bias^(1/-power) (1.21 here). Above ``unstable_above`` every run
    fails, as an unstable setting's would."""
    def evaluate(values, mixes):
        if calls is not None:
            calls.append((dict(values), list(mixes)))
        g = values.get("gamma", 1.0)
        failing = unstable_above is not None and g > unstable_above
        return {m: None if failing else
                {k: v * bias * g ** power for k, v in measured(m).items()} for m in mixes}
    return evaluate


def test_the_fit_finds_the_factor_that_removes_the_bias():
    for method, trials in (("surface", 8), ("tpe", 30)):
        f = ft.fit(response(), MIXES, [ft.Factor("gamma", 0.25, 4.0)], SCENE, trials=trials,
                   method=method)
        assert f.factors["gamma"] == pytest.approx(1.21, rel=0.05), method
        assert f.error < 0.01
        # The surface method runs its optimum after the design.
        assert len(f.trials) == trials + (method == "surface")
        assert set(f.trials.columns) == {"gamma", "error", "failed", "kind"}


def test_cross_validation_predicts_held_out_mixes_and_reports_the_raw_error():
    calls = []
    n = 8
    cv = ft.cross_validate(response(calls), MIXES, [ft.Factor("gamma", 0.25, 4.0)], SCENE,
                           trials=n, k=3)
    m = cv.model
    assert m.raw_error == pytest.approx(0.1)
    assert m.held_out_error < 0.005
    assert m.factors["gamma"] == pytest.approx(1.21, rel=0.01)
    assert m.spread["gamma"] < 0.01
    assert m.fitted_on["mixes"] == MIXES and m.fitted_on["folds"] == 3
    assert m.fitted_on["method"] == "surface"
    key = lambda v: tuple(sorted(v.items()))  # noqa: E731
    # The questions in order: the full fit's design on every mix and its optimum; then
    # per fold its design on the other folds' mixes and its optimum on its own mixes only;
    # last the measured parameters.
    design = [key(v) for v, _ in calls[:n]]
    assert len(set(design)) == n and all(mx == MIXES for _, mx in calls[:n + 1])
    at = n + 1
    for part, f in zip(ft.folds(MIXES, 3), cv.fold_fits):
        train = [mx for mx in MIXES if mx not in part]
        assert [key(v) for v, _ in calls[at:at + n]] == design
        assert all(mx == train for _, mx in calls[at:at + n])
        assert calls[at + n] == (f.factors, part)
        assert f.error != f.error and f.predicted_error < 0.01    # not run there: NaN
        at += n + 1
    assert calls[at:] == [({}, MIXES)]


def test_the_surfaces_average_the_scatter_that_picking_the_best_run_would_fit():
    """The same response with a seed-to-seed scatter of 3 % on every run: the surfaces'
    optimum is near 1.21, closer than the best single design run."""
    import numpy as np
    rng = np.random.default_rng(7)
    clean = response()

    def noisy(values, mixes):
        return {m: {k: v * (1 + 0.03 * rng.standard_normal()) for k, v in r.items()}
                for m, r in clean(values, mixes).items()}
    f = ft.fit(noisy, MIXES, [ft.Factor("gamma", 0.25, 4.0)], SCENE, trials=16)
    design = f.trials[f.trials["kind"] == "design"]
    best_run = design.loc[design["error"].idxmin(), "gamma"]
    assert f.factors["gamma"] == pytest.approx(1.21, rel=0.05)
    assert abs(np.log(f.factors["gamma"] / 1.21)) < abs(np.log(best_run / 1.21))


def test_an_unknown_method_is_refused_in_one_line():
    with pytest.raises(InputError, match="fit method 'grid' is not known; use one of "
                                         "surface, tpe"):
        ft.fit(response(), MIXES, [ft.Factor("gamma", 0.25, 4.0)], SCENE, trials=3,
               method="grid")
    with pytest.raises(InputError, match="--trials 4: the surface method needs at least 5 "
                                         "for 2 factors; raise --trials"):
        ft.fit(response(), MIXES, [ft.Factor("gamma", 0.25, 4.0), ft.Factor("mu_r", 0.5, 2)],
               SCENE, trials=4)


def test_a_trial_with_a_failed_run_is_recorded_and_the_search_goes_on():
    f = ft.fit(response(unstable_above=2.0), MIXES, [ft.Factor("gamma", 0.25, 4.0)], SCENE,
               trials=20)
    failed = f.trials[f.trials["failed"] != ""]
    assert len(failed) and (failed["gamma"] > 2.0).all()
    assert failed["failed"].iloc[0] == ",".join(MIXES)
    assert f.factors["gamma"] <= 2.0 and f.error < 0.05
    with pytest.raises(InputError, match="every one of the 4 trials failed"):
        ft.fit(response(unstable_above=0.1), MIXES, [ft.Factor("gamma", 0.25, 4.0)], SCENE,
               trials=4)


def test_the_model_file_round_trips_and_scales_the_mix(tmp_path):
    m = ft.Model({"gamma": 1.5, "mu_r": 0.8}, {"gamma": 0.1, "mu_r": 0.05}, 0.04, 0.12,
                 {"scene": "slump", "mixes": ["A1", "B2"], "folds": 2})
    path = tmp_path / "calibrated.toml"
    m.write(path)
    back = ft.Model.load(path)
    assert back.factors == pytest.approx(m.factors) and back.spread == pytest.approx(m.spread)
    assert (back.held_out_error, back.raw_error) == pytest.approx((0.04, 0.12))
    assert back.fitted_on == m.fitted_on
    b1 = load_mix("B1")
    scaled = back.apply(b1)
    assert scaled.gamma == pytest.approx(1.5 * b1.gamma)
    assert (scaled.mu_r_pp, scaled.mu_r_pw) == pytest.approx((0.8 * b1.mu_r_pp,
                                                              0.8 * b1.mu_r_pw))
    assert (scaled.mu_s_pp, scaled.e_pp) == (b1.mu_s_pp, b1.e_pp)


def test_the_model_file_keeps_every_digit_of_a_fitted_factor(tmp_path):
    # A factor as the optimiser leaves it: read back, it must scale a mix to the very
    # parameters the fit ran, or the model's runs are other state points than the fit's.
    fitted = {"gamma": 1.0139906418820345, "mu_r": 3.5142226010791}
    ft.Model(fitted).write(tmp_path / "m.toml")
    back = ft.Model.load(tmp_path / "m.toml")
    assert back.factors == fitted
    assert back.apply(load_mix("A1")) == ft.Model(fitted).apply(load_mix("A1"))


@pytest.mark.parametrize("spec, words", [
    ("gamma", "give name=low:high"), ("gamma=2:1", "out of order"),
    ("viscosity=0.5:2", "unknown factor 'viscosity'"), ("gamma=0:2", "out of order")])
def test_a_bad_factor_is_refused_in_one_line(spec, words):
    with pytest.raises(InputError, match=words):
        ft.Factor.parse(spec)


def test_a_scale_that_leaves_a_parameters_range_is_refused():
    with pytest.raises(InputError, match=r"e_p[pw] = .* is out of range"):
        ft.Model({"e": 5.0}).apply(load_mix("B1"))


@pytest.mark.parametrize("text, words", [
    ("version = 2\n[factors]\ngamma = 1.2\n", "version 2"),
    ("version = 1\n[factors]\ngamma = -1\n", "gamma = -1 is out of range"),
    ("version = 1\n[factors\n", "unreadable")])
def test_a_damaged_model_file_is_refused(tmp_path, text, words):
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=words):
        ft.Model.load(path)


@pytest.mark.parametrize("args, words", [
    (["--factor", "viscosity=1:2"], "unknown factor 'viscosity'"),
    (["--factor", "gamma=0.5:2", "--mixes", "A3,B1"], "mixes A3 have no experiments"),
    (["--factor", "gamma=0.5:2", "--folds", "9"], "--folds 9: needs 2 to 6"),
    (["--factor", "gamma=0.5:2", "--trials", "3"], "--trials 3: the surface method needs "
                                                   "at least 4 for 1 factor")])
def test_the_command_refuses_a_bad_fit_before_any_run(args, words, tmp_path):
    from click.testing import CliRunner

    from dem_orch.cli import cli
    result = CliRunner().invoke(cli, ["fit", "--out", str(tmp_path), *args])
    assert result.exit_code != 0 and words in result.output, result.output
    assert not list(tmp_path.iterdir())


@pytest.mark.engine("lammps")
def test_a_model_scales_every_mix_of_a_batch_and_its_runs_are_runs_of_their_own(tmp_path):
    from dem_orch import cli
    path = tmp_path / "calibrated.toml"
    ft.Model({"gamma": 2.0}).write(path)
    raw = cli._batch_cases("A1,B1", "test", "slump_small", "lammps", None, None)
    fitted = cli._batch_cases("A1,B1", "test", "slump_small", "lammps", None, None,
                              model=cli._model(path))
    for r, f in zip(raw, fitted):
        assert f.mix.name == r.mix.name and f.mix.gamma == pytest.approx(2 * r.mix.gamma)
        assert f.mix.mu_s_pp == r.mix.mu_s_pp
        assert f.directory(tmp_path) != r.directory(tmp_path)


@pytest.mark.parametrize("fitted_on, rolling, refused", [
    ({}, "relative", False),                         # files from before the law was recorded
    ({}, "own-spin", True),
    ({"rolling": "own-spin"}, "own-spin", False),
    ({"rolling": "own-spin"}, "relative", True)])
def test_a_model_is_applied_only_with_the_rolling_law_it_was_fitted_with(tmp_path, fitted_on,
                                                                        rolling, refused):
    from dem_orch import cli
    path = tmp_path / "calibrated.toml"
    ft.Model({"mu_r": 2.0}, fitted_on=fitted_on).write(path)
    header = path.read_text().splitlines()[0]
    assert header.endswith("--rolling own-spin") == (fitted_on.get("rolling") == "own-spin")
    if refused:
        law = fitted_on.get("rolling", "relative")
        with pytest.raises(InputError, match=f"fitted with --rolling {law}; run with"):
            cli._model(path, rolling)
    else:
        assert cli._model(path, rolling).factors == {"mu_r": 2.0}
