"""A case that starts from another mix's fill, on the real engine (half-size slump, test
preset): the fill mix's run comes first, or is reused; the case's grains are that run's at
t = 0, re-settled with its own contacts in a stage shorter than a fill."""

import json
from dataclasses import replace
from pathlib import Path

import pytest

from dem_orch.batch import run_batch
from dem_orch.dumps import iter_frames
from dem_orch.mixes import load_mix
from dem_orch.run import run_case

pytestmark = pytest.mark.engine


@pytest.fixture(scope="module")
def shared(first_lammps, make_case, tmp_path_factory):
    """A1 on B1's fill, B1 itself and A1 on its own fill, in one batch (one job: the test
    workers have the cores)."""
    root = tmp_path_factory.mktemp("fill")
    b1 = make_case(first_lammps)
    a1 = make_case(first_lammps, mix="A1")
    cases = [replace(a1, fill_mix=b1.mix), b1, a1]
    outcomes = run_batch(cases, root, jobs=1)
    assert [o.error for o in outcomes] == [None] * 3
    m = {o.case.mix.name + ("-on-B1" if o.case.fill_mix else ""): o.metrics for o in outcomes}
    return root, m


def test_the_fill_mix_runs_once_and_is_an_ordinary_run(shared):
    root, m = shared
    assert len(list(root.glob("slump_small-B1-test-*"))) == 1
    assert "-fill" not in Path(m["B1"]["run_dir"]).name
    assert len(list(root.glob("slump_small-A1-fillB1-test-*"))) == 1


def test_the_case_starts_from_the_fill_mix_grains_at_t0(shared):
    _, m = shared
    first = next(iter_frames(Path(m["B1"]["run_dir"]) / "frames.dump"))
    # Every grain the fill mix had at t = 0 is placed; the strike-off finds none above the
    # cone, or a grain's worth at most. On its own fill, A1 starts from the loose placement,
    # which its strike-off cuts down.
    assert m["A1-on-B1"]["particles_placed"] == len(first)
    assert len(first) - m["A1-on-B1"]["particles"] <= 2
    assert m["A1"]["particles_placed"] != len(first)


def test_the_resettle_is_shorter_than_the_fill(shared):
    _, m = shared
    settle = m["A1-on-B1"]["stages"]["fill"]
    for mix in ("A1", "B1"):
        own = m[mix]["stages"]["fill"]
        assert settle["end"] - settle["start"] < own["end"] - own["start"]


def test_the_mix_on_another_fill_keeps_a_heap(shared, check_small_heap):
    _, m = shared
    check_small_heap(m["A1-on-B1"])


def test_another_fill_moves_the_answer_as_another_seed_does(shared):
    """A1 on its own fill and on B1's: two packings of one size distribution, like two seeds.
    Their difference has √2 times the seed sd (slump 3.8 mm, slump flow 6.1 mm at this scale,
    cases/goldens/scatter-slump_small-test-*); four of those bound it."""
    _, m = shared
    own, shared_ = m["A1"], m["A1-on-B1"]
    bound = 4 * 2 ** 0.5
    assert abs(own["slump"] - shared_["slump"]) < bound * 0.0038
    assert abs(own["slump_flow"] - shared_["slump_flow"]) < bound * 0.0061


def test_a_second_call_reuses_both_runs(shared, first_lammps, make_case):
    root, m = shared
    b1 = make_case(first_lammps)
    again = run_case(replace(b1, mix=load_mix("A1"), fill_mix=b1.mix), root, progress=False)
    assert again.get("cached") is True
    assert again["slump_flow"] == m["A1-on-B1"]["slump_flow"]
    state = json.loads((Path(again["run_dir"]) / "state.json").read_text())
    assert state["fill_mix"]["name"] == "B1"
