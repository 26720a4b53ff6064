"""Run many independent tasks: serially, on a local Dask cluster, or on an existing one.

One function for ``rrbot sweep`` and ``rrbot grade``::

    from rrbot_lab.batch import run_tasks, TaskError

    results = run_tasks(run_case, [(exp, case, seed) for case, seed in ...], jobs=2)
    failed = [r for r in results if isinstance(r, TaskError)]

* ``jobs == 1`` (or at most one task, and no ``scheduler``): the tasks run one
  after the other in this process.
* otherwise, without ``scheduler``: a ``dask.distributed`` ``LocalCluster`` of
  ``min(jobs, len(tasks))`` worker *processes* with one thread each, bound to
  127.0.0.1, no dashboard, logs at ERROR only; it is shut down before
  :func:`run_tasks` returns.
* ``scheduler="tcp://HOST:PORT"``: the tasks go to that running cluster
  (``dask scheduler`` + ``dask worker``); ``jobs`` is then not used (the
  cluster has the workers it has). Its workers must be able to import
  ``fn`` (the same rrbot-lab installed) and read any file a task names.

Results come back in task order, each exactly what ``fn(*task)`` returned
(pickled; floats travel bit-for-bit), so a run on a cluster equals the serial
run whenever ``fn`` is deterministic in its arguments: every task carries its
own seed, nothing depends on which worker or in what order it ran.

A task that raises (or whose worker dies) does not lose the others: its
result is a :class:`TaskError` carrying the one-line message.

``rrbot sweep`` sends *batches of robots* as tasks (one task runs many robots of
one experiment together through :mod:`rrbot_lab.sim.batch`), so Dask distributes
chunks of robots across workers rather than single runs; the grader's task is one
submission, whose test robots run as batches inside it.

On a cluster, short tasks travel in chunks (:func:`auto_chunksize`, about 8
calls per worker thread, at most 16 tasks each): a physics run of the lab
takes tens of milliseconds, about what a scheduler round trip costs, so one
call per run would spend a 2-core machine's time on bookkeeping
(``benchmarks/bench_batch.py`` measures both). A chunk whose worker died is
re-run task by task, so only the task that killed it fails.
"""

from __future__ import annotations

import logging
import os
import re
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from .errors import BackendError, OptionError

__all__ = ["TaskError", "auto_chunksize", "parse_scheduler", "run_tasks"]

#: seconds to wait for an external scheduler to answer, and for it to have a worker
CONNECT_TIMEOUT_S = 10.0
#: environment of LocalCluster workers (one BLAS thread; no GUI backend for figures)
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
#: worker calls per worker thread that auto_chunksize aims at, and the largest chunk
CHUNKS_PER_SLOT = 8
MAX_CHUNK = 16
_ADDRESS = re.compile(r"^(?:(tcp|tls)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


@dataclass(frozen=True)
class TaskError:
    """The result of a task that failed: what went wrong, in one line.

    Attributes
    ----------
    message : str
        One line, ``"ExceptionType: message"`` (a worker that died says so).
    traceback : str
        The full traceback text where one exists ("" otherwise); not compared.
    """

    message: str
    traceback: str = field(default="", compare=False, repr=False)

    def __str__(self) -> str:
        return self.message


def _one_line(exc: BaseException) -> str:
    if type(exc).__name__ == "KilledWorker":  # distributed's text runs to a paragraph
        return ("KilledWorker: the worker process died while running this task (it crashed, "
                "was killed or ran out of memory)")
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _call(fn: Callable, task: tuple) -> Any:
    """Run one task (in a worker or here); an exception becomes a :class:`TaskError`."""
    try:
        return fn(*task)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - one failed task must not lose the others
        return TaskError(_one_line(exc), traceback.format_exc())


def parse_scheduler(address: str) -> str:
    """``tcp://HOST:PORT`` (or ``HOST:PORT``, or ``tls://…``) → the address Dask takes.

    Raises
    ------
    OptionError
        For anything that is not a host and a port in 1..65535.
    """
    m = _ADDRESS.match(str(address).strip())
    if not m or not 1 <= int(m.group(3)) <= 65535:
        raise OptionError(f"--scheduler wants tcp://HOST:PORT (a running `dask scheduler`), "
                          f"e.g. tcp://127.0.0.1:8786; got {address!r}")
    return f"{m.group(1) or 'tcp'}://{m.group(2)}:{int(m.group(3))}"


def _check_jobs(jobs) -> int:
    if jobs is None:
        return os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise OptionError(f"--jobs must be a whole number >= 1 (worker processes), got {jobs!r}")
    return jobs


def _bar(total: int, desc: str, progress: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc or "tasks", unit="task", file=sys.stderr,
                disable=not progress, dynamic_ncols=True)


def _connect(address: str):
    """A Client of the running scheduler at ``address`` with at least one worker."""
    from distributed import Client

    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise BackendError(f"cannot reach the Dask scheduler at {address} within "
                           f"{CONNECT_TIMEOUT_S:g} s ({_one_line(exc)}); start one with "
                           "`dask scheduler` and `dask worker ADDRESS`") from None
    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError):
        client.close()
        raise BackendError(f"the Dask scheduler at {address} has no worker after "
                           f"{CONNECT_TIMEOUT_S:g} s; start one with `dask worker {address}`"
                           ) from None
    return client


def _local_cluster(n_workers: int):
    """A LocalCluster of ``n_workers`` single-thread processes on 127.0.0.1, quiet."""
    from distributed import LocalCluster

    try:
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            host="127.0.0.1", dashboard_address=None,
                            silence_logs=logging.ERROR, env=dict(WORKER_ENV))
    except (RuntimeError, OSError, TimeoutError) as exc:
        raise BackendError(f"could not start a local Dask cluster of {n_workers} workers "
                           f"({_one_line(exc)}); run serially with --jobs 1") from None


def _call_chunk(fn: Callable, tasks: list[tuple]) -> list:
    """Run several tasks in one worker call (fewer round trips for short tasks)."""
    return [_call(fn, t) for t in tasks]


def auto_chunksize(n_tasks: int, slots: int) -> int:
    """Tasks per worker call: about :data:`CHUNKS_PER_SLOT` calls per worker thread, at
    most :data:`MAX_CHUNK` tasks each, so that short runs (tens of ms) do not pay a
    scheduler round trip each while long ones still balance across workers."""
    return int(max(1, min(MAX_CHUNK, n_tasks // max(1, slots * CHUNKS_PER_SLOT))))


def _gather(client, fn: Callable, tasks: Sequence[tuple], bar, chunksize: int | None) -> list:
    from distributed import as_completed

    if chunksize is None:
        slots = sum(w.get("nthreads", 1) for w in
                    client.scheduler_info().get("workers", {}).values()) or 1
        chunksize = auto_chunksize(len(tasks), slots)
    results: list = [None] * len(tasks)
    spans = {}
    futures = []
    for lo in range(0, len(tasks), chunksize):
        idx = list(range(lo, min(lo + chunksize, len(tasks))))
        fut = client.submit(_call_chunk, fn, [tasks[i] for i in idx], pure=False)
        spans[fut.key] = idx
        futures.append(fut)
    pending = as_completed(futures, loop=client.loop)
    for fut in pending:
        idx = spans.pop(fut.key)
        try:
            out = fut.result()
        except Exception as exc:  # noqa: BLE001 - a dead worker, a result that did not travel
            if len(idx) > 1:  # find the one task that broke the call: run them one by one
                for i in idx:
                    one = client.submit(_call_chunk, fn, [tasks[i]], pure=False)
                    spans[one.key] = [i]
                    pending.add(one)
                fut.release()
                continue
            out = [TaskError(_one_line(exc), traceback.format_exc())]
        for i, r in zip(idx, out, strict=True):
            results[i] = r
        fut.release()
        bar.update(len(idx))
    return results


def run_tasks(fn: Callable, tasks: Sequence[tuple], *, scheduler: str | None = None,
              jobs: int | None = None, progress: bool = True, desc: str = "",
              chunksize: int | None = None) -> list:
    """``[fn(*task) for task in tasks]``, in parallel where it pays, failures kept apart.

    Parameters
    ----------
    fn : callable
        A module-level (picklable, importable by the workers) function.
    tasks : sequence of tuple
        One tuple of positional arguments per task; each task should carry its
        own seed so that its result does not depend on where it ran.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler; None: this machine.
    jobs : int, optional
        Worker processes of the local cluster (default: the number of CPUs);
        1 runs serially in this process. Not used with ``scheduler``.
    progress : bool
        A progress bar on stderr.
    desc : str
        The progress bar's label.
    chunksize : int, optional
        Tasks per worker call on a cluster (default :func:`auto_chunksize`: short
        tasks travel in groups). A call that fails as a whole (its worker died)
        is re-run task by task, so only the task that broke it becomes a
        :class:`TaskError`. Use 1 for long tasks that must balance finely.

    Returns
    -------
    list
        ``fn(*task)`` for each task, in task order; a :class:`TaskError` where
        the task raised or its worker died.

    Raises
    ------
    OptionError
        A bad ``jobs`` or ``scheduler`` address.
    BackendError
        The scheduler cannot be reached or has no worker.
    """
    tasks = [tuple(t) for t in tasks]
    address = parse_scheduler(scheduler) if scheduler is not None else None
    n_jobs = _check_jobs(jobs)
    if chunksize is not None and (isinstance(chunksize, bool) or not isinstance(chunksize, int)
                                  or chunksize < 1):
        raise OptionError(f"chunksize must be a whole number >= 1, got {chunksize!r}")
    if not tasks:
        return []
    if address is None and (n_jobs == 1 or len(tasks) == 1):
        with _bar(len(tasks), desc, progress) as bar:
            out = []
            for t in tasks:
                out.append(_call(fn, t))
                bar.update(1)
            return out
    if address is not None:  # connect first: an unreachable scheduler leaves no bar behind
        client = _connect(address)
        try:
            with _bar(len(tasks), desc, progress) as bar:
                return _gather(client, fn, tasks, bar, chunksize)
        finally:
            client.close()
    from distributed import Client

    with _local_cluster(min(n_jobs, len(tasks))) as cluster, \
            Client(cluster, set_as_default=False) as client, \
            _bar(len(tasks), desc, progress) as bar:
        return _gather(client, fn, tasks, bar, chunksize)
