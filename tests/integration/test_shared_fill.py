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
    """A1 and C3 on B1's fill, with B1 itself, in one batch."""
    root = tmp_path_factory.mktemp("fill")
    b1 = make_case(first_lammps)
    cases = [replace(b1, mix=load_mix(m), fill_mix=b1.mix) for m in ("A1", "C3")] + [b1]
    outcomes = run_batch(cases, root, jobs=2)
    assert [o.error for o in outcomes] == [None] * 3
    return root, {o.case.mix.name: o.metrics for o in outcomes}


def test_the_fill_mix_runs_once_and_is_an_ordinary_run(shared):
    root, m = shared
    assert len(list(root.glob("slump_small-B1-test-*"))) == 1
    assert "-fill" not in Path(m["B1"]["run_dir"]).name
    assert len(list(root.glob("slump_small-A1-fillB1-test-*"))) == 1


def test_the_case_starts_from_the_fill_mix_grains_at_t0(shared):
    root, m = shared
    first = next(iter_frames(Path(m["B1"]["run_dir"]) / "frames.dump"))
    for mix in ("A1", "C3"):
        # Every grain the fill mix had at t = 0 is placed; the strike-off finds none above
        # the cone, or a grain's worth at most.
        assert m[mix]["particles_placed"] == len(first)
        assert len(first) - m[mix]["particles"] <= 2


def test_the_resettle_is_shorter_than_the_fill(shared):
    _, m = shared
    fill = m["B1"]["stages"]["fill"]
    for mix in ("A1", "C3"):
        own = m[mix]["stages"]["fill"]
        assert own["end"] - own["start"] < fill["end"] - fill["start"]


def test_each_mix_keeps_its_own_heap(shared, check_small_heap):
    _, m = shared
    for mix in ("A1", "C3"):
        check_small_heap(m[mix])


def test_another_fill_moves_the_answer_as_another_seed_does(shared, first_lammps, make_case,
                                                             tmp_path):
    """A1 on its own fill and on B1's: two packings of one size distribution, like two seeds.
    Their difference has √2 times the seed sd (slump 3.8 mm, slump flow 6.1 mm at this scale,
    cases/goldens/scatter-slump_small-test-*); four of those bound it."""
    _, m = shared
    own = run_case(make_case(first_lammps, mix="A1"), tmp_path, progress=False)
    bound = 4 * 2 ** 0.5
    assert abs(own["slump"] - m["A1"]["slump"]) < bound * 0.0038
    assert abs(own["slump_flow"] - m["A1"]["slump_flow"]) < bound * 0.0061


def test_a_second_call_reuses_both_runs(shared, first_lammps, make_case):
    root, m = shared
    b1 = make_case(first_lammps)
    again = run_case(replace(b1, mix=load_mix("A1"), fill_mix=b1.mix), root, progress=False)
    assert again.get("cached") is True
    assert again["slump_flow"] == m["A1"]["slump_flow"]
    state = json.loads((Path(again["run_dir"]) / "state.json").read_text())
    assert state["fill_mix"]["name"] == "B1"
