"""The rank correlation's ceiling: the best any model monotone in the stiffening parameters
can rank the mixes, on inputs whose answer is derived by hand."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import spearmanr

from dem_orch import validate as va
from dem_orch.experiments import load_experiments
from dem_orch.mixes import load_mix
from dem_orch.scenes import load_scene


def params(*rows):
    return pd.DataFrame([dict(zip(va.STIFFENING, r)) for r in rows])


def test_two_pairs_that_each_forbid_one_direction():
    # Q is stiffer than P in every parameter, T than S; the pairs are not comparable with
    # each other. Measured P 1, Q 2, S 4, T 3. A model falling with stiffness must rank P
    # above Q: at best (2, 1, 4, 3), Σd² = 2, ρ = 1 − 6·2/(4·15) = 0.8. One rising with it
    # must rank S below T: at best (1, 2, 3, 4), again 0.8.
    p = params((.1,) * 5, (.2,) * 5, (.3, .05, .3, .05, .3), (.4, .06, .4, .06, .4))
    assert sorted(va.stiffer_pairs(p)) == [(0, 1), (2, 3)]
    assert va.rank_ceiling([1, 2, 4, 3], p) == pytest.approx(0.8)


def test_no_comparable_pair_leaves_every_order_open():
    p = params((.1, .2, .1, .2, .1), (.2, .1, .2, .1, .2), (.15, .15, .3, .05, .15))
    assert va.stiffer_pairs(p) == []
    assert va.rank_ceiling([3, 1, 2], p) == pytest.approx(1.0)


def test_too_few_or_all_equal_measurements_have_no_ceiling():
    assert math.isnan(va.rank_ceiling([1, 2], params((.1,) * 5, (.2,) * 5)))
    assert math.isnan(va.rank_ceiling([2, 2, 2], params((.1,) * 5, (.2,) * 5, (.3,) * 5)))


def test_the_studys_slumps_against_its_measured_parameters():
    # C3 is less stiff than A1 in every measured friction and in its cohesion, yet slumped
    # less (201 against 210 mm): any model that slumps less as a mix gets stiffer ranks C3
    # above A1. The best order left is A2 > B2 > C3 > A1 > B1 > C1: model ranks (A1 … C3)
    # 3, 6, 2, 5, 1, 4 against the measured 4, 6, 2.5, 5, 1, 2.5 (B1 and C3 tie at 201 mm),
    # ρ = 15.5 / √(17.5 · 17). The slump flows obey every pair: ceiling 1.
    mixes = ["A1", "A2", "B1", "B2", "C1", "C3"]
    p = params(*[[getattr(load_mix(m), k) for k in va.STIFFENING] for m in mixes])
    assert (mixes.index("C3"), mixes.index("A1")) in va.stiffer_pairs(p)
    slump = [210, 227, 201, 211, 197, 201]
    assert va.rank_ceiling(slump, p) == pytest.approx(15.5 / math.sqrt(17.5 * 17))
    assert va.rank_ceiling([464, 506, 449, 486, 437, 501], p) == pytest.approx(1.0)


def test_statistics_carry_the_ceiling_when_given_the_mixes():
    # C3 is less stiff than A1 and B1, A1 than B1: a model whose slump falls with stiffness
    # ranks them B1 < A1 < C3 (1, 2, 3 for A1, B1, C3: 2, 1, 3), one whose slump rose with
    # it the other way round. Against measured slumps of 210, 201 and 205 mm (ranks 3, 1, 2)
    # the first gives ρ = 0.5, the second −0.5.
    names = ["A1", "B1", "C3"]
    assert va.stiffer_pairs(params(*[[getattr(load_mix(m), k) for k in va.STIFFENING]
                                     for m in names])) == [(0, 1), (2, 0), (2, 1)]
    exp = load_experiments()
    measured = exp[(exp["quantity"] == "slump") & exp["mix"].isin(names)]
    results = {m: {"slump": s, "slump_flow": s + 0.25} for m, s in zip(names, [.21, .2, .22])}
    df = va.compare(results, load_scene("slump"))
    df.loc[(df["quantity"] == "slump") & (df["mix"] == "C3"), "measured"] = 0.205
    assert len(df[df["quantity"] == "slump"]) == len(measured["mix"].unique()) == 3
    stats = va.statistics(df, {m: load_mix(m) for m in names}).set_index("quantity")
    assert stats.loc["slump", "rank_ceiling"] == pytest.approx(0.5)
    assert "rank_ceiling" not in va.statistics(df).columns


@settings(max_examples=60, deadline=None)
@given(n=st.integers(3, 7), seed=st.integers(0, 2 ** 32 - 1), sign=st.sampled_from([1, -1]))
def test_no_monotone_model_ranks_above_the_ceiling(n, seed, sign):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.05, 0.4, size=(n, len(va.STIFFENING)))
    # Correlated parameters, as the mixes' are, so that many pairs are comparable.
    x = 0.5 * x + 0.5 * x[:, :1]
    measured = rng.integers(0, 5, size=n)
    if np.ptp(measured) == 0:
        return
    p = params(*x.tolist())
    ceiling = va.rank_ceiling(measured, p)
    assert ceiling <= 1.0 + 1e-12
    w = rng.dirichlet(np.ones(len(va.STIFFENING)))
    model = sign * (x @ w)
    assert spearmanr(model, measured).statistic <= ceiling + 1e-9
