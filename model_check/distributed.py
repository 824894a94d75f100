"""Distributed model checking on Dask: level-synchronous BFS partitioned by state fingerprint.

As in TLC's distributed mode, every state belongs to one partition, chosen by a process-stable
hash of its fingerprint. Each partition lives on one Dask worker,
pinned there, and keeps its part of the visited set (with parent fingerprints, for traces) and
of the frontier in that worker's memory. One level is two rounds of tasks: every partition
expands its frontier and buckets the successors by owner, then every owner absorbs its buckets
(moved worker to worker by Dask), keeps the unseen states and checks them. The client only sees
per-level summaries, violations and witnesses.

Identical results. Every event gets a position: an initial state (i,), the successor by action
j of the state at position p is p + (j,); ordering positions level by level, then
lexicographically, is exactly the order in which `engine.check` (BFS) meets them, and the
position a state is first reached at is the one the engine numbers it by. So the first
violation, the first witness of each `sometimes` property, the `max_states` cut and every count
(states, transitions, boundary states, pruned actions) are those of `engine.check(model, "bfs",
...)` with the same arguments, and so are the traces: the parent kept for each state is the one
of its smallest position. A counterexample is rebuilt by following parent fingerprints from
partition to partition back to an initial state, then replaying the actions on the client.

Fingerprints must mean the same in every process. `model.fingerprint` need not (HotStuffModel's
numbers node states in the order one process interns them), so the visited sets hold
`model.portable_fingerprint(state)` when the model has it, else the states themselves: the same
count as the engine's whenever the model's own fingerprint is exact, as the engine assumes.
Likewise `canonical` and `reduction` must be pure functions of the state, equal in every process
(no interned numbers, no `repr` of frozensets, whose order depends on the hash seed).
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import operator
import pickle
import time
import uuid
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field

import cloudpickle

from hotstuff_spec.encoding import encode_canonical

from .engine import ALWAYS, SOMETIMES, CheckResult, Model, Progress, Trace, Violation

TRANSITION, STATE = 0, 1  # at one position the engine reports transition violations first

# Partitions held by this process (a Dask worker), by (run id, partition index).
_PARTITIONS: dict[tuple[str, int], _Partition] = {}


_LEAVES = (type(None), bool, int, str, bytes, float)
_DIGEST_CACHE: dict = {}  # value -> digest, per process: states share most of their parts
_DIGEST_CACHE_LIMIT = 200_000


def stable_digest(value: object) -> bytes:
    """A digest of `value` equal in every process exactly when the values are equal: the
    canonical encoding of hotstuff_spec.encoding (same types: tuples, frozensets, frozen
    dataclasses, enums, scalars), built Merkle-style from the digests of the parts, which are
    cached, so that a successor state, which shares all but a few parts with its parent, costs a
    few encodings rather than a walk of the whole state. (Python's `hash` will not do: it is
    salted for str and bytes and, before 3.12, by address for None.) Values equal only across
    types (1 == True == 1.0) are told apart, as by the canonical encoding."""
    kind = type(value)
    if kind in _LEAVES or isinstance(value, enum.Enum):
        return encode_canonical(value)
    known = _DIGEST_CACHE.get(value)
    if known is not None:
        return known
    if isinstance(value, tuple):  # a NamedTuple equals the plain tuple of its fields, and digests alike
        raw = b"(" + _framed_all(stable_digest(item) for item in value)
    elif kind is frozenset:
        raw = b"{" + _framed_all(sorted(stable_digest(item) for item in value))
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        content = getattr(value, "content_digest", None)
        if callable(content):  # spec blocks: their id already is a digest of their content
            raw = b"#" + content().encode()
        else:
            raw = b"D" + _framed(type(value).__qualname__.encode()) + _framed_all(
                stable_digest(getattr(value, f.name)) for f in dataclasses.fields(value))
    else:
        raise TypeError(f"{kind.__name__} value {value!r:.60} has no process-stable digest; give the model a "
                        "`fingerprint(state)` returning bytes, or states of tuples, frozensets, frozen dataclasses and scalars")
    digest = hashlib.blake2b(raw, digest_size=16).digest()
    if len(_DIGEST_CACHE) >= _DIGEST_CACHE_LIMIT:
        _DIGEST_CACHE.clear()
    _DIGEST_CACHE[value] = digest
    return digest


def _framed(raw: bytes) -> bytes:
    return len(raw).to_bytes(4, "big") + raw


def _framed_all(parts) -> bytes:
    parts = list(parts)
    return len(parts).to_bytes(4, "big") + b"".join(_framed(part) for part in parts)


def partition_of(key: Hashable, partitions: int) -> int:
    """The partition owning a fingerprint, the same in every process (bytes fingerprints, such as
    a model's blake2b digests, are used as they are)."""
    if partitions == 1:
        return 0
    raw = key if isinstance(key, bytes) else stable_digest(key)
    return int.from_bytes(hashlib.blake2b(raw, digest_size=8).digest(), "big") % partitions


@dataclass(frozen=True)
class _Options:
    partitions: int
    homes: tuple[str, ...]  # partition -> worker address
    max_depth: int | None
    stop_at_first: bool
    reduction: Callable | None
    canonical: Callable | None
    observe: Callable | None


@dataclass
class _Expanded:
    """What one frontier state's expansion did, for counting up to a cut inside a level."""

    position: tuple
    pruned_actions: int
    transitions: tuple[int, ...]  # action indices that produced a successor
    symmetric: tuple[int, ...]  # of those, the ones canonical() replaced by a representative


@dataclass
class _LevelRecord:
    """A partition's part of the level being discovered (depth = level)."""

    expanded: list[_Expanded] = field(default_factory=list)
    new_positions: list[tuple] = field(default_factory=list)  # sorted
    boundary_positions: list[tuple] = field(default_factory=list)
    depth_cut_positions: list[tuple] = field(default_factory=list)
    violations: list[tuple] = field(default_factory=list)
    witnesses: dict[int, tuple] = field(default_factory=dict)  # property index -> (position, key)
    outcomes: list[tuple] = field(default_factory=list)  # (position, observe(state)), when observing


class _Partition:
    """One partition's visited set, frontier and the record of the current level (worker side)."""

    def __init__(self, model: Model, index: int, options: _Options):
        self.model, self.index, self.options = model, index, options
        properties = list(model.properties())
        self.state_always = [(i, p) for i, p in enumerate(properties) if p.expectation == ALWAYS and p.over == "state"]
        self.transition_always = [(i, p) for i, p in enumerate(properties) if p.expectation == ALWAYS and p.over == "transition"]
        self.sometimes = {i: p for i, p in enumerate(properties) if p.expectation == SOMETIMES}
        self.within = getattr(model, "within_bounds", None)
        self.fingerprint = getattr(model, "portable_fingerprint", None)
        self.visited: dict[Hashable, tuple | None] = {}  # key -> (parent key, action), None if initial
        self.initial: dict[Hashable, Hashable] = {}  # key -> initial state (traces replay from it)
        self.frontier: list[tuple[tuple, Hashable, Hashable]] = []  # (position, key, state), sorted
        self.level = _LevelRecord()

    def key_of(self, state):
        return state if self.fingerprint is None else self.fingerprint(state)

    def expand(self) -> tuple[dict, list]:
        """Successors of the frontier, bucketed by owning partition (each bucket keeps, per key,
        the candidate of smallest position only)."""
        model, options = self.model, self.options
        buckets: list[dict] = [{} for _ in range(options.partitions)]
        record = self.level = _LevelRecord()
        for position, key, state in self.frontier:
            actions = list(model.actions(state))
            pruned = 0
            if options.reduction is not None:
                reduced = options.reduction(state, actions)
                pruned, actions = len(actions) - len(reduced), reduced
            made, symmetric = [], []
            for j, action in enumerate(actions):
                after = model.next_state(state, action)
                if after is None:
                    continue
                made.append(j)
                here = position + (j,)
                for index, prop in self.transition_always:
                    if not prop.condition(state, after):
                        record.violations.append((here, TRANSITION, index, prop.reason(state, after), key, action, after))
                if options.canonical is not None:
                    representative = options.canonical(after)
                    if representative is not after:
                        symmetric.append(j)
                    after = representative
                after_key = self.key_of(after)
                bucket = buckets[partition_of(after_key, options.partitions)]
                if after_key not in bucket:  # positions grow within a partition's pass: the first is the smallest
                    bucket[after_key] = (here, after, key, action)
            record.expanded.append(_Expanded(position, pruned, tuple(made), tuple(symmetric)))
        self.frontier = []
        summary = {"expanded": len(record.expanded),
                   "first_violation": min((v[0] for v in record.violations), default=None)}
        return summary, [self._for(q, list(bucket.items())) for q, bucket in enumerate(buckets)]

    def _for(self, partition: int, bucket: list):
        """A bucket as partition `partition` will get it: as it is on this worker, packed for another."""
        homes = self.options.homes
        return bucket if homes[partition] == homes[self.index] else _pack(bucket)

    def route(self, candidates: list) -> list:
        """Bucket the initial states by owner."""
        buckets: list[list] = [[] for _ in range(self.options.partitions)]
        for key, candidate in candidates:
            buckets[partition_of(key, self.options.partitions)].append((key, candidate))
        return [self._for(q, bucket) for q, bucket in enumerate(buckets)]

    def absorb(self, level: int, pending: frozenset[int], buckets: list[bytes | list]) -> dict:
        """Keep the unseen states of this level (smallest position first), check them, and build
        the next frontier. The summary carries the level's tally, for when nothing cuts it short."""
        best: dict = {}
        for bucket in buckets:
            for key, candidate in pickle.loads(bucket) if isinstance(bucket, bytes) else bucket:
                if key in self.visited:
                    continue
                known = best.get(key)
                if known is None or candidate[0] < known[0]:
                    best[key] = candidate
        record = self.level
        max_depth = self.options.max_depth
        for key, (position, state, parent, action) in sorted(best.items(), key=lambda item: item[1][0]):
            self.visited[key] = None if parent is None else (parent, action)
            if parent is None:
                self.initial[key] = state
            record.new_positions.append(position)
            if self.options.observe is not None:
                record.outcomes.append((position, self.options.observe(state)))
            for index, prop in self.state_always:
                if not prop.condition(state):
                    record.violations.append((position, STATE, index, prop.reason(state), key, None, None))
            for index in pending:
                if index not in record.witnesses and self.sometimes[index].condition(state):
                    record.witnesses[index] = (position, key)
            if self.within is not None and not self.within(state):
                record.boundary_positions.append(position)
            elif max_depth is not None and level >= max_depth:
                record.depth_cut_positions.append(position)
            else:
                self.frontier.append((position, key, state))
        record.violations.sort(key=lambda v: (v[0], v[1], v[2]))
        return {
            "new": len(record.new_positions),
            "frontier": len(self.frontier),
            "first_violation": record.violations[0][0] if record.violations else None,
            "tally": self.tally(None),
        }

    def tally(self, limit: tuple | None) -> dict:
        """This partition's counts for the current level, up to position `limit` (inclusive;
        None: the whole level). A state is expanded up to the cut when its position is at most
        limit[:-1]; it was reached when its position is at most limit."""
        record = self.level

        def within(position: tuple) -> bool:
            return limit is None or position <= limit

        parent_limit = None if limit is None else limit[:-1]
        transitions = symmetric = pruned = expanded = 0
        for item in record.expanded:
            if parent_limit is not None and item.position > parent_limit:
                break
            expanded += 1
            pruned += item.pruned_actions
            if parent_limit is not None and item.position == parent_limit:
                last = limit[-1]
                transitions += sum(1 for j in item.transitions if j <= last)
                symmetric += sum(1 for j in item.symmetric if j <= last)
            else:
                transitions += len(item.transitions)
                symmetric += len(item.symmetric)
        frontier_left = sum(1 for item in record.expanded if parent_limit is not None and item.position > parent_limit)
        return {
            "states": sum(1 for p in record.new_positions if within(p)),
            "boundary": sum(1 for p in record.boundary_positions if within(p)),
            "depth_cut": any(within(p) for p in record.depth_cut_positions),
            "frontier_reached": sum(1 for p, _, _ in self.frontier if within(p)),
            "frontier_left": frontier_left,
            "expanded": expanded,
            "transitions": transitions,
            "symmetric": symmetric,
            "pruned_actions": pruned,
            "violations": _pack([v for v in record.violations if within(v[0])]),
            "witnesses": {i: w for i, w in record.witnesses.items() if within(w[0])},
            "outcomes": _pack({outcome for p, outcome in record.outcomes if within(p)}),
        }

    def parents(self, keys: list) -> dict[int, tuple]:
        """For each key this partition owns, by its index in `keys`: ("initial", state) or
        ("step", parent key, action)."""
        out = {}
        for i, key in enumerate(keys):
            link = self.visited.get(key, False)
            if link is None:
                out[i] = ("initial", self.initial[key])
            elif link is not False:
                out[i] = ("step", link[0], link[1])
        return out


def _pack(bucket: list) -> bytes:
    """One pickle per bucket: Dask would pickle a list item by item, losing the sharing between
    states (a state's blocks are those of its neighbours), about ten times slower to move."""
    return cloudpickle.dumps(bucket, protocol=pickle.HIGHEST_PROTOCOL)


# ----------------------------------------------------------------------------- worker-side tasks


def _setup(run: str, index: int, model: Model, options: _Options) -> None:
    _PARTITIONS[(run, index)] = _Partition(model, index, options)


def _expand(run: str, index: int) -> tuple:
    summary, buckets = _PARTITIONS[(run, index)].expand()
    return (summary, *buckets)


def _route(run: str, index: int, candidates: list) -> tuple:
    return (None, *_PARTITIONS[(run, index)].route(candidates))


def _absorb(run: str, index: int, level: int, pending: frozenset[int], *buckets: bytes | list) -> dict:
    return _PARTITIONS[(run, index)].absorb(level, pending, list(buckets))


def _tally(run: str, index: int, limit: tuple | None) -> dict:
    return _PARTITIONS[(run, index)].tally(limit)


def _new_positions(run: str, index: int) -> list[tuple]:
    return _PARTITIONS[(run, index)].level.new_positions


def _parents(run: str, index: int, keys: bytes) -> bytes:
    return _pack(_PARTITIONS[(run, index)].parents(pickle.loads(keys)))


def _teardown(run: str, index: int) -> None:
    _PARTITIONS.pop((run, index), None)


# ----------------------------------------------------------------------------- the client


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


def _sort_key(position: tuple) -> tuple:
    return (len(position), position)


class _Run:
    """The client's handle on the partitions of one search."""

    def __init__(self, client, model: Model, options: _Options):
        self.client, self.model, self.options = client, model, options
        self.id = uuid.uuid4().hex
        self.partitions = options.partitions
        self.home = options.homes

    def submit(self, function, index: int, *args):
        return self.client.submit(function, self.id, index, *args, workers=[self.home[index]],
                                  allow_other_workers=False, pure=False)

    def on_all(self, function, *args) -> list:
        return self.client.gather([self.submit(function, i, *args) for i in range(self.partitions)])

    def setup(self) -> None:
        [model] = self.client.scatter([_for_workers(self.model)], broadcast=True, hash=False)
        self.on_all(_setup, model, self.options)

    def teardown(self) -> None:
        self.on_all(_teardown)

    def _slice(self, produced: dict[int, object]) -> tuple[list, list[list]]:
        """From tasks returning (summary, bucket 0, bucket 1, ...): the summary futures, and per
        destination the bucket futures, each sliced on its source worker (so a worker receives
        only the states it owns, straight from the worker that made them)."""
        def item(p: int, i: int):
            return self.client.submit(operator.getitem, produced[p], i, workers=[self.home[p]],
                                      allow_other_workers=False, pure=False)

        slices = [[item(p, 1 + q) for p in produced] for q in range(self.partitions)]
        return [item(p, 0) for p in produced], slices

    def route(self, candidates: list) -> list[list]:
        [scattered] = self.client.scatter([candidates], workers=[self.home[0]], hash=False)
        return self._slice({0: self.submit(_route, 0, scattered)})[1]

    def expand(self) -> tuple[list, list[list]]:
        """Expand every frontier: futures of the summaries, and of the successors' buckets per owner."""
        return self._slice({p: self.submit(_expand, p) for p in range(self.partitions)})

    def absorb(self, level: int, pending: frozenset[int], incoming: list[list], expanded: list) -> tuple[list[dict], list[dict]]:
        """The absorb summaries, and those of the expansion (gathered together: one round trip a level)."""
        absorbed = [self.submit(_absorb, q, level, pending, *incoming[q]) for q in range(self.partitions)]
        results = self.client.gather(absorbed + expanded)
        return results[:self.partitions], results[self.partitions:]

    def trace_to(self, keys: list) -> list[Trace]:
        """Traces to several states at once: one round of tasks per step back, each partition
        answering for the keys it owns."""
        paths: list[list] = [[] for _ in keys]  # reversed actions
        roots: list = [None] * len(keys)
        current = dict(enumerate(keys))
        while current:
            asked = list(current)
            [sent] = self.client.scatter([_pack([current[i] for i in asked])], broadcast=True, hash=False)
            # every partition answers for the keys it owns (cheaper than digesting them here)
            for answers in self.on_all(_parents, sent):
                for j, answer in pickle.loads(answers).items():
                    i = asked[j]
                    if answer[0] == "initial":
                        roots[i] = answer[1]
                        del current[i]
                    else:
                        paths[i].append(answer[2])
                        current[i] = answer[1]
        return [self._replay(root, list(reversed(path))) for root, path in zip(roots, paths)]

    def _replay(self, root, actions: list) -> Trace:
        state, states = root, [root]
        for action in actions:
            state = self.model.next_state(state, action)
            if self.options.canonical is not None:  # the search stored representatives; so does the trace
                state = self.options.canonical(state)
            states.append(state)
        return Trace(states, actions)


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
    address order. The model, its properties, `reduction` and `canonical` travel to the workers
    by (cloud)pickle, and so does `observe` (its outcomes come back to the client). Liveness (`eventually`, which needs the whole graph) and DFS stay with the
    single-process engine.
    """
    started = time.perf_counter()
    client = _client_of(client)
    workers = sorted(client.scheduler_info(n_workers=-1)["workers"])
    if not workers:
        raise ValueError("the Dask cluster has no workers")
    count = partitions or len(workers)
    if count < 1:
        raise ValueError(f"partitions must be at least 1, got {count}")
    homes = tuple(workers[i % len(workers)] for i in range(count))
    options = _Options(count, homes, max_depth, stop_at_first, reduction, canonical, observe)
    properties = list(model.properties())
    fingerprint = getattr(model, "portable_fingerprint", None)
    result = CheckResult(witnesses={p.name: None for p in properties if p.expectation == SOMETIMES})
    pending = frozenset(i for i, p in enumerate(properties) if p.expectation == SOMETIMES)
    progress = Progress(quiet)

    initial: list = []
    seen_initial: set = set()
    for i, state in enumerate(model.initial_states()):
        if canonical is not None:
            state = canonical(state)
        key = state if fingerprint is None else fingerprint(state)
        if key in seen_initial:
            continue
        seen_initial.add(key)
        initial.append((key, ((i,), state, None, None)))

    run = _Run(client, model, options)
    run.setup()
    try:
        incoming = run.route(initial)
        level, counted, frontier = 0, 0, 0
        found: list[tuple] = []  # (sort key, kind, property index, violation record)
        expanded: list = []  # futures of the summaries of the expansion that produced this level
        while True:
            summaries, expand_summaries = run.absorb(level, pending, incoming, expanded)
            new = sum(s["new"] for s in summaries)
            limit = None
            if stop_at_first:
                firsts = [s["first_violation"] for s in summaries + expand_summaries if s["first_violation"] is not None]
                limit = min(firsts) if firsts else None
            cut = None
            if level and max_states is not None and counted + new >= max_states:
                # the engine checks `states >= max_states` before each expansion: it stops after
                # expanding the parent of the (max_states - counted)-th new state of this level
                positions = sorted(p for chunk in run.on_all(_new_positions) for p in chunk)
                parent = positions[max_states - counted - 1][:-1]
                cut = parent + (float("inf"),)
            bound = limit if cut is None or (limit is not None and limit < cut) else cut
            tallies = [s["tally"] for s in summaries] if bound is None else run.on_all(_tally, bound)
            counted += sum(t["states"] for t in tallies)
            result.boundary_states += sum(t["boundary"] for t in tallies)
            result.transitions += sum(t["transitions"] for t in tallies)
            if any(t["expanded"] for t in tallies):
                result.max_depth = level - 1
            if canonical is not None:
                result.pruned["symmetric"] = result.pruned.get("symmetric", 0) + sum(t["symmetric"] for t in tallies)
            if reduction is not None:
                result.pruned["actions"] = result.pruned.get("actions", 0) + sum(t["pruned_actions"] for t in tallies)
            if any(t["depth_cut"] for t in tallies):
                result.complete = False
            for t in tallies:
                if observe is not None:
                    result.outcomes |= pickle.loads(t["outcomes"])
                found.extend((_sort_key(v[0]), v[1], v[2], v) for v in pickle.loads(t["violations"]))
            firsts_by_property: dict[int, tuple] = {}
            for t in tallies:
                for index, (position, key) in t["witnesses"].items():
                    if index not in firsts_by_property or position < firsts_by_property[index][0]:
                        firsts_by_property[index] = (position, key)
            if firsts_by_property:
                traces = run.trace_to([key for _, key in firsts_by_property.values()])
                for index, trace in zip(firsts_by_property, traces):
                    result.witnesses[properties[index].name] = trace
                pending = pending - set(firsts_by_property)
            frontier = sum(t["frontier_reached"] for t in tallies)
            progress.update(counted, frontier, level)
            if bound is not None and bound is cut:
                if frontier or sum(t["frontier_left"] for t in tallies):
                    result.complete = False
                break
            if bound is not None or not frontier:
                break
            if max_states is not None and counted >= max_states:
                result.complete = False  # cut before the first expansion of the next level
                break
            expanded, incoming = run.expand()
            level += 1
        found.sort(key=lambda item: item[:3])
        violation_traces = _violation_traces(run, [item[3] for item in found])
        for (_, _, index, record), trace in zip(found, violation_traces):
            result.violations.append(Violation(properties[index], record[3], trace))
        if stop_at_first and result.violations:  # as the engine: stopped at a violation, not exhausted
            result.complete, result.stopped = False, result.stopped or "violation"
    finally:
        run.teardown()
        progress.close()
    result.distinct_states = counted
    result.seconds = time.perf_counter() - started
    return result


def _violation_traces(run: _Run, records: list[tuple]) -> list[Trace]:
    """State violations: the trace to the state. Transition violations: the trace to the state
    before, plus the step (its raw successor, before any canonical() mapping, as in the engine)."""
    traces = run.trace_to([record[4] for record in records])
    for record, trace in zip(records, traces):
        if record[1] == TRANSITION:
            trace.states.append(record[6])
            trace.actions.append(record[5])
    return traces


# ----------------------------------------------------------------------------- the partitioned search's Dask transport

# model_check.parallel.Partition objects held by this process (a Dask worker), by (run id, partition index).
_SEARCH_PARTITIONS: dict = {}


def _build_partition(run: str, index: int, spec, path: list[str], model) -> None:
    import sys

    from .parallel import Partition

    sys.path.extend(p for p in path if p not in sys.path)  # modules the client imports, this worker can
    _SEARCH_PARTITIONS[(run, index)] = Partition(spec, index, model)


def _call_partition(run: str, index: int, method: str, args: tuple):
    return getattr(_SEARCH_PARTITIONS[(run, index)], method)(*args)


def _absorb_buckets(run: str, index: int, pending: frozenset, depth: int, *buckets: bytes) -> dict:
    return _SEARCH_PARTITIONS[(run, index)].absorb(list(buckets), pending, depth)


def _drop_partition(run: str, index: int) -> None:
    _SEARCH_PARTITIONS.pop((run, index), None)


class DaskPartitions:
    """The transport of `model_check.parallel.PartitionedSearch` on a Dask cluster: the same
    partitioned search as on local processes, across machines. Partition q lives on worker q
    (round-robin in address order), in that worker's memory, built there by importing the model
    from its reference (or from `model`, shipped by cloudpickle); a level is one graph of tasks:
    every partition expands, each bucket is sliced on the worker that made it and moves straight
    to its owner's absorb, and the client gathers only the summaries."""

    @staticmethod
    def factory(client, model=None):
        """`transport` for `parallel_check`: a DaskPartitions on `client` (a Client or a DaskExecutor)."""
        return lambda spec: DaskPartitions(client, spec, model)

    def __init__(self, client, spec, model=None):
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
        self.client.gather([self._submit(_build_partition, i, spec, list(sys.path), shipped) for i in range(spec.partitions)])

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

        def piece(p: int, *path: int):
            return self.client.submit(_item, expanded[p], *path, workers=[self.homes[p]], allow_other_workers=False, pure=False)

        summaries = [piece(p, 0) for p in range(count)]
        absorbed = [self._submit(_absorb_buckets, q, pending, depth, *[piece(p, 1, q) for p in range(count) if p != q])
                    for q in range(count)]
        results = self.client.gather(summaries + absorbed)
        return results[:count], results[count:]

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
