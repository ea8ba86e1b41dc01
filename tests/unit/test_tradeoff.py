"""The fidelity ladder and the curve deviation, with known answers."""

import pandas as pd
import pytest

from dem_orch import tradeoff as tr
from dem_orch.fidelity import load_preset


def test_ladder_turns_one_knob_at_a_time_and_ends_with_the_reference():
    base, ref = load_preset("default"), load_preset("real")
    rungs = tr.ladder(base, ref)
    assert rungs[0].fidelity == base and rungs[-1].fidelity == ref
    for r in rungs[1:-1]:
        changed = {k for k, v in r.fidelity.as_dict().items()
                   if k != "name" and v != base.as_dict()[k]}
        assert len(changed) == 1, r


def test_a_rung_equal_to_the_reference_is_not_run_twice():
    rungs = tr.ladder(load_preset("default"), load_preset("accurate"), sizes=(1.5,))
    assert [r.knob for r in rungs].count("size scale") == 0
    assert rungs[-1].knob == "reference"


def test_mesh_rungs_only_when_asked():
    base, ref = load_preset("default"), load_preset("real")
    assert not [r for r in tr.ladder(base, ref) if r.knob == "mesh size"]
    meshes = [r.fidelity.mesh_size for r in tr.ladder(base, ref, mesh_sizes=(0.01, 0.04))
              if r.knob == "mesh size"]
    assert meshes == [0.01, 0.04]


def test_curve_deviation_is_the_largest_gap_over_the_common_times():
    ref = pd.DataFrame({"t": [0.0, 1.0, 2.0], "slump_flow": [0.2, 0.4, 0.5]})
    late = pd.DataFrame({"t": [0.0, 1.0, 1.5], "slump_flow": [0.2, 0.3, 0.4]})
    # At t = 1 the gap is 0.1 m; beyond 1.5 s the coarse run has no data and is not compared.
    assert tr.curve_deviation(late, ref, "slump_flow") == pytest.approx(0.1, abs=1e-3)


@pytest.mark.parametrize("value, shown", [("1.3,x", "'1.3,x'"), ("nan", "'nan'"),
                                          ("-1", "'-1'"), ("inf", "'inf'")])
def test_bad_ladder_options_are_refused_in_one_line(value, shown, capsys):
    from dem_orch.cli import main
    with pytest.raises(SystemExit) as exit_:
        main(["tradeoff", "--scene", "vfunnel", "--sizes", value])
    assert exit_.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == (f"dem-run: error: --sizes {shown}: expected comma-separated positive "
                    "numbers, e.g. 1.3,1.15 (or '' for none)")


def test_the_ladder_options_choose_the_rungs():
    from dem_orch.cli import _floats
    param = type("P", (), {"name": "dt_fractions"})()
    assert _floats(None, param, "0.15, 0.05") == (0.15, 0.05)
    assert _floats(None, param, "") == ()
    assert _floats(None, param, None) is None
    base, ref = load_preset("default", "vfunnel"), load_preset("accurate", "vfunnel")
    rungs = tr.ladder(base, ref, sizes=(), moduli=(), dt_fractions=(0.15,))
    assert [r.fidelity.name for r in rungs] == ["default", "dt0.15", "accurate"]


@pytest.mark.engine
def test_a_rung_its_checks_refuse_is_named_and_the_rest_is_tabled(tmp_path, monkeypatch):
    """One rung of four refused by the run's own overlap check: the table of the three others
    is printed and written, the refused rung is named, and the exit status is an error."""
    from click.testing import CliRunner

    from dem_orch import batch
    from dem_orch.cli import cli

    def fake_batch(cases, out, **_):
        done = []
        for i, c in enumerate(cases):
            if c.fidelity.dt_fraction == 0.05:
                done.append(batch.Outcome(c, None, "max overlap reached 10.4% of R"))
                continue
            run = tmp_path / f"run{i}"
            run.mkdir()
            pd.DataFrame({"t": [0.0, 1.0], "slump_flow": [0.2, 0.49 + 0.01 * i]}).to_csv(
                run / "curve.csv", index=False)
            done.append(batch.Outcome(c, {"particles": 2500, "engine_time": 60.0 + i,
                                          "slump": 0.23, "slump_flow": 0.49 + 0.01 * i,
                                          "t500": None, "run_dir": str(run)}))
        return done
    monkeypatch.setattr(batch, "run_batch", fake_batch)
    result = CliRunner().invoke(cli, ["tradeoff", "--sizes", "", "--moduli", "",
                                      "--dt-fractions", "0.15,0.05", "--out", str(tmp_path)])
    assert result.exit_code != 0
    assert "slump B1 dt0.05 seed 1: failed: max overlap reached 10.4% of R" in result.output
    assert "1 of 4 runs failed (listed above); the table above leaves them out" in \
        result.output
    (csv,) = tmp_path.glob("tradeoff-slump-B1-*.csv")
    table = pd.read_csv(csv)
    assert list(table["fidelity"]) == ["default", "dt0.15", "real"]
    # Deviations are from the reference, the last rung: 0.52 − 0.52 there, −20 mm at default.
    assert table["d_slump_flow_mm"].tolist() == pytest.approx([-30.0, -20.0, 0.0])
