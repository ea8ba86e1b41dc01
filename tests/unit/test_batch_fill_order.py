"""A batch holds the cases that start from another case's fill until that case is done, so
that no worker runs a fill twice or waits idle on its lock."""

from concurrent.futures import Future

from dem_orch import batch
from dem_orch.mixes import load_mix

from test_run_identity import case


class Recording:
    """An executor that runs each task at once, in the order submitted."""

    def __init__(self, jobs):
        self.order = []

    def submit(self, fn, *args, **kwargs):
        c = args[0]
        self.order.append(c.mix.name)
        fut = Future()
        fut.set_result({"mix": c.mix.name})
        return fut

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_cases_on_a_shared_fill_wait_for_its_source(tmp_path, monkeypatch):
    b1 = load_mix("B1")
    cases = [case(mix=load_mix(n), fill_mix=b1) for n in ("A1", "A2", "B1", "C3")]
    waiting = batch._waiting_for_fill(cases)
    assert waiting == {2: [0, 1, 3]}
    pools = []

    def factory(jobs):
        pools.append(Recording(jobs))
        return pools[0]
    outcomes = batch.run_batch(cases, tmp_path, jobs=2, executor_factory=factory)
    assert pools[0].order[0] == "B1"
    assert sorted(pools[0].order) == ["A1", "A2", "B1", "C3"]
    # Results come back in the order the cases were given.
    assert [o.metrics["mix"] for o in outcomes] == ["A1", "A2", "B1", "C3"]


def test_a_fill_source_outside_the_batch_holds_nothing(tmp_path):
    cases = [case(mix=load_mix(n), fill_mix=load_mix("B1")) for n in ("A1", "A2")]
    assert batch._waiting_for_fill(cases) == {}
