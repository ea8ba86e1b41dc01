"""Regression comparison and validation statistics on inputs with known answers."""

import json

import pytest

from dem_orch import regress as rg
from dem_orch import validate as va
from dem_orch.scenes import load_scene

SLUMP = load_scene("slump")

SD = {"slump": 0.002, "slump_flow": 0.005, "t500": 0.05}


def golden(**over):
    return {"slump": 0.20, "slump_flow": 0.45, "t500": None} | over


def test_within_three_sd_passes_and_beyond_fails():
    ok = rg.compare("B1", golden(slump=0.2059), golden(), SD, SLUMP)
    assert all(c.passed for c in ok)
    bad = rg.compare("B1", golden(slump=0.2061), golden(), SD, SLUMP)
    assert [c.metric for c in bad if not c.passed] == ["slump"]


def test_t500_reached_by_one_run_only_fails_unless_near_500_mm():
    far = rg.compare("B1", golden(slump_flow=0.45, t500=1.2), golden(), SD, SLUMP)
    assert not next(c for c in far if c.metric == "t500").passed
    near = rg.compare("B1", golden(slump_flow=0.455, t500=1.2),
                      golden(slump_flow=0.495), {**SD, "slump_flow": 0.01}, SLUMP)
    assert next(c for c in near if c.metric == "t500").passed


def test_table_marks_the_failing_mix_and_metric():
    checks = rg.compare("A1", golden(), golden(), SD, SLUMP) + \
        rg.compare("B1", golden(slump_flow=0.50), golden(), SD, SLUMP)
    df = rg.table(checks, SLUMP)
    assert df.set_index("mix").loc["B1", "failed"] == "slump_flow"
    assert df.set_index("mix").loc["A1", "pass"]
    assert df.set_index("mix").loc["B1", "Δslump_flow"] == pytest.approx(50.0)


def test_pooled_scatter_of_known_samples(tmp_path):
    # Two mixes, two seeds each: within-mix variances 0.5e-6 and 2e-6 (m²) pool to 1.25e-6.
    runs = {"A1": [golden(slump=0.200), golden(slump=0.201)],
            "B1": [golden(slump=0.300), golden(slump=0.302)]}
    data = rg.write_scatter(tmp_path / "s.json", runs, "cmd", {"engine": "x"})
    assert data["sd"]["slump"] == pytest.approx(1.25e-6 ** 0.5)
    assert data["sd"]["slump_flow"] == 0.0
    assert json.loads((tmp_path / "s.json").read_text())["command"] == "cmd"


def test_validation_deviation_and_rank_correlation():
    # The published B1 values at 4.0 s are the final ones (201 / 449 mm), not the 0.9 s point.
    results = {"A1": {"slump": 0.21, "slump_flow": 0.464 * 1.1},
               "B1": {"slump": 0.201 * 0.9, "slump_flow": 0.449},
               "C1": {"slump": 0.197, "slump_flow": 0.437 * 1.2}}
    df = va.compare(results, SLUMP)
    b1 = df[(df["mix"] == "B1") & (df["quantity"] == "slump_flow")].iloc[0]
    assert b1["measured"] == pytest.approx(0.449) and b1["deviation"] == pytest.approx(0.0)
    assert df[(df["mix"] == "B1") & (df["quantity"] == "slump")]["deviation"].iloc[0] == \
        pytest.approx(-0.1)
    stats = va.statistics(df).set_index("quantity")
    assert stats.loc["slump_flow", "mean_abs_deviation"] == pytest.approx((0.1 + 0 + 0.2) / 3)
    # measured order C1 < B1 < A1 for slump flow; simulated 0.5244, 0.449, 0.5104: B1 lowest
    assert stats.loc["slump_flow", "rank_correlation"] == pytest.approx(-0.5)
    # simulated 0.449–0.5244 against measured 0.437–0.464
    assert stats.loc["slump_flow", "range_ratio"] == pytest.approx((0.5244 - 0.449) /
                                                                   (0.464 - 0.437))
    # slump: simulated 0.1809–0.21, measured 0.197–0.21
    assert stats.loc["slump", "range_ratio"] == pytest.approx((0.21 - 0.1809) / (0.21 - 0.197))


def test_validation_ignores_mixes_without_published_values():
    df = va.compare({"A3": {"slump": 0.2, "slump_flow": 0.4}}, SLUMP)
    assert df.empty


@pytest.mark.engine
def test_validate_reports_the_finished_runs_when_one_fails(tmp_path, monkeypatch):
    """One failed run of six: the table of the five others is printed and written, the
    failure is listed, and the exit status is an error naming it."""
    from click.testing import CliRunner

    from dem_orch import batch
    from dem_orch.cli import cli

    def fake_batch(cases, out, **_):
        done = []
        for i, c in enumerate(cases):
            if c.mix.name == "A2":
                done.append(batch.Outcome(c, None, "max overlap reached 11% of R"))
            else:
                done.append(batch.Outcome(c, {"slump": 0.20 + 0.01 * i,
                                              "slump_flow": 0.45 + 0.01 * i, "t500": None}))
        return done
    monkeypatch.setattr(batch, "run_batch", fake_batch)
    result = CliRunner().invoke(cli, ["validate", "--mixes", "A1,A2,B1,B2,C1,C3",
                                      "--out", str(tmp_path)])
    assert result.exit_code != 0
    assert "slump A2 ci seed 1: failed: max overlap reached 11% of R" in result.output
    assert "rank_ceiling: the highest rank correlation a model can reach" in result.output
    assert "1 of 6 runs failed (listed above); the tables above leave them out" in \
        result.output
    table = (tmp_path / next(p.name for p in tmp_path.glob("validate-slump-*-stats.csv")))
    stats = {row.split(",")[0]: row.split(",")[1] for row in table.read_text().split()[1:]}
    assert stats["slump_flow"] == "5" and "A2" not in (tmp_path / table.name.replace(
        "-stats.csv", ".csv")).read_text()


@pytest.mark.engine
def test_validate_leaves_out_a_run_whose_fill_arched(tmp_path, monkeypatch):
    """C1's fill arched (its cone 60 mm short of full): its slump would count the void, so
    the tables leave C1 out, the run is named, and the exit status is an error."""
    from click.testing import CliRunner

    from dem_orch import batch
    from dem_orch.cli import cli

    def fake_batch(cases, out, **_):
        return [batch.Outcome(c, {"slump": 0.20 + 0.01 * i, "slump_flow": 0.45 + 0.01 * i,
                                  "t500": None, "fill_complete": c.mix.name != "C1",
                                  "initial_top": 0.24 if c.mix.name == "C1" else 0.30})
                for i, c in enumerate(cases)]
    monkeypatch.setattr(batch, "run_batch", fake_batch)
    result = CliRunner().invoke(cli, ["validate", "--mixes", "A1,B1,C1,C3",
                                      "--out", str(tmp_path)])
    assert result.exit_code != 0
    assert "slump C1 ci seed 1: left out: the cone was not full when the lift started (heap " \
        "top 240 mm, cone 300 mm)" in result.output
    assert "1 of 4 runs left out for a caveat (listed above); the tables above leave them out" \
        in result.output
    (table,) = tmp_path.glob("validate-slump-ci-*[!s].csv")
    assert "C1" not in table.read_text() and "C3" in table.read_text()


def test_validate_over_seeds_compares_each_mix_by_its_mean(tmp_path, monkeypatch):
    """Two seeds a mix, B1's 10 mm apart: the table holds their mean, the header names the
    seeds, and the files say which seeds they average."""
    from click.testing import CliRunner

    from dem_orch import batch
    from dem_orch.cli import cli

    def fake_batch(cases, out, **_):
        return [batch.Outcome(c, {"slump": 0.200, "slump_flow": 0.440 + 0.010 * (c.seed - 1),
                                  "t500": None, "arched": False}) for c in cases]
    monkeypatch.setattr(batch, "run_batch", fake_batch)
    result = CliRunner().invoke(cli, ["validate", "--mixes", "B1,C1", "--seeds", "1,2",
                                      "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "each mix the mean of seeds 1,2" in result.output
    (table,) = tmp_path.glob("validate-slump-ci-*-seeds1_2.csv")
    rows = {tuple(r.split(",")[:2]): float(r.split(",")[2]) for r in table.read_text().split()[1:]}
    assert rows[("B1", "slump_flow")] == pytest.approx(0.445)
    assert rows[("C1", "slump")] == pytest.approx(0.200)
    one = CliRunner().invoke(cli, ["validate", "--mixes", "B1,C1", "--seeds", "2",
                                   "--out", str(tmp_path)])
    assert one.exit_code == 0 and "; seed 2\n" in one.output, one.output
    assert list(tmp_path.glob("validate-slump-ci-*-seeds2.csv"))
    bad = CliRunner().invoke(cli, ["validate", "--seeds", "1,x", "--out", str(tmp_path)])
    assert bad.exit_code != 0 and "--seeds '1,x': expected comma-separated integers" in \
        bad.output


def _validate_with_model(tmp_path, monkeypatch, fitted_on, *extra):
    """``validate`` of B1 and C1 with a model fitted on ``fitted_on``, every run answered
    alike by a stand-in batch, for each argument list of ``extra``: their outputs."""
    from click.testing import CliRunner

    from dem_orch import batch
    from dem_orch.cli import cli
    from dem_orch.fit import Model

    def fake_batch(cases, out, **_):
        return [batch.Outcome(c, {"slump": 0.200, "slump_flow": 0.450, "t500": None,
                                  "arched": False}) for c in cases]
    monkeypatch.setattr(batch, "run_batch", fake_batch)
    path = tmp_path / "m.toml"
    Model({"gamma": 1.2}, held_out_error=0.04, fitted_on=fitted_on).write(path)
    args = ["validate", "--mixes", "B1,C1", "--model", str(path), "--out", str(tmp_path)]
    results = [CliRunner().invoke(cli, args + list(e)) for e in extra]
    assert all(r.exit_code == 0 for r in results), [r.output for r in results]
    return [r.output for r in results]


def test_validate_names_the_preset_a_model_was_fitted_at_when_applied_at_another(
        tmp_path, monkeypatch):
    same, other = _validate_with_model(tmp_path, monkeypatch, {"preset": "ci"},
                                       ["--preset", "ci"], ["--preset", "default"])
    assert "held-out error 4.0 %\n" in same and "fitted at" not in same
    assert "held-out error 4.0 % (fitted at preset ci)\n" in other


@pytest.mark.engine("liggghts")
def test_validate_names_the_engine_a_model_was_fitted_on_when_applied_to_another(
        tmp_path, monkeypatch):
    engine = ["--engine", "liggghts"]
    same_preset, other = _validate_with_model(
        tmp_path, monkeypatch, {"preset": "ci", "engine": "lammps-20210929u2"},
        engine, engine + ["--preset", "default"])
    assert "held-out error 4.0 % (fitted on lammps-20210929u2)\n" in same_preset
    assert "held-out error 4.0 % (fitted at preset ci, on lammps-20210929u2)\n" in other
