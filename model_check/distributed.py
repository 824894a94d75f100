"""Model checking on Dask: the partitioned BFS of model_check/parallel.py, its partitions on the cluster's workers.

As in TLC's distributed mode, every state belongs to one partition, chosen by a process-stable
digest of its fingerprint (`stable_digest`, `partition_of`; ints and tuples of ints by their
Python hash, the same everywhere). Each partition lives on one Dask worker, pinned there, and
keeps its part of the visited set, parent links and frontier in that worker's memory; a level
is one graph of tasks: every partition expands its frontier and buckets the successors by
owner, each bucket moves from the worker that made it straight to its owner's absorb, and the
client sees only per-level summaries. `DaskPartitions` is that transport; the search itself,
and why its result is the serial engine's (counts, verdicts, traces, witnesses, the
`max_states` cut), is model_check/parallel.py's, the same on one machine's processes.

`distributed_check(model, client, ...)` is `engine.check(model, "bfs", ...)` on a cluster for a
model object (shipped by cloudpickle; `canonical`, `reduction` and `observe` too): the visited
sets hold `model.portable_fingerprint(state)` when the model has it, else the states themselves
(`model.fingerprint` need not mean the same in every process: HotStuffModel's numbers node
states in the order one process interns them). `canonical` and `reduction` must be pure
functions of the state, equal in every process (no interned numbers, no `repr` of frozensets,
whose order depends on the hash seed).
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Hashable

from infrastructure.gc_pause import cyclic_gc_paused

from .digests import partition_of, stable_digest
from .engine import CheckResult, Model, Progress
from .parallel import NO_HOOKS, Hooks, Partition, PartitionedSearch, SearchSpec, owner_mode

__all__ = ["DaskPartitions", "distributed_check", "partition_of", "stable_digest"]

def _for_workers(model: Model) -> Model:
    """The model to ship: `model.for_workers()` when it has one, else the model itself, except a
    memoizing HotStuffModel, rebuilt fresh: its interner's table is keyed by `id()`, meaningless in
    another process (a stale id could alias a new object there and mis-number it)."""
    hook = getattr(model, "for_workers", None)
    if callable(hook):
        return hook()
    from .hotstuff import HotStuffModel

    if type(model) is HotStuffModel and getattr(model, "intern", None) is not None:
        return HotStuffModel(model.scenario, model.bounds, model.spec_properties)
    return model


def _client_of(target):
    """A distributed.Client from a Client or an infrastructure.executors.DaskExecutor."""
    return getattr(target, "client", target)


# ----------------------------------------------------------------------------- the partitioned search's Dask transport

# model_check.parallel.Partition objects held by this process (a Dask worker), by (run id, partition index).
_SEARCH_PARTITIONS: dict = {}


def _build_partition(run: str, index: int, spec, path: list[str], model, hooks) -> None:
    import sys

    sys.path.extend(p for p in path if p not in sys.path)  # modules the client imports, this worker can
    _SEARCH_PARTITIONS[(run, index)] = Partition(spec, index, model, hooks=hooks or NO_HOOKS)


# the calls pause the cyclic collector, as the engine and the local workers do: a partition
# allocates only acyclic values, which it would rescan again and again, freeing none
@cyclic_gc_paused
def _call_partition(run: str, index: int, method: str, args: tuple):
    return getattr(_SEARCH_PARTITIONS[(run, index)], method)(*args)


@cyclic_gc_paused
def _absorb_buckets(run: str, index: int, pending: frozenset, depth: int, whole: bool, expanded: tuple,
                    *buckets) -> tuple[dict, dict]:
    """The partition's summaries of the level: its expansion's (`expanded`, made on this worker:
    returned from here rather than fetched by a task of its own) and its absorption's. `buckets`
    are this partition's buckets, or (`whole`, see DaskPartitions.level) the other partitions'
    expansions, each holding one."""
    if whole:
        buckets = tuple(other[1][index] for other in buckets)
    return expanded[0], _SEARCH_PARTITIONS[(run, index)].absorb(list(buckets), pending, depth)


def _drop_partition(run: str, index: int) -> None:
    _SEARCH_PARTITIONS.pop((run, index), None)


class DaskPartitions:
    """The transport of `model_check.parallel.PartitionedSearch` on a Dask cluster: the same
    partitioned search as on local processes, across machines. Partition q lives on worker q
    (round-robin in address order), in that worker's memory, built there by importing the model
    from its reference (or from `model`, shipped by cloudpickle); a level is one graph of tasks:
    every partition expands, each bucket is sliced on the worker that made it and moves straight
    to its owner's absorb, which returns both of its partition's summaries to the client: 2N
    tasks and N(N-1) slices per level. With two partitions there is nothing to slice: each
    expansion moves whole, and a level is two stages of tasks, not three (each stage costs some
    10 ms of the scheduler's round trips)."""

    @staticmethod
    def factory(client, model=None, hooks=None):
        """`transport` for `parallel_check`: a DaskPartitions on `client` (a Client or a DaskExecutor)."""
        return lambda spec: DaskPartitions(client, spec, model, hooks)

    def __init__(self, client, spec, model=None, hooks=None):
        import sys

        self.client = _client_of(client)
        workers = sorted(self.client.scheduler_info(n_workers=-1)["workers"])
        if not workers:
            raise ValueError("the Dask cluster has no workers")
        self.homes = tuple(workers[i % len(workers)] for i in range(spec.partitions))
        self.run = uuid.uuid4().hex
        self.on_progress = None  # Dask workers do not report inside a level
        shipped = None
        if model is not None:
            [shipped] = self.client.scatter([_for_workers(model)], broadcast=True, hash=False)
        self.client.gather([self._submit(_build_partition, i, spec, list(sys.path), shipped, hooks)
                            for i in range(spec.partitions)])

    def _submit(self, function, index: int, *args):
        return self.client.submit(function, self.run, index, *args, workers=[self.homes[index]],
                                  allow_other_workers=False, pure=False)

    def call_all(self, method: str, arguments: list[tuple]) -> list:
        return self.client.gather([self._submit(_call_partition, i, method, args) for i, args in enumerate(arguments)])

    def call(self, index: int, method: str, *args):
        return self._submit(_call_partition, index, method, args).result()

    def level(self, ranks: list, pending: frozenset, depth: int) -> tuple[list[dict], list[dict]]:
        count = len(self.homes)
        expanded = [self._submit(_call_partition, p, "expand", (ranks[p],)) for p in range(count)]

        whole = count == 2  # p's expansion holds q's bucket alone: moved whole, a stage of tasks fewer

        def bucket(p: int, q: int):
            if whole:
                return expanded[p]
            return self.client.submit(_item, expanded[p], 1, q, workers=[self.homes[p]], allow_other_workers=False, pure=False)

        absorbed = [self._submit(_absorb_buckets, q, pending, depth, whole, expanded[q],
                                 *[bucket(p, q) for p in range(count) if p != q])
                    for q in range(count)]
        summaries = self.client.gather(absorbed)
        return [s[0] for s in summaries], [s[1] for s in summaries]

    def memory_mb(self) -> float:
        """The client's resident memory and that of the cluster's workers, as the scheduler last heard."""
        from .engine import resident_memory_mb

        workers = self.client.scheduler_info(n_workers=-1)["workers"].values()
        return resident_memory_mb() + sum(w.get("metrics", {}).get("memory", 0) for w in workers) / 2**20

    def close(self, abort: bool = False) -> None:
        """Drop the partitions from the workers' memory (on a stop, without waiting for them)."""
        futures = [self._submit(_drop_partition, i) for i in range(len(self.homes))]
        if not abort:
            self.client.gather(futures)


def _item(value, *path: int):
    for index in path:
        value = value[index]
    return value


def distributed_check(
    model: Model,
    client,
    max_depth: int | None = None,
    max_states: int | None = None,
    stop_at_first: bool = True,
    quiet: bool = True,
    reduction: Callable[[Hashable, list], list] | None = None,
    canonical: Callable[[Hashable], Hashable] | None = None,
    observe: Callable[[Hashable], Hashable] | None = None,
    partitions: int | None = None,
) -> CheckResult:
    """`engine.check(model, "bfs", ...)` on a Dask cluster, with the same result (counts, verdict,
    violations and traces, witnesses, completeness); `seconds` is the wall time here.

    client: a distributed.Client or an infrastructure.executors.DaskExecutor. partitions: how many
    fingerprint partitions (default: one per worker), spread round-robin over the workers in
    address order. The model, its properties, `reduction`, `canonical` and `observe` travel to
    the workers by cloudpickle (the outcomes of `observe` come back to the client). Liveness
    (`eventually`, which needs the whole graph) and DFS stay with the single-process engine.
    """
    client = _client_of(client)
    workers = sorted(client.scheduler_info(n_workers=-1)["workers"])
    if not workers:
        raise ValueError("the Dask cluster has no workers")
    count = partitions or len(workers)
    if count < 1:
        raise ValueError(f"partitions must be at least 1, got {count}")
    key = getattr(model, "portable_fingerprint", None)
    initial = list(model.initial_states())
    sample = None if not initial else (canonical or (lambda s: s))(initial[0])
    mode = "hash" if sample is None else owner_mode(sample if key is None else key(sample))
    spec = SearchSpec("", count, stop_at_first=stop_at_first, max_depth=max_depth, owner_mode=mode, model_fingerprint=False)
    hooks = Hooks(canonical=canonical, reduction=reduction, observe=observe)
    return PartitionedSearch(model, spec, DaskPartitions.factory(client, model, hooks), max_states=max_states,
                             progress=Progress(quiet), hooks=hooks).run()
