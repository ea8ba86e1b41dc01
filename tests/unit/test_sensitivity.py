"""The Morris screening on results whose answer is known: for a linear response
y = Σ c_i·x_i every elementary effect of factor i is c_i times its range, so μ* = |c_i|·range,
μ = c_i·range and σ = 0; a factor the response ignores gets μ* = 0. No engine runs here."""

import numpy as np
import pandas as pd
import pytest

from dem_orch import sensitivity as se
from dem_orch.mixes import MIX_NAME, load_mix, load_mixes

MIXES = load_mixes()
COEFFICIENTS = {"mu_s_pp": -0.4, "mu_r_pp": -0.2, "gamma": 0.05, "e_pp": 0.01}


def test_ranges_centre_on_the_mixes_and_reach_beyond_them():
    for f in se.factors(MIXES):
        values = [getattr(m, f.name) for m in MIXES.values()]
        assert f.low == pytest.approx(0.5 * np.mean(values))
        assert f.high == pytest.approx(1.5 * np.mean(values))
        assert f.low < f.mix_low == min(values) <= f.mix_high == max(values) < f.high
        assert 0 < f.share < 1


def test_the_design_gives_valid_mixes_within_the_ranges():
    fs = se.factors(MIXES)
    rows = se.design(fs, trajectories=4, seed=3)
    assert rows.shape == (4 * (len(fs) + 1), len(fs))
    mixes = se.sample_mixes(load_mix("B1"), fs, rows)
    assert len({m.name for m in mixes}) == len(rows)
    assert all(MIX_NAME.fullmatch(m.name) for m in mixes)
    for m, row in zip(mixes, rows):
        for f, v in zip(fs, row):
            assert f.low <= getattr(m, f.name) == v <= f.high
    # The same seed, the same design: a second invocation finds the runs in the cache.
    assert np.array_equal(rows, se.design(fs, trajectories=4, seed=3))


def test_a_linear_response_gives_its_coefficients_times_the_ranges():
    fs = se.factors(MIXES)
    rows = se.design(fs, trajectories=6, seed=1)
    names = [f.name for f in fs]
    y = sum(c * rows[:, names.index(n)] for n, c in COEFFICIENTS.items())
    results = pd.DataFrame({"flow": y, "twice": 2 * y})
    table = se.indices(fs, rows, results, ["flow", "twice"])
    flow = table[table["metric"] == "flow"].set_index("factor")
    for f in fs:
        c = COEFFICIENTS.get(f.name, 0.0)
        assert flow.loc[f.name, "mu_star"] == pytest.approx(abs(c) * (f.high - f.low), abs=1e-9)
        assert flow.loc[f.name, "mu"] == pytest.approx(c * (f.high - f.low), abs=1e-9)
        assert flow.loc[f.name, "sigma"] == pytest.approx(0.0, abs=1e-9)
        assert flow.loc[f.name, "over_the_mixes"] == pytest.approx(
            abs(c) * (f.mix_high - f.mix_low), abs=1e-9)
    ranges = {f.name: f.high - f.low for f in fs}
    expected = sorted(COEFFICIENTS, key=lambda n: -abs(COEFFICIENTS[n]) * ranges[n])
    assert list(flow.sort_values("rank").index[:4]) == expected
    twice = table[table["metric"] == "twice"].set_index("factor")
    assert np.allclose(twice["mu_star"], 2 * flow["mu_star"])


def test_the_plot_is_written(tmp_path):
    fs = se.factors(MIXES)
    rows = se.design(fs, trajectories=3, seed=1)
    y = rows[:, 0] * 0.1
    table = se.indices(fs, rows, pd.DataFrame({"slump_flow": y}), ["slump_flow"])
    path = tmp_path / "s.png"
    se.plot(table, {"slump_flow": ("slump flow", 1e3, "mm")}, path, "title")
    assert path.stat().st_size > 10_000


def test_the_noise_floor_is_what_pure_scatter_gives(tmp_path):
    """A response of no effect plus seed scatter (sd 6 mm): its μ* comes out near the floor."""
    fs = se.factors(MIXES)
    rows = se.design(fs, trajectories=400, seed=2)
    y = np.random.default_rng(5).normal(0.25, 0.006, len(rows))
    table = se.indices(fs, rows, pd.DataFrame({"flow": y}), ["flow"])
    assert table["mu_star"].to_numpy() == pytest.approx(se.noise_floor(0.006), rel=0.1)
