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
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from urllib.parse import urlsplit

from .errors import InputError

DASK_SCHEMES = ("tcp", "tls")
CONNECT_TIMEOUT_SECONDS = 15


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
        if not progress:
            return map(function, tasks)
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
        tasks = list(tasks)
        bar = _ProgressBar(progress, len(tasks))
        try:
            if self.jobs <= 1 or len(tasks) <= 1:
                for result in map(function, tasks):
                    yield result
                    bar.advance()
                return
            pool = ProcessPoolExecutor(max_workers=self.jobs)
            try:
                for result in pool.map(function, tasks, chunksize=max(1, len(tasks) // (self.jobs * 8))):
                    yield result
                    bar.advance()
            finally:  # a caller that stops early (a violation found) must not wait for the rest
                pool.shutdown(wait=True, cancel_futures=True)
        finally:
            bar.close()


def make_executor(jobs: int | None = None) -> SerialExecutor | ProcessExecutor:
    """jobs=None: one worker per core; jobs=1: run in this process (easiest to debug)."""
    jobs = default_jobs() if jobs is None else jobs
    if jobs < 1:
        raise ExecutorError(f"jobs must be at least 1, got {jobs}")
    return SerialExecutor() if jobs == 1 else ProcessExecutor(jobs)


# ----------------------------------------------------------------------------- Dask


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
            for future in live.values():
                future.cancel()

    def close(self) -> None:
        if self._owns_client:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def __repr__(self) -> str:
        where = "local" if self.cluster is not None else getattr(self.client.scheduler, "address", "?")
        return f"DaskExecutor({where}, jobs={self.jobs})"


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
