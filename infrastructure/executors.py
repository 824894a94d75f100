"""Executors for independent, picklable tasks: serial, a local process pool, or a Dask cluster.

Every campaign (trials, fuzz runs, Twins shards, mutant checks) maps a module-level function
over a list of tasks through one of these, so results never depend on the executor: tasks carry
their own seeds, and results come back in task order.

`--jobs N` picks the local pool (1 = in this process); `--dask local` starts a Dask LocalCluster
of N single-threaded worker processes; `--dask tcp://HOST:PORT` uses an existing scheduler (see
`add_executor_arguments` and `executor_from_args`). Dask is imported only when asked for, so
`import adversaries` stays fast. A bad request (jobs < 1, a malformed or unreachable --dask address)
raises `ExecutorError`, an input error.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from urllib.parse import urlsplit

from .errors import InputError
from .stopping import end_processes, ignore_stop_signals_in_worker, raise_if_stopped, requested, signals_blocked

DASK_SCHEMES = ("tcp", "tls")
CONNECT_TIMEOUT_SECONDS = 15
STOP_TIMEOUT_SECONDS = 0.5  # closing what is left of a local cluster on a stop


class ExecutorError(InputError):
    """An executor that cannot be made as asked: a bad number of jobs, a bad or unreachable Dask address."""


def default_jobs() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


class _ProgressBar:
    """One tqdm bar on stderr for a whole map (or nothing): `progress` is False/None, True, or
    the bar's description."""

    def __init__(self, progress: bool | str | None, total: int | None):
        self.bar = None
        if progress:
            from tqdm import tqdm

            description = progress if isinstance(progress, str) else "tasks"
            self.bar = tqdm(total=total, desc=description, unit="task", file=sys.stderr, leave=False)

    def advance(self, count: int = 1) -> None:
        if self.bar is not None:
            self.bar.update(count)

    def close(self) -> None:
        if self.bar is not None:
            if self.bar.total is not None and self.bar.n >= self.bar.total:
                self.bar.refresh()  # a fast map may finish between redraws: show it complete before the bar goes
            self.bar.close()


def _length(tasks) -> int | None:
    try:
        return len(tasks)
    except TypeError:
        return None


class _Closing:
    """Context-manager behaviour shared by every executor: `with make_executor(...) as e:`."""

    def close(self) -> None:
        """Nothing to release for local executors; the Dask one shuts its cluster down."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class SerialExecutor(_Closing):
    jobs = 1

    def map(self, function: Callable, tasks: Iterable, progress: bool | str | None = None) -> Iterator:
        raise_if_stopped()
        if not progress:
            return (function(task) for task in tasks)  # a generator, as every executor's: a caller may close it
        return self._map_with_progress(function, tasks, progress)

    @staticmethod
    def _map_with_progress(function: Callable, tasks: Iterable, progress: bool | str) -> Iterator:
        bar = _ProgressBar(progress, _length(tasks))
        try:
            for task in tasks:
                yield function(task)
                bar.advance()
        finally:
            bar.close()


@dataclass(frozen=True)
class ProcessExecutor(_Closing):
    """A local process pool of `jobs` workers; results are yielded in task order as they finish."""

    jobs: int

    def map(self, function: Callable, tasks: Iterable, progress: bool | str | None = None) -> Iterator:
        """A list (anything with a length) is mapped in chunks of about 1/8 of a worker's share; an
        iterator is streamed, a few tasks per worker ahead, so that a huge one is never listed whole
        and its first results come soon."""
        raise_if_stopped()
        sized = _length(tasks) is not None
        if sized:
            tasks = list(tasks)
        bar = _ProgressBar(progress, len(tasks) if sized else None)
        try:
            if sized and (self.jobs <= 1 or len(tasks) <= 1):
                for result in map(function, tasks):
                    yield result
                    bar.advance()
                return
            pool = ProcessPoolExecutor(max_workers=self.jobs, initializer=ignore_stop_signals_in_worker)
            try:
                if sized:
                    with signals_blocked():  # the workers start here, at the first submit
                        results = pool.map(function, tasks, chunksize=max(1, len(tasks) // (self.jobs * 8)))
                else:
                    results = _streamed(pool, function, tasks, ahead=self.jobs * 4)
                for result in results:
                    yield result
                    bar.advance()
            except GeneratorExit:  # the caller stopped early (a violation found): queued tasks are dropped
                _end_pool(pool, at_once=requested() is not None)
                raise
            except BaseException:  # a stop, or a task's error: running tasks are not waited for
                _end_pool(pool, at_once=True)
                raise
            else:
                pool.shutdown(wait=True)
        finally:
            bar.close()


def _streamed(pool: ProcessPoolExecutor, function: Callable, tasks: Iterable, ahead: int) -> Iterator:
    """function(task) for each task through `pool`, in task order, with at most `ahead` tasks
    submitted and not yet yielded."""
    queued: deque = deque()
    for task in tasks:
        with signals_blocked():  # a submit may start a worker
            queued.append(pool.submit(function, task))
        if len(queued) >= ahead:
            yield queued.popleft().result()
    while queued:
        yield queued.popleft().result()


def _end_pool(pool: ProcessPoolExecutor, at_once: bool) -> None:
    """Shut `pool` down without starting its queued tasks; `at_once`: end its workers too, rather
    than wait for the tasks they are running."""
    workers = list((pool._processes or {}).values())  # private, but there is no public way before Python 3.14
    pool.shutdown(wait=not at_once, cancel_futures=True)
    if at_once:
        end_processes(workers)


def make_executor(jobs: int | None = None) -> SerialExecutor | ProcessExecutor:
    """jobs=None: one worker per core; jobs=1: run in this process (easiest to debug)."""
    jobs = default_jobs() if jobs is None else jobs
    if jobs < 1:
        raise ExecutorError(f"jobs must be at least 1, got {jobs}")
    return SerialExecutor() if jobs == 1 else ProcessExecutor(jobs)


# ----------------------------------------------------------------------------- Dask


# What a local cluster's workers do besides our tasks, each a thread that takes the GIL from the
# task (or, on two cores, a core from the other worker): the statistical profiler samples every
# thread's stack every 10 ms, the event loop's health tick runs every 20 ms, the memory and system
# monitors every 0.1 and 0.5 s. Nothing here reads those, so they run seldom or not at all: about
# 8% of a partitioned search's wall time on two cores (benchmarks/parallel.py --dask).
COMPUTING_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


def dask_config_for_computing():
    """The Dask configuration a LocalCluster of ours starts its workers under (COMPUTING_WORKERS):
    a context manager around the cluster's creation; the nannies pass it on to their workers."""
    import dask

    return dask.config.set(COMPUTING_WORKERS)


def _run_chunk(function: Callable, chunk: list) -> list:
    """Several tasks in one Dask task: the scheduler's per-task cost is paid once per chunk."""
    return [function(task) for task in chunk]


def _chunks(tasks: Iterable, size: int) -> Iterator[list]:
    chunk: list = []
    for task in tasks:
        chunk.append(task)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


class DaskExecutor(_Closing):
    """Tasks on a dask.distributed cluster, results in task order.

    Build one with `DaskExecutor.local(jobs)` (a LocalCluster of `jobs` single-threaded worker
    processes, shut down by `close()`), `DaskExecutor.connect("tcp://host:8786")` (an existing
    scheduler; `close()` only disconnects) or `DaskExecutor(client)` (a distributed.Client the caller
    owns and closes). Workers must import the same code as the client (same package version),
    since module-level functions travel by reference; closures and lambdas travel by value.
    """

    def __init__(self, client, cluster=None, owns_client: bool = False):
        self.client = client
        self.cluster = cluster
        self._owns_client = owns_client
        self.jobs = max(1, self.total_threads())

    @classmethod
    def local(cls, jobs: int | None = None) -> DaskExecutor:
        from distributed import Client, LocalCluster

        jobs = default_jobs() if jobs is None else jobs
        if jobs < 1:
            raise ExecutorError(f"jobs must be at least 1, got {jobs}")
        # processes: the spec is pure Python, so threads would share one GIL. No dashboard, and the
        # scheduler's HTTP endpoint on a free port, so that clusters on one machine never clash
        # A Ctrl-C reaches the workers too (their nannies spawn them from threads that do not block
        # it); once started they shut down quietly on it, and close() ends them on a stop either way.
        with dask_config_for_computing():
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None,
                                   scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"})
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
        return cls(client, cluster, owns_client=True)

    @classmethod
    def connect(cls, address: str, timeout: float = CONNECT_TIMEOUT_SECONDS) -> DaskExecutor:
        from distributed import Client

        address = parse_dask_address(address)
        try:
            client = Client(address, timeout=timeout)
        except (OSError, TimeoutError) as error:
            raise ExecutorError(f"cannot reach the Dask scheduler at {address}: {error}") from None
        return cls(client, owns_client=True)

    def workers(self) -> list[str]:
        """Worker addresses, sorted (a stable order for pinning partitions)."""
        return sorted(self.client.scheduler_info(n_workers=-1)["workers"])

    def total_threads(self) -> int:
        info = self.client.scheduler_info(n_workers=-1)["workers"]
        return sum(worker.get("nthreads", 1) for worker in info.values())

    def map(self, function: Callable, tasks: Iterable, progress: bool | str | None = None,
            chunksize: int | None = None, window: int | None = None) -> Iterator:
        """Yield function(task) for each task, in task order, as results arrive.

        chunksize: tasks per Dask task (default: about 8 chunks per worker thread, as the process
        pool does). window: chunks in flight at once (default 4 per thread), so a huge or endless
        task iterable is never submitted whole.
        """
        from distributed import as_completed

        raise_if_stopped()
        _check_picklable(function)
        total = _length(tasks)
        if chunksize is None:
            chunksize = max(1, total // (self.jobs * 8)) if total else 1
        window = window or max(4, self.jobs * 4)
        bar = _ProgressBar(progress, total)
        pending = _chunks(tasks, chunksize)
        futures = as_completed()
        index_of: dict = {}  # future key -> chunk index
        live: dict = {}  # future key -> future not yet consumed (cancelled if the caller stops early)
        arrived: dict[int, list] = {}
        submitted = next_to_yield = 0
        exhausted = False
        try:
            while True:
                while not exhausted and submitted - next_to_yield < window:
                    chunk = next(pending, None)
                    if chunk is None:
                        exhausted = True
                        break
                    future = self.client.submit(_run_chunk, function, chunk, pure=False)
                    index_of[future.key] = submitted
                    live[future.key] = future
                    futures.add(future)
                    submitted += 1
                if next_to_yield == submitted:
                    return
                # wait for the next future to finish, in whatever order they finish, and yield
                # whatever prefix of the task order is now complete
                future = next(futures)
                results = future.result()  # re-raises a task's exception, with its traceback
                arrived[index_of.pop(future.key)] = results
                bar.advance(len(results))
                live.pop(future.key).release()
                while next_to_yield in arrived:
                    yield from arrived.pop(next_to_yield)
                    next_to_yield += 1
        finally:
            bar.close()
            if requested() is None:  # on a stop, close() ends the workers, faster than cancelling one by one
                for future in live.values():
                    future.cancel()

    def close(self) -> None:
        if requested() is not None:  # a stop: no graceful hand-over of the workers' state
            self._close_at_once()
            return
        if self._owns_client:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def _close_at_once(self) -> None:
        """End a local cluster's workers first (a graceful close waits for their running tasks),
        then close what is left within a short timeout."""
        if self.cluster is not None:
            end_processes(_worker_processes(self.cluster))
        with contextlib.suppress(Exception):  # a cluster half-gone already
            if self._owns_client:
                self.client.close(timeout=STOP_TIMEOUT_SECONDS)
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close(timeout=STOP_TIMEOUT_SECONDS)
            self.cluster.shutdown_on_close = False  # else distributed's exit hook closes it again, for 10 s

    def __repr__(self) -> str:
        where = "local" if self.cluster is not None else getattr(self.client.scheduler, "address", "?")
        return f"DaskExecutor({where}, jobs={self.jobs})"


def _worker_processes(cluster) -> list:
    """The worker processes of a LocalCluster (its nannies' children), as psutil handles, which
    their nannies will no longer restart."""
    import psutil

    processes = []
    for nanny in getattr(cluster, "workers", {}).values():
        with contextlib.suppress(ImportError, TypeError, AttributeError):
            from distributed.core import Status

            nanny.status = Status.closing  # a nanny replaces a worker that exits unless it is closing
        pid = getattr(nanny, "pid", None)  # a Nanny's pid is its worker process's
        with contextlib.suppress(psutil.Error, TypeError, ValueError):
            processes.append(psutil.Process(pid))
    return processes


def _check_picklable(function: Callable) -> None:
    import cloudpickle

    try:
        cloudpickle.dumps(function)
    except Exception as error:
        raise TypeError(f"{function!r} cannot be sent to Dask workers: {error}") from None


def parse_dask_address(spec: str) -> str:
    """'tcp://HOST:PORT' (or tls://) checked for shape; ExecutorError naming the problem otherwise."""
    parts = urlsplit(spec)
    if parts.scheme not in DASK_SCHEMES or not parts.netloc:
        raise ExecutorError(f"--dask expects 'local' or tcp://HOST:PORT, got {spec!r}")
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None or parts.path not in ("", "/") or parts.query or parts.fragment:
        raise ExecutorError(f"--dask expects tcp://HOST:PORT with a numeric port, got {spec!r}")
    if not 0 < port < 65536:
        raise ExecutorError(f"--dask port must be 1..65535, got {port}")
    return f"{parts.scheme}://{parts.netloc}"


# ----------------------------------------------------------------------------- command-line flags


def add_executor_arguments(parser: argparse.ArgumentParser, jobs: int | None = None) -> None:
    """--jobs N and --dask SPEC, for every command that maps tasks over an executor. `jobs`: the
    default of --jobs when not one per core (it stays None in the namespace when not given, so
    that --dask tcp:// can tell it was not asked for)."""
    group = parser.add_argument_group("execution")
    default = f"one per core, {default_jobs()} here" if jobs is None else str(jobs)
    group.add_argument("--jobs", type=int, default=None, metavar="N",
                       help=f"worker processes (default: {default}; 1 = in this process); "
                            "with --dask local, the number of Dask workers")
    parser.set_defaults(executor_default_jobs=jobs)
    group.add_argument("--dask", default=None, metavar="SPEC",
                       help="run on Dask: 'local' starts a LocalCluster of --jobs single-threaded workers; "
                            "tcp://HOST:PORT uses the scheduler there (start it with `dask scheduler`)")


def executor_from_args(args: argparse.Namespace) -> SerialExecutor | ProcessExecutor | DaskExecutor:
    """The executor the flags ask for; ExecutorError (an input error, exit 2) for a bad --jobs or --dask.
    Use it as a context manager so that a Dask cluster is shut down."""
    asked = getattr(args, "jobs", None)
    spec = getattr(args, "dask", None)
    if asked is not None and asked < 1:
        raise ExecutorError(f"--jobs must be at least 1, got {asked}")
    jobs = asked if asked is not None else getattr(args, "executor_default_jobs", None)
    if spec is None:
        return make_executor(jobs)
    spec = spec.strip()
    if spec == "local":
        return DaskExecutor.local(jobs)
    address = parse_dask_address(spec)
    if asked is not None:
        raise ExecutorError("--jobs sizes local workers; with --dask tcp://... the cluster's own workers are used (drop --jobs)")
    return DaskExecutor.connect(address)
