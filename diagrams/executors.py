"""Where the independent work units of a job run: here, on local processes or on a Dask cluster.

The long jobs of the project (scripted demonstrations, the tactile data set, the repetitions of
the tactile experiments, closed-loop evaluation trials and the simulation sampler) are lists of
independent *units*, each a picklable function of plain arguments that builds its own Drake
objects and is seeded by its own index, never by the worker that runs it. So a job gives
bit-identical results in this process, on ``n`` local worker processes or on a cluster.

- :func:`make_executor` turns the user's choice into an executor (a context manager): serial
  (:class:`SerialExecutor`, the default), ``workers=n`` local worker processes (a Dask
  ``LocalCluster`` of ``n`` single-threaded processes) or ``scheduler="tcp://host:8786"`` (a
  running Dask scheduler, see the README's "Running on several machines"), yielding a
  ``distributed.Client`` (whose ``submit`` / ``map`` follow ``concurrent.futures``); any
  ``concurrent.futures.Executor`` can be passed to :func:`map_units` too.
- :func:`map_units` runs ``fn(unit, **shared)`` for every unit and returns the results in the
  units' order, with a ``tqdm`` bar over completed units. A unit that raises is retried once (on
  another worker when the cluster has one); when the retry fails too, :class:`UnitError` names
  the unit. A worker that dies (killed, out of memory) is replaced by Dask and its units run
  again elsewhere.
- :func:`add_executor_arguments` / :func:`executor_kwargs` / :func:`executor_from_args`: the
  ``--workers N`` and ``--scheduler ADDRESS`` options every job command shares.

Every local worker runs with one BLAS / OpenMP thread (``THREAD_LIMITS``: a unit is one
single-threaded simulation, and threaded numpy inside Drake callbacks oversubscribes the cores)
and without Dask's statistical profiler (``WORKER_CONFIG``).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import os
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from multiprocessing.reduction import ForkingPickler
from typing import Any

__all__ = [
    "THREAD_LIMITS",
    "WORKER_CONFIG",
    "SerialExecutor",
    "UnitError",
    "add_executor_arguments",
    "describe_executor",
    "executor_from_args",
    "executor_kwargs",
    "make_executor",
    "map_units",
    "use_executor",
    "worker_count",
]

#: Environment of every local worker process (read by OpenBLAS / OpenMP / MKL at import).
THREAD_LIMITS = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: Dask configuration of the local workers: no statistical profiler. Its thread samples the
#: running unit's stack every 10 ms and contends for the GIL with the Python systems Drake calls
#: at 1-5 kHz, doubling a simulation's wall time (a remote ``dask worker`` gets it from the
#: environment: ``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False``, see the README).
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}


class UnitError(RuntimeError):
    """A work unit failed on its first attempt and on its retry.

    Attributes
    ----------
    unit : str
        The unit, as the job describes it (its seed, surface, trial ...).
    index : int
        Its position in the job's list of units.
    attempts : list of str
        Where each attempt ran (``"this process"`` or a worker's address) and how it failed.
    """

    def __init__(self, message: str, unit: str, index: int, attempts: list[str]) -> None:
        super().__init__(message)
        self.unit, self.index, self.attempts = unit, index, attempts


class SerialExecutor(cf.Executor):
    """A ``concurrent.futures.Executor`` that runs every call at once, in this process."""

    def submit(self, fn, /, *args, **kwargs) -> cf.Future:
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:
            future.set_exception(exc)
        return future

    def __repr__(self) -> str:
        return "SerialExecutor()"


def _check_choice(workers: int | None, scheduler: str | None) -> None:
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise TypeError(f"workers must be an int or None, got {workers!r} "
                        f"({type(workers).__name__})")
    if workers is not None and workers < 0:
        raise ValueError(f"workers must be >= 0 (0 or None: serial), got {workers}")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ValueError(f"scheduler must be a Dask scheduler address such as "
                         f"'tcp://host:8786', got {scheduler!r}")
    if scheduler is not None and workers:
        raise ValueError(f"give workers ({workers}) or scheduler ({scheduler!r}), not both: the "
                         "scheduler's workers are started on their machines (`dask worker`)")


@contextlib.contextmanager
def make_executor(workers: int | None = None, scheduler: str | None = None,
                  ) -> Iterator[cf.Executor]:
    """The executor of a user's choice, shut down on exit.

    Parameters
    ----------
    workers : int, optional
        ``None`` or 0: serial, in this process (:class:`SerialExecutor`). ``n >= 1``: a Dask
        ``LocalCluster`` of ``n`` worker processes with one thread each (``THREAD_LIMITS`` in
        their environment), closed on exit.
    scheduler : str, optional
        Address of a running Dask scheduler (``dask scheduler`` prints it, e.g.
        ``tcp://10.0.0.1:8786``); its workers do the work. Not with ``workers``.

    Yields
    ------
    concurrent.futures.Executor
        ``SerialExecutor`` or a ``distributed.Client``.

    Examples
    --------
    >>> with make_executor() as ex:
    ...     map_units(abs, [-2, 3], executor=ex, progress=False)
    [2, 3]
    """
    _check_choice(workers, scheduler)
    if scheduler is None and not workers:
        yield SerialExecutor()
        return
    import logging

    from distributed import Client, LocalCluster

    if scheduler is not None:
        client = Client(scheduler, timeout="30s")
        try:
            yield client
        finally:
            client.close()
        return
    import dask

    with dask.config.set(WORKER_CONFIG):  # the nannies hand it to their workers (and restarts)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", env=dict(THREAD_LIMITS),
                               silence_logs=logging.ERROR)
    client = Client(cluster)
    client.wait_for_workers(workers, timeout=120)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


@contextlib.contextmanager
def use_executor(executor: cf.Executor | None = None, workers: int | None = None,
                 scheduler: str | None = None) -> Iterator[cf.Executor]:
    """``executor`` as it is (left open), else :func:`make_executor` of ``workers``/``scheduler``.

    The jobs' ``executor=`` / ``workers=`` / ``scheduler=`` arguments go through here.
    """
    if executor is None:
        with make_executor(workers, scheduler) as made:
            yield made
        return
    if not (isinstance(executor, cf.Executor) or _is_dask(executor)):
        raise TypeError(f"executor must be a distributed.Client or a "
                        f"concurrent.futures.Executor, got {type(executor).__name__}")
    if workers or scheduler is not None:
        raise ValueError("give an executor or workers/scheduler, not both")
    yield executor


def describe_executor(executor: cf.Executor | None) -> str:
    """A short label for reports: ``"serial"``, ``"dask: 2 workers"`` or the executor's type."""
    if executor is None or isinstance(executor, SerialExecutor):
        return "serial"
    if _is_dask(executor):
        return f"dask: {worker_count(executor)} workers"
    return type(executor).__name__


def worker_count(executor: cf.Executor | None) -> int:
    """How many units ``executor`` runs at once: 1 serially, the cluster's current workers."""
    if executor is None or isinstance(executor, SerialExecutor):
        return 1
    if _is_dask(executor):
        return len(executor.scheduler_info(n_workers=-1)["workers"])
    return int(getattr(executor, "_max_workers", 1))


def _is_dask(executor) -> bool:
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - distributed is a dependency
        return False
    return isinstance(executor, Client)


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"process {os.getpid()}"


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives the round trip that carries results back from a worker process
    (multiprocessing's own serialiser), else a RuntimeError with its type and message."""
    try:
        ForkingPickler.loads(ForkingPickler.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def _attempt(fn: Callable, unit: Any, shared: Mapping[str, Any]) -> tuple[bool, Any, str]:
    """One attempt of one unit, on a worker: ``(True, result, where)`` or the error instead."""
    where = _worker_name()
    try:
        return True, fn(unit, **shared), where
    except Exception as exc:
        return False, (_portable(exc), traceback.format_exc()), where


def _default_describe(unit: Any) -> str:
    text = repr(unit)
    return text if len(text) <= 120 else text[:117] + "..."


def map_units(fn: Callable[..., Any], units: Sequence[Any], *,
              executor: cf.Executor | None = None, shared: Mapping[str, Any] | None = None,
              desc: str = "units", describe: Callable[[Any], str] | None = None,
              progress: bool = True, retries: int = 1) -> list[Any]:
    """``[fn(unit, **shared) for unit in units]``, run on ``executor``.

    Parameters
    ----------
    fn : callable
        A picklable function (module level, or a ``functools.partial`` of one) of one unit and
        the ``shared`` keyword arguments.
    units : sequence
        Plain, picklable arguments (seeds, configurations), one per unit.
    executor : distributed.Client or concurrent.futures.Executor, optional
        From :func:`make_executor` (or any ``concurrent.futures`` executor); ``None``: serial.
    shared : mapping, optional
        Keyword arguments common to every unit (a model, a feature matrix): sent to a cluster once
        (``Client.scatter`` to every worker), not with every unit.
    desc : str
        The job's name, for the progress bar and errors.
    describe : callable, optional
        ``describe(unit) -> str`` naming a unit in errors (e.g. ``"seed 104"``); default its
        ``repr``.
    progress : bool
        A ``tqdm`` bar over completed units.
    retries : int
        Further attempts of a unit that raised (on another worker where there is one).

    Returns
    -------
    list
        The results, in the order of ``units``.

    Raises
    ------
    UnitError
        A unit failed ``1 + retries`` times; the message names the job, the unit (``describe``),
        where each attempt ran and the last error with its traceback. Nothing is returned, so a
        job writes no partial result.
    """
    from tqdm import tqdm

    units = list(units)
    shared = dict(shared or {})
    describe = describe or _default_describe
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an int >= 0, got {retries!r}")
    if not units:
        return []
    bar = tqdm(total=len(units), desc=desc, disable=not progress)
    try:
        if executor is None or isinstance(executor, SerialExecutor):
            return _run_serial(fn, units, shared, desc, describe, retries, bar)
        if _is_dask(executor):
            return _run_dask(executor, fn, units, shared, desc, describe, retries, bar)
        return _run_futures(executor, fn, units, shared, desc, describe, retries, bar)
    finally:
        bar.close()


def _fail(desc: str, describe, units, index: int, history: list[tuple[str, Any]]) -> UnitError:
    unit = describe(units[index])
    attempts = [f"{where}: {type(err[0]).__name__}: {err[0]}" for where, err in history]
    exc, tb = history[-1][1]
    text = (f"{desc}: unit {index} ({unit}) failed on {len(history)} attempt(s):\n  "
            + "\n  ".join(attempts) + f"\ntraceback of the last attempt:\n{tb}")
    error = UnitError(text, unit, index, attempts)
    error.__cause__ = exc
    return error


def _retry_note(desc: str, describe, units, index: int, where: str, err) -> str:
    return (f"{desc}: unit {index} ({describe(units[index])}) failed on {where} "
            f"({type(err[0]).__name__}: {err[0]}); retrying once")


def _run_serial(fn, units, shared, desc, describe, retries, bar) -> list:
    from tqdm import tqdm

    out = []
    for i, unit in enumerate(units):
        history = []
        while True:
            ok, value, where = _attempt(fn, unit, shared)
            if ok:
                break
            history.append(("this process", value))
            if len(history) > retries:
                raise _fail(desc, describe, units, i, history)
            tqdm.write(_retry_note(desc, describe, units, i, "this process", value))
        out.append(value)
        bar.update()
    return out


def _run_futures(executor, fn, units, shared, desc, describe, retries, bar) -> list:
    from tqdm import tqdm

    results: dict[int, Any] = {}
    history: dict[int, list] = {i: [] for i in range(len(units))}
    pending = {executor.submit(_attempt, fn, u, shared): i for i, u in enumerate(units)}
    while pending:
        done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
        for future in done:
            i = pending.pop(future)
            try:
                ok, value, where = future.result()
            except Exception as exc:  # the executor lost the call (a broken pool)
                ok, value, where = False, (_portable(exc), traceback.format_exc()), "executor"
            if ok:
                results[i] = value
                bar.update()
                continue
            history[i].append((where, value))
            if len(history[i]) > retries:
                for f in pending:
                    f.cancel()
                raise _fail(desc, describe, units, i, history[i])
            tqdm.write(_retry_note(desc, describe, units, i, where, value))
            pending[executor.submit(_attempt, fn, units[i], shared)] = i
    return [results[i] for i in range(len(units))]


def _run_dask(client, fn, units, shared, desc, describe, retries, bar) -> list:
    from distributed import as_completed
    from tqdm import tqdm

    # the function and the shared arguments travel once, to every worker (a lost worker's copy
    # is not the only one); each unit then carries only its own plain arguments
    fn_future = client.scatter(fn, broadcast=True, hash=False)
    shared_futures = {k: client.scatter(v, broadcast=True, hash=False)
                      for k, v in shared.items()}

    slug = "".join(c if c.isalnum() else "_" for c in desc)

    def submit(i: int, avoid: str | None = None):
        others = None
        if avoid is not None:  # a retry: preferably on another worker (any, if that one dies)
            others = [w for w in client.scheduler_info(n_workers=-1)["workers"] if w != avoid]
        return client.submit(_attempt, fn_future, units[i], shared_futures, pure=False,
                             key=f"{slug}-{i}-{os.urandom(4).hex()}", workers=others or None,
                             allow_other_workers=bool(others))

    index = {}
    for i in range(len(units)):
        index[submit(i)] = i
    results: dict[int, Any] = {}
    history: dict[int, list] = {i: [] for i in range(len(units))}
    stream = as_completed(list(index))
    try:
        for future in stream:
            i = index.pop(future)
            try:
                ok, value, where = future.result()
            except Exception as exc:  # KilledWorker: the unit took down workers repeatedly
                ok, value, where = False, (_portable(exc), traceback.format_exc()), "the cluster"
            future.release()
            if ok:
                results[i] = value
                bar.update()
                continue
            history[i].append((where, value))
            if len(history[i]) > retries:
                raise _fail(desc, describe, units, i, history[i])
            tqdm.write(_retry_note(desc, describe, units, i, where, value))
            retry = submit(i, avoid=where)
            index[retry] = i
            stream.add(retry)
    finally:
        if index:
            client.cancel(list(index))
    return [results[i] for i in range(len(units))]


# --------------------------------------------------------------------------- command lines
def add_executor_arguments(parser: argparse.ArgumentParser, default_workers: int | None = 0,
                           ) -> argparse.ArgumentParser:
    """Add the shared ``--workers N`` / ``--scheduler ADDRESS`` options of every job command."""
    group = parser.add_argument_group("where the work runs (diagrams.executors)")
    group.add_argument("--workers", type=int, default=default_workers, metavar="N",
                       help=f"local worker processes (Dask LocalCluster); 0: serial, in this "
                            f"process (default {default_workers or 0})")
    group.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a running Dask scheduler (e.g. tcp://10.0.0.1:8786, from "
                            "`dask scheduler`) whose workers do the work; replaces --workers")
    return parser


def executor_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``{"workers": ..., "scheduler": ...}`` of the parsed options (``--scheduler`` wins), for a
    job's ``workers=`` / ``scheduler=`` arguments: the job starts workers only if it has work."""
    scheduler = getattr(args, "scheduler", None)
    workers = None if scheduler is not None else getattr(args, "workers", None)
    return {"workers": workers or None, "scheduler": scheduler}


def executor_from_args(args: argparse.Namespace) -> contextlib.AbstractContextManager:
    """:func:`make_executor` of the parsed ``--workers`` / ``--scheduler`` options."""
    return make_executor(**executor_kwargs(args))
