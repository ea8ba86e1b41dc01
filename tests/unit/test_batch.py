"""The batch seam with a stub in place of ``run_case``: order, failures, lost workers, the
choice of executor and the refusal of dask where it is not installed."""

import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from click.testing import CliRunner

from dem_orch import batch
from dem_orch.batch import choose_executor, run_batch
from dem_orch.cli import cli
from dem_orch.errors import EngineError, InputError

BATCH_COMMANDS = ("regress", "scatter", "validate", "tradeoff", "sensitivity")


def _stub(case, root, force=False, progress=True):
    """Later cases finish first, so completion order is not input order."""
    time.sleep(0.05 * (3 - case["delay"]))
    if case.get("fail"):
        raise EngineError(f"lammps failed: case {case['name']} blew up")
    if case.get("die"):
        os._exit(1)
    if case.get("bug"):
        raise KeyError("reach")
    return {"name": case["name"], "root": str(root), "progress": progress, "force": force}


def _cases(**special):
    return [{"name": n, "delay": i, **special.get(n, {})} for i, n in enumerate("abc")]


@pytest.fixture(autouse=True)
def stub_runner(monkeypatch):
    monkeypatch.setattr(batch, "run_case", _stub)
    monkeypatch.delenv(batch.EXECUTOR_ENV, raising=False)


def _threads(n):
    return ThreadPoolExecutor(max_workers=n)


@pytest.mark.parametrize("executor", ["threads", "local"])
def test_results_come_in_input_order(executor, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    factory = _threads if executor == "threads" else None
    outcomes = run_batch(_cases(), "runs", jobs=3, executor_factory=factory,
                         executor="local")
    assert [o.case["name"] for o in outcomes] == ["a", "b", "c"]
    assert [o.metrics["name"] for o in outcomes] == ["a", "b", "c"]
    assert all(o.error is None for o in outcomes)
    # Workers elsewhere resolve the root to the same directory.
    assert {o.metrics["root"] for o in outcomes} == {str(tmp_path / "runs")}
    assert not any(o.metrics["progress"] for o in outcomes)


def test_a_failing_case_does_not_stop_the_others(tmp_path):
    outcomes = run_batch(_cases(b={"fail": True}), tmp_path, jobs=2, executor_factory=_threads)
    assert [o.metrics is not None for o in outcomes] == [True, False, True]
    assert outcomes[1].error == "lammps failed: case b blew up"
    assert outcomes[0].error is None and outcomes[2].error is None


@pytest.mark.parametrize("executor", ["threads", "local"])
def test_a_fault_of_the_code_in_one_case_is_that_cases_error(executor, tmp_path):
    factory = _threads if executor == "threads" else None
    outcomes = run_batch(_cases(a={"bug": True}), tmp_path, jobs=2, executor_factory=factory,
                         executor="local")
    assert [o.metrics is not None for o in outcomes] == [False, True, True]
    assert outcomes[0].error.startswith("internal error (KeyError: 'reach'); the other cases")
    assert "\n" not in outcomes[0].error


class _Gone(ConnectionError):
    pass


class _LosingPool(ThreadPoolExecutor):
    """A pool whose workers can vanish, as a cluster's do."""

    lost_errors = (_Gone,)


def test_a_lost_worker_is_that_cases_error(tmp_path, monkeypatch):
    def runner(case, root, force=False, progress=True):
        if case["name"] == "b":
            raise _Gone("connection reset by peer")
        return _stub(case, root, force, progress)

    monkeypatch.setattr(batch, "run_case", runner)
    outcomes = run_batch(_cases(), tmp_path, jobs=2,
                         executor_factory=lambda n: _LosingPool(max_workers=n))
    assert outcomes[1].metrics is None
    assert "worker was lost (_Gone: connection reset by peer)" in outcomes[1].error
    assert "next invocation runs it again" in outcomes[1].error
    assert [o.metrics["name"] for o in outcomes if o.metrics] == ["a", "c"]


#: the batch of the dead-worker test, run in an interpreter of its own: the process pool forks
#: its workers from the process that runs the batch, and a fork of a test-runner worker
#: carries that runner's threads and pipes (a pytest-xdist worker was seen to go down with it)
DEAD_WORKER_BATCH = """
import json, os, sys, time
from dem_orch import batch

def stub(case, root, force=False, progress=True):
    time.sleep(0.05 * (3 - case["delay"]))
    if case.get("die"):
        os._exit(1)
    return {"name": case["name"]}

batch.run_case = stub
cases = [{"name": n, "delay": i, "die": n == "b"} for i, n in enumerate("abc")]
outcomes = batch.run_batch(cases, sys.argv[1], jobs=1, executor="local")
print(json.dumps([[o.metrics, o.error] for o in outcomes]))
"""


def test_a_dead_local_worker_fails_cases_rather_than_the_batch(tmp_path, monkeypatch):
    monkeypatch.delenv(batch.EXECUTOR_ENV, raising=False)
    proc = subprocess.run([sys.executable, "-c", DEAD_WORKER_BATCH, str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    outcomes = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(outcomes) == 3
    metrics, error = outcomes[1]
    assert metrics is None and "BrokenProcessPool" in error
    assert "\n" not in error


def test_the_executor_comes_from_the_environment(monkeypatch):
    assert choose_executor() == "local"
    assert choose_executor(scheduler="tcp://head:8786") == "dask"
    monkeypatch.setenv(batch.EXECUTOR_ENV, "dask")
    assert choose_executor() == "dask"
    assert choose_executor("local") == "local"
    monkeypatch.setenv(batch.EXECUTOR_ENV, "local")
    assert choose_executor() == "local"
    assert choose_executor("dask") == "dask"


def test_unknown_executors_and_stray_schedulers_are_refused(monkeypatch):
    with pytest.raises(InputError, match="'mpi': expected one of local, dask"):
        choose_executor("mpi")
    with pytest.raises(InputError, match="needs the dask executor"):
        choose_executor("local", "tcp://head:8786")
    monkeypatch.setenv(batch.EXECUTOR_ENV, "slurm")
    with pytest.raises(InputError, match=r"\$DEM_ORCH_EXECUTOR 'slurm'"):
        choose_executor()


@pytest.fixture
def without_dask(monkeypatch):
    # A None entry makes the import fail, as where the package is not installed.
    monkeypatch.setitem(sys.modules, "distributed", None)


def test_dask_is_refused_in_one_line_without_dask(without_dask, tmp_path, monkeypatch):
    for kwargs in ({"executor": "dask"}, {"scheduler": "tcp://head:8786"}):
        with pytest.raises(InputError) as err:
            run_batch(_cases(), tmp_path, **kwargs)
        assert str(err.value) == ('the dask executor needs Dask, which is not installed: '
                                  'pip install "dask[distributed]"')
    monkeypatch.setenv(batch.EXECUTOR_ENV, "dask")
    with pytest.raises(InputError, match="needs Dask"):
        run_batch(_cases(), tmp_path)
    assert not list(tmp_path.iterdir())


@pytest.fixture
def no_engine(monkeypatch):
    """Batch commands without engine or scenes: ``_batch_cases`` hands out stub cases."""
    monkeypatch.setattr("dem_orch.cli._batch_cases", lambda *a, **k: _cases())


@pytest.mark.parametrize("args,env", [(["--executor", "dask"], {}),
                                      ([], {batch.EXECUTOR_ENV: "dask"})])
def test_the_cli_refuses_dask_without_dask_in_one_line(without_dask, no_engine, tmp_path,
                                                       args, env):
    result = CliRunner().invoke(cli, ["validate", "--out", str(tmp_path), *args], env=env)
    assert result.exit_code == 2
    assert result.stderr == ('dem-run: error: the dask executor needs Dask, which is not '
                             'installed: pip install "dask[distributed]"\n')


@pytest.mark.parametrize("command", BATCH_COMMANDS)
def test_every_batch_command_takes_executor_and_scheduler(command):
    names = {p.name for p in cli.commands[command].params}
    assert {"executor", "scheduler", "jobs"} <= names


def test_the_cli_hands_executor_and_scheduler_to_the_batch(no_engine, tmp_path, monkeypatch):
    seen = {}

    def recording(cases, root, **kwargs):
        seen.update(kwargs)
        raise InputError("stop here")

    monkeypatch.setattr(batch, "run_batch", recording)
    result = CliRunner().invoke(cli, ["validate", "--out", str(tmp_path), "--jobs", "2",
                                      "--executor", "dask", "--scheduler", "tcp://head:8786"])
    assert result.exit_code == 2, result.output
    assert seen == {"jobs": 2, "desc": "validate", "executor": "dask",
                    "scheduler": "tcp://head:8786"}
    result = CliRunner().invoke(cli, ["validate", "--out", str(tmp_path)])
    assert seen["executor"] is None and seen["scheduler"] is None
