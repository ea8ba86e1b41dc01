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
