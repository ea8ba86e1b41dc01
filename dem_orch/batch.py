"""Running many cases: an executor maps cases to results, one progress bar for the batch.

The executor is the seam for other backends. Anything with the ``concurrent.futures.Executor``
interface (``submit`` returning futures) can take the local pool's place: the Dask pool here
(:class:`DaskPool`, a ``LocalCluster`` or a running scheduler), or an MPI pool such as
``mpi4py.futures.MPIPoolExecutor`` under a SLURM allocation. Scenes, engines and runs do not
change: each case is still one call of ``run_case`` in a worker, and run directories on a
shared file system give the same caching and resume.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import warnings
from concurrent.futures import (FIRST_COMPLETED, BrokenExecutor, CancelledError, Executor,
                                ProcessPoolExecutor, wait)
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from tqdm import tqdm

from .errors import DemOrchError, InputError
from .case import Case
from .run import run_case

#: environment variable naming the executor of the batch commands when none is given
EXECUTOR_ENV = "DEM_ORCH_EXECUTOR"
EXECUTORS = ("local", "dask")
DASK_INSTALL = 'pip install "dask[distributed]"'


@dataclass
class Outcome:
    """One case of a batch: its metrics, or the one-line error that stopped it."""

    case: Case
    metrics: dict | None
    error: str | None = None


def default_jobs() -> int:
    """One case per core: pair granular has no threaded variant, each engine is serial."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def choose_executor(name: str | None = None, scheduler: str | None = None) -> str:
    """The executor's name: ``name``, else ``$DEM_ORCH_EXECUTOR``, else dask where a scheduler
    address is given and local otherwise."""
    source = "executor"
    if name:
        chosen = name
    elif os.environ.get(EXECUTOR_ENV, "").strip():
        chosen, source = os.environ[EXECUTOR_ENV].strip(), f"${EXECUTOR_ENV}"
    else:
        chosen = "dask" if scheduler else "local"
    if chosen not in EXECUTORS:
        raise InputError(f"{source} {chosen!r}: expected one of {', '.join(EXECUTORS)}")
    if scheduler and chosen != "dask":
        chosen_by = f" (from {source})" if source != "executor" else ""
        raise InputError(f"a scheduler address ({scheduler}) needs the dask executor, not "
                         f"{chosen}{chosen_by}: --executor dask")
    return chosen


def _distributed():
    # Imported here so that the package, and the local pool, work without Dask.
    try:
        import distributed
    except ImportError:
        raise InputError(f"the dask executor needs Dask, which is not installed: "
                         f"{DASK_INSTALL}") from None
    return distributed


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class DaskPool(Executor):
    """Each case one task of a Dask cluster: the running scheduler at ``scheduler``, or else a
    ``LocalCluster`` of ``jobs`` single-threaded worker processes, started here and closed with
    the pool. Single-threaded because each task is one serial engine process; processes
    because a lost worker then loses only its own case.

    ``lost_errors`` are the exceptions by which a task reports that its worker died or the
    scheduler went away, rather than that the case failed: ``run_batch`` makes them that
    case's error and goes on.
    """

    def __init__(self, jobs: int, scheduler: str | None = None,
                 echo: Callable[[str], None] = _stderr):
        distributed = _distributed()
        from distributed.comm.core import CommClosedError
        self.lost_errors = (distributed.KilledWorker, CommClosedError, CancelledError)
        self.cluster = None
        if scheduler is None:
            with warnings.catch_warnings():
                # Port 8787 taken (another cluster's dashboard): another port is chosen, and
                # the link printed below is the one to use.
                warnings.filterwarnings("ignore", "Port .* is already in use")
                self.cluster = distributed.LocalCluster(n_workers=jobs, threads_per_worker=1,
                                                        processes=True)
            try:
                self.client = distributed.Client(self.cluster)
            except BaseException:
                self.cluster.close()
                raise
            # The dashboard's pages need bokeh, which dask[distributed] does not bring.
            served = "" if importlib.util.find_spec("bokeh") else " (needs bokeh)"
            echo(f"dask: LocalCluster of {jobs} single-threaded workers; dashboard "
                 f"{self.client.dashboard_link}{served}")
        else:
            try:
                self.client = distributed.Client(scheduler)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {scheduler}: "
                                 f"{_first_line(exc)}") from None
            n = len(self.client.scheduler_info().get("workers", {}))
            echo(f"dask: scheduler {scheduler} with {n} workers now; dashboard "
                 f"{self.client.dashboard_link}")
        # Not pure: two submissions of one case are two tasks; the run directory's lock, not
        # Dask's key, makes the second one reuse the first's result.
        self._executor = self.client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs):
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        try:
            self._executor.shutdown(wait=wait and not cancel_futures)
        finally:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()

    def __exit__(self, exc_type, exc, tb):
        # Leaving on an error or Ctrl-C: stop the cluster's tasks rather than wait for them.
        self.shutdown(wait=exc_type is None)
        return False


def pool_factory(executor: str | None = None, scheduler: str | None = None,
                 echo: Callable[[str], None] = _stderr) -> Callable[[int], Executor]:
    """The factory of ``run_batch``'s executor for ``jobs``: the local process pool or a
    :class:`DaskPool`. Refuses an unknown name, and dask where it is not installed, before
    any case starts."""
    if choose_executor(executor, scheduler) == "local":
        return lambda n: ProcessPoolExecutor(max_workers=n)
    _distributed()
    return lambda n: DaskPool(n, scheduler, echo)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _lost(exc: BaseException) -> str:
    if isinstance(exc, CancelledError):
        what = "cancelled: the connection to the scheduler or the pool was lost"
    elif type(exc).__name__ == "KilledWorker":
        worker = getattr(getattr(exc, "last_worker", None), "address", "?")
        what = f"its worker {worker} died while running it (KilledWorker)"
    else:
        what = f"its worker was lost ({type(exc).__name__}: {_first_line(exc)})"
    return f"{what}; the next invocation runs it again"


def _internal(exc: BaseException) -> str:
    """A case stopped by an exception no check raises: a fault of the code, not of the case,
    and not a reason to leave the other cases unrun or their results unreported."""
    return (f"internal error ({type(exc).__name__}: {_first_line(exc)}); the other cases went "
            "on; please report it with this case's name")


def _run_one(case: Case, root: Path, force: bool) -> dict:
    return run_case(case, root, force=force, progress=False)


def _waiting_for_fill(cases: list[Case]) -> dict[int, list[int]]:
    """Index of a case → the indices of the cases that start from its fill. Submitted
    together, they would each run the fill case themselves or wait for its lock, holding a
    worker idle; held back until it is done, they run on warm fills."""
    sources = [c.fill_source() if isinstance(c, Case) else None for c in cases]
    if not any(sources):
        return {}
    index = {c.digest: i for i, c in enumerate(cases) if isinstance(c, Case)}
    waiting: dict[int, list[int]] = {}
    for i, source in enumerate(sources):
        if source is not None and source.digest in index:
            waiting.setdefault(index[source.digest], []).append(i)
    return waiting


def run_batch(cases: Iterable[Case], root: Path, jobs: int | None = None, force: bool = False,
              executor_factory: Callable[[int], Executor] | None = None,
              desc: str = "cases", executor: str | None = None,
              scheduler: str | None = None) -> list[Outcome]:
    """Run every case (reusing finished ones), ``jobs`` at a time; results in input order.

    The executor is ``executor_factory(jobs)`` where given, else the one ``executor`` and
    ``scheduler`` name (see :func:`choose_executor`). A case that starts from the fill of
    another case of the batch (``Case.fill_source``) is submitted once that one is done. A
    case that fails, whose worker is lost, or that meets a fault of the code, is reported in
    its Outcome and does not stop the others.
    """
    cases = list(cases)
    # Workers may start in another directory, or on another node of a shared file system.
    root = Path(root).absolute()
    jobs = max(1, min(jobs or default_jobs(), len(cases) or 1))
    factory = executor_factory or pool_factory(executor, scheduler)
    outcomes: dict[int, Outcome] = {}
    waiting = _waiting_for_fill(cases)
    with factory(jobs) as pool, tqdm(total=len(cases), desc=desc, unit="case",
                                     disable=None) as bar:
        lost = (BrokenExecutor, CancelledError, *getattr(pool, "lost_errors", ()))
        held = {i for group in waiting.values() for i in group}
        futures = {pool.submit(_run_one, c, root, force): i for i, c in enumerate(cases)
                   if i not in held}
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            fut = done.pop()
            i = futures.pop(fut)
            # The cases that start from this one's fill go now, whatever its outcome: a
            # failed fill fails them with its own error, from their own run.
            for k in waiting.pop(i, []):
                futures[pool.submit(_run_one, cases[k], root, force)] = k
            try:
                outcomes[i] = Outcome(cases[i], fut.result())
            except DemOrchError as exc:
                outcomes[i] = Outcome(cases[i], None, str(exc))
            except lost as exc:
                outcomes[i] = Outcome(cases[i], None, _lost(exc))
            except Exception as exc:  # a fault of the code: that one case's, too
                outcomes[i] = Outcome(cases[i], None, _internal(exc))
            bar.update()
    return [outcomes[i] for i in range(len(cases))]
