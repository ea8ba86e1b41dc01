"""Batches on a real Dask LocalCluster: the same results as the local pool, and a worker lost
mid-batch costs only its own case, which the next invocation runs."""

import os
import threading
import time

import pytest

distributed = pytest.importorskip(
    "distributed", reason='the dask executor needs Dask: pip install "dask[distributed]"')
import dask  # noqa: E402
import psutil  # noqa: E402  (installed with distributed)

from dem_orch.batch import DaskPool, run_batch  # noqa: E402

pytestmark = pytest.mark.engine("lammps")

#: varies from run to run, or says where the result came from
VOLATILE = ("cached", "wall_time")


@pytest.fixture(scope="module")
def profile(first_lammps):
    # One build is enough: the executor, not the engine, is under test.
    return first_lammps


#: the cheapest scene (a few seconds of engine a case): the executor, not the scene, is under
#: test
SCENE = "vfunnel_small"


def _steady(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in VOLATILE}


def test_a_local_cluster_gives_the_local_pools_results(profile, make_case, tmp_path):
    cases = [make_case(profile, "B1", SCENE), make_case(profile, "C3", SCENE)]
    t0 = time.perf_counter()
    on_dask = run_batch(cases, tmp_path, jobs=2, executor="dask")
    t_dask = time.perf_counter() - t0
    t0 = time.perf_counter()
    on_pool = run_batch(cases, tmp_path, jobs=2, executor="local")
    t_pool = time.perf_counter() - t0
    print(f"\ndask LocalCluster, 2 workers: {t_dask:.1f} s; local pool from its cache: "
          f"{t_pool:.1f} s")
    assert [o.error for o in on_dask + on_pool] == [None] * 4
    assert [o.case.mix.name for o in on_dask] == ["B1", "C3"]
    assert not any(o.metrics.get("cached") for o in on_dask)
    assert all(o.metrics["cached"] for o in on_pool)
    for d, p in zip(on_dask, on_pool):
        assert _steady(d.metrics) == _steady(p.metrics)


def _engine_of(worker_pid: int, name: str):
    """The engine process a worker runs in the run directory ``name`` (its staging area
    included), or None."""
    try:
        for child in psutil.Process(worker_pid).children(recursive=True):
            try:
                if name in child.cwd():
                    return child
            except psutil.Error:
                continue
    except psutil.Error:
        pass
    return None


def _kill_tree(pid: int) -> None:
    """As when the node goes: the worker and the engine it started."""
    proc = psutil.Process(pid)
    for p in [*proc.children(recursive=True), proc]:
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass


def test_a_lost_worker_fails_only_its_case_and_the_next_invocation_runs_only_it(
        profile, make_case, tmp_path):
    cases = [make_case(profile, "B1", SCENE, seed=2), make_case(profile, "C3", SCENE, seed=2)]
    victim = cases[0].directory(tmp_path).name
    pools, killed, done = [], {}, threading.Event()

    def factory(n):
        pools.append(DaskPool(n))
        return pools[-1]

    def kill_the_victims_worker():
        try:
            while not pools and not done.is_set():
                time.sleep(0.1)
            pids = pools[0].client.run(os.getpid) if pools else {}
            # Once the victim's engine runs, kill the worker running it.
            while not done.is_set():
                found = [(a, p) for a, p in pids.items() if _engine_of(p, victim)]
                if found:
                    addr, pid = found[0]
                    _kill_tree(pid)
                    killed["worker"] = addr
                    return
                time.sleep(0.2)
        except Exception as exc:    # seen by the assertions below, not lost in the thread
            killed["error"] = repr(exc)

    killer = threading.Thread(target=kill_the_victims_worker, daemon=True)
    killer.start()
    # No second attempt on another worker: the lost case is reported, not rescheduled.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        try:
            first = run_batch(cases, tmp_path, jobs=2, executor_factory=factory)
        finally:
            done.set()
            killer.join()
    assert "worker" in killed, killed
    assert first[0].metrics is None
    assert f"its worker {killed['worker']} died while running it" in first[0].error
    assert first[1].error is None and not first[1].metrics.get("cached")

    second = run_batch(cases, tmp_path, jobs=2, executor="local")
    assert [o.error for o in second] == [None, None]
    assert "cached" not in second[0].metrics
    assert second[1].metrics["cached"]
    print(f"\nkilled {killed['worker']} while it ran {victim}; the next invocation ran "
          f"that case again and reused {cases[1].mix.name}'s result")
