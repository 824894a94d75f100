"""Partitioned breadth-first search: states owned by fingerprint, successors exchanged in batches, the serial engine's result.

`parallel_check(reference, workers=N)` runs the BFS of `engine.check` in N worker processes (or,
with `model_check.distributed.DaskPartitions`, on N Dask workers: the same search, another
transport). Every state belongs to one partition, chosen from a process-stable fingerprint of
the state (or of the model's `fingerprint(state)`, or of `state[model.owner_part]` when the model
names such a slice: states that share it then share a partition, and so the memos a model keys
by it); each partition keeps its part of the visited
set (the states in exact mode, 64-bit fingerprints in a `FingerprintSet` with "64"), a parent
link per state (the parent's partition and number, and which of its actions led here) and its
part of the frontier. One level is one round: every partition expands its frontier and buckets
the successors by owner, the buckets move (one pickle per bucket, numpy arrays of ints where the
states are ints), and every owner keeps the new ones and checks them.

Identical results. Within a level the serial engine meets the successors in the order (rank of
the parent in its level, index of the action), and numbers new states in that order. Here every
successor carries that pair as one int, its *key*; an owner keeps, of the copies of a state it is
sent, the one with the smallest key: the serial engine's first occurrence, so its parent (hence
every trace) is the serial one. The coordinator merges the partitions' sorted keys into the next
level's ranks. So the first event of the level in the serial order is the smallest key: a stop
at a violation or deadlock, a `max_states` cut (before the expansion of the first parent after
the one whose successor reached the bound) and every count up to it (distinct states,
transitions, boundary states, states left on the queue, the symmetric successors, the witnesses
found) are those of `engine.check(model, "bfs", ...)`. Counterexamples are rebuilt as TLC does:
parent links from partition to partition back to an initial state, then the actions re-executed.

What a model must satisfy to run in parallel (checked where it can be, else a ModelError):
- it is named by a reference (`package.module:ATTR`, `path/to/file.py:ATTR`) that every worker
  imports and resolves to an equal model: no closures travel, and construction is deterministic;
- its states and actions pickle (they travel between processes);
- a state's fingerprint means the same in every process: ints, and tuples and frozensets of
  ints, floats and bools, are hashed by Python alike everywhere; anything else (strings, None,
  enums, dataclasses) is partitioned by `digests.stable_digest`, slower. A model whose states
  are numbers handed out per process (the packed HotStuff model) says `portable_states = False`
  and runs in one process only, unless it `shares_numbering` (packed_portable.py): each partition
  numbers in its own tables, reports what it numbered while expanding a level, adopts the
  coordinator's numbering (`settle`) before its successors are bucketed, and expands its states
  in its own numbers;
- `canonical`, `is_terminal`, `within_bounds` and the properties are functions of the state alone.
"""

from __future__ import annotations

import gc
import pickle
import time
import traceback
from array import array
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from operator import itemgetter

import numpy as np

from infrastructure.gc_pause import cyclic_gc_paused
from infrastructure.stopping import handing_back

from .engine import (
    ALWAYS,
    DEADLOCK,
    SOMETIMES,
    CheckResult,
    ProgressLines,
    Trace,
    Violation,
    resident_memory_mb,
)
from .fingerprints import INT_MODULUS, SPREAD, FingerprintSet, collision_report, spread
from .user_models import ModelError, load_model

ACTION_BITS = 20  # a key is rank << ACTION_BITS | action index
DEADLOCK_INDEX = (1 << ACTION_BITS) - 1  # a deadlock's key: after every action of its state
LOCAL_BITS = 40  # a parent link is partition << LOCAL_BITS | the parent's number there
FRONTIER, BOUNDARY, DEPTH_CUT = 0, 1, 2  # what became of a new state
TRANSITION_EVENT, VISIT_EVENT = 0, 1  # at one key the serial engine checks the step before the state
CHECK_EVERY = 1024  # states expanded between progress reports and memory checks


class ParallelError(RuntimeError):
    """A worker failed (its traceback is the message) or died."""


# ----------------------------------------------------------------------------- fingerprints


def hash_stable(value: object) -> bool:
    """Whether Python's `hash` of `value` is the same in every process: ints, floats and bools,
    and tuples (NamedTuples too) and frozensets of them. Not str or bytes (salted per process),
    nor None before Python 3.12 (hashed by address), nor enums (hashed by their name)."""
    kind = type(value)
    if kind in (int, bool, float):
        return True
    if isinstance(value, tuple) and kind.__hash__ is tuple.__hash__ or kind is frozenset:
        return all(hash_stable(item) for item in value)
    return False


def owner_mode(key: Hashable) -> str:
    """How the partitions agree on a key's owner, chosen from a sample key: "int" (the engine's
    int hash, modulo a 63-bit prime), "hash" (Python's, stable for these types) or "digest"
    (digests.stable_digest); ModelError when there is none."""
    if type(key) is int:
        return "int"
    if hash_stable(key):
        return "hash"
    from .digests import stable_digest  # imported only for such models: it brings the spec's encoding

    try:
        stable_digest(key)
    except TypeError as error:
        raise ModelError(f"cannot run in parallel: {error}") from None
    return "digest"


def owners_of(fingerprints: np.ndarray, partitions: int) -> np.ndarray:
    """The owner of each (spread, uint64) fingerprint: its range among `partitions` equal ranges
    of the top 32 bits (multiplication by the odd spread constant mixes into the top bits)."""
    return ((fingerprints >> np.uint64(32)) * np.uint64(partitions)) >> np.uint64(32)


def owners_by_part(states, part: slice, partitions: int) -> np.ndarray:
    """The owner of each state by the slice of it a model names (`owner_part`): states sharing
    that part share a partition (the part holds ints, whose hash is the same in every process)."""
    return owners_of(spread([hash(state[part]) for state in states]), partitions)


@dataclass(frozen=True)
class SearchSpec:
    """What every partition is told: the model's reference and the search's settings."""

    reference: str
    partitions: int
    fingerprint: str = "exact"
    max_depth: int | None = None
    deadlock: bool = False
    canonical: bool = False  # use the model's `canonical(state)`
    stop_at_first: bool = True
    owner_mode: str = "hash"
    memory_mb: float | None = None  # per partition: a partition past it stops expanding
    model_fingerprint: bool = True  # key the visited set by the model's `fingerprint(state)` (else by the state)
    arguments: tuple | None = None  # the reference names a function that every worker calls with these to build the model


@dataclass(frozen=True)
class Hooks:
    """What `engine.check` takes as functions rather than from the model (shipped by cloudpickle,
    so only on Dask): symmetry, partial-order reduction, an observer of every visited state."""

    canonical: Callable | None = None
    reduction: Callable | None = None
    observe: Callable | None = None


NO_HOOKS = Hooks()


def _key_function(model, model_fingerprint: bool = True) -> Callable | None:
    key = getattr(model, "portable_fingerprint", None)
    if key is not None or not model_fingerprint:
        return key
    return getattr(model, "fingerprint", None)


def _canonical_of(model, spec: SearchSpec, hooks: Hooks) -> Callable | None:
    if hooks.canonical is not None:
        return hooks.canonical
    return getattr(model, "canonical", None) if spec.canonical else None


# ----------------------------------------------------------------------------- one partition


class Partition:
    """One partition's part of the search: its visited set, parent links and frontier, and the
    level being discovered (kept until the next expansion, for a stop's tally)."""

    def __init__(self, spec: SearchSpec, index: int, model=None, report: Callable | None = None, hooks: Hooks = NO_HOOKS):
        self.spec, self.index = spec, index
        self.model = model = build_model(spec) if model is None else model
        if spec.partitions > 1 and hasattr(model, "share_memos"):  # a model's bounded memos, shared out
            model.share_memos(spec.partitions)
        # a model whose states are numbered per process, the numbering shared level by level (packed_portable.py)
        self.shared = getattr(model, "shares_numbering", False)
        self.report = report  # report(states expanded, successors generated) during an expansion
        properties = list(model.properties())
        self.state_always = [(i, p) for i, p in enumerate(properties) if p.expectation == ALWAYS and p.over == "state"]
        self.transition_always = [(i, p) for i, p in enumerate(properties) if p.expectation == ALWAYS and p.over == "transition"]
        self.sometimes = [(i, p) for i, p in enumerate(properties) if p.expectation == SOMETIMES]
        self.within = getattr(model, "within_bounds", None)
        self.is_terminal = getattr(model, "is_terminal", None)
        self.canonical = _canonical_of(model, spec, hooks)
        self.reduction, self.observe = hooks.reduction or getattr(model, "reduction", None), hooks.observe
        self.model_key = _key_function(model, spec.model_fingerprint)
        self.owner_part = getattr(model, "owner_part", None)  # a slice of a state that decides its partition
        self.all_hold_in = getattr(model, "all_hold_in", None) if self.state_always else None
        self.all_hold_on_step = getattr(model, "all_hold_on_step", None) if self.transition_always else None
        self.successor = model.successor if self.all_hold_on_step is not None else None
        self.exact = spec.fingerprint == "exact"
        self.hasher: Callable = INT_MODULUS.__rmod__ if spec.owner_mode == "int" else hash
        self.ids: dict = {}
        self.store = FingerprintSet()
        self.parents = array("q")  # per local number: the parent's link, -1 for an initial state
        self.action_index = array("I")
        self.initial: dict[int, Hashable] = {}
        # the level last discovered here, in key order
        self.new_keys = np.empty(0, dtype=np.int64)
        self.new_kinds = np.empty(0, dtype=np.uint8)
        self.new_fingerprints = np.empty(0, dtype=np.uint64)
        self.frontier_at = np.empty(0, dtype=np.int64)  # positions of the expandable ones among them
        self.frontier_states: list | np.ndarray = []
        self.frontier_ids = np.empty(0, dtype=np.int64)
        self.visit_events: list[tuple] = []
        self.witnesses: dict[int, tuple] = {}  # property index -> (key, local number), this level
        self.outcomes: list[tuple] = []  # (key, observe(state)) of this level's new states, when observing
        # the expansion last made here
        self.frontier_ranks = np.empty(0, dtype=np.int64)
        self.candidate_keys = np.empty(0, dtype=np.int64)
        self.symmetric_keys = np.empty(0, dtype=np.int64)
        self.pruned = np.empty(0, dtype=np.int64)  # per state expanded: actions the reduction removed
        self.expand_events: list[tuple] = []
        self.own_bucket: dict | None = None
        self.successors: tuple | None = None  # (states, links) expanded, until the numbering is settled
        self.sent_states = self.sent_bytes = 0  # successors pickled for other partitions, and their bytes
        self.built_at = time.process_time()

    # -- the initial states (checked by the coordinator)

    def seed(self, ranks: list[int], states: list, kinds: list[int]) -> None:
        base = len(self.parents)
        for offset, state in enumerate(states):
            self.initial[base + offset] = state
            self.parents.append(-1)
            self.action_index.append(0)
            if self.exact:
                self.ids[self._key(state)] = base + offset
        fingerprints = self._fingerprints(states)
        if not self.exact:
            self.store.add(np.unique(fingerprints))
        self._new_level(np.array(ranks, dtype=np.int64), np.array(kinds, dtype=np.uint8), fingerprints,
                        self.model.local_states(states) if self.shared else states, base)

    def _key(self, state):
        return state if self.model_key is None else self.model_key(state)

    def _fingerprints(self, states) -> np.ndarray:
        """The engine's 64-bit fingerprints of `states` (what fingerprint mode stores)."""
        if isinstance(states, np.ndarray):
            values = states % np.uint64(INT_MODULUS)
            values *= SPREAD
            return values
        keys = states if self.model_key is None else map(self.model_key, states)
        return spread(list(map(self.hasher, keys)))

    def _new_level(self, keys: np.ndarray, kinds: np.ndarray, fingerprints, states, base: int) -> None:
        self.new_keys, self.new_kinds, self.new_fingerprints = keys, kinds, fingerprints
        self.frontier_at = np.flatnonzero(kinds == FRONTIER)
        if isinstance(states, np.ndarray):
            self.frontier_states = states[self.frontier_at]
        else:
            self.frontier_states = [states[i] for i in self.frontier_at.tolist()]
        self.frontier_ids = self.frontier_at + base

    # -- expanding

    def expand(self, ranks: np.ndarray) -> tuple[dict, list]:
        """Expand the frontier, whose states have these ranks in their level (given for every state
        of the level discovered here); returns the summary and, per other partition, its bucket
        of successors (pickled; None for this one, kept as `own_bucket`)."""
        self.frontier_ranks = ranks = ranks[self.frontier_at]
        states = self.frontier_states
        if isinstance(states, np.ndarray):
            states = states.tolist()
        self.visit_events, self.witnesses, self.outcomes = [], {}, []
        keys: list[int] = []
        afters: list = []
        counts = array("q")
        pruned = array("q")
        symmetric: list[int] = []
        events: list[tuple] = []
        self.expand_events = events
        model, deadlock, is_terminal, stop_at_first = self.model, self.spec.deadlock, self.is_terminal, self.spec.stop_at_first
        actions_of, next_state, successor = model.actions, model.next_state, self.successor
        transition_always, all_hold_on_step, canonical = self.transition_always, self.all_hold_on_step, self.canonical
        reduction = self.reduction
        add_key, add_after = keys.append, afters.append
        plain = successor is None and not transition_always and canonical is None and reduction is None
        memory_mb, report = self.spec.memory_mb, self.report
        memory = False
        change = None
        expanded = 0
        if self.shared:
            model.start_expansion(keys)
        for j, (state, rank) in enumerate(zip(states, ranks.tolist())):
            base = rank << ACTION_BITS
            before = len(keys)
            cut = False
            if plain:
                for index, action in enumerate(actions_of(state)):
                    after = next_state(state, action)
                    if after is not None:
                        add_after(after)
                        add_key(base | index)
            else:
                actions = list(actions_of(state))
                if reduction is not None:
                    reduced = reduction(state, actions)
                    pruned.append(len(actions) - len(reduced))
                    actions = reduced
                for index, action in enumerate(actions):
                    if successor is None:
                        after = next_state(state, action)
                    else:
                        after, change = successor(state, action)
                    if after is None:
                        continue
                    key = base | index
                    if all_hold_on_step is None or not all_hold_on_step(state, after, change):
                        for i, prop in transition_always:
                            if not prop.condition(state, after):
                                events.append((key, TRANSITION_EVENT, i, prop.reason(state, after), j, action, after))
                                cut = True
                    if canonical is not None:
                        representative = canonical(after)
                        if representative is not after:
                            symmetric.append(key)
                        after = representative
                    add_after(after)
                    add_key(key)
                    if cut and stop_at_first:
                        break
            produced = len(keys) - before
            if produced and keys[-1] & DEADLOCK_INDEX == DEADLOCK_INDEX:
                raise ModelError(f"cannot run in parallel: a state has more than {DEADLOCK_INDEX} actions")
            counts.append(produced)
            expanded = j + 1
            if not produced and deadlock and (is_terminal is None or not is_terminal(state)):
                events.append((base | DEADLOCK_INDEX, TRANSITION_EVENT, None, DEADLOCK.reason(state), j, None, None))
                cut = True
            if cut and stop_at_first:
                break
            if not expanded % CHECK_EVERY:
                if report is not None:
                    report(expanded, len(keys))
                if memory_mb is not None and resident_memory_mb() > memory_mb:
                    memory = True
                    break
        for position, event in enumerate(events):  # the parent's local number, for its trace
            # a step's action and state are this process's numbers: the coordinator re-executes the step
            step = (None, None) if self.shared else event[5:]
            events[position] = event[:4] + (int(self.frontier_ids[event[4]]),) + step
        self.candidate_keys = np.array(keys, dtype=np.int64)
        self.symmetric_keys = np.array(symmetric, dtype=np.int64)
        self.pruned = np.frombuffer(pruned, dtype=np.int64).copy() if reduction is not None else np.empty(0, dtype=np.int64)
        links = np.repeat(self.frontier_ids[:expanded] | (self.index << LOCAL_BITS), np.frombuffer(counts, dtype=np.int64))
        summary = {"candidates": len(keys), "symmetric": len(symmetric), "pruned": int(self.pruned.sum()), "expanded": expanded,
                   "memory": memory, "event": min((e[:2] for e in events), default=None),
                   "events": [] if stop_at_first else [(self.index,) + e for e in events]}
        if self.shared:  # bucketed once the level's new parts have their shared numbers (`bucket`)
            summary["created"] = model.created(self.candidate_keys)
            self.successors = (afters, links)
            return summary, None
        return summary, self._buckets(afters, links)

    def bucket(self, answer) -> list:
        """For a model that shares its numbering: adopt the coordinator's numbering of the level's
        new parts, then bucket the successors expanded, in shared numbers."""
        afters, links = self.successors
        self.successors = None
        self.model.adopt(answer)
        first = first_copies(afters)  # this process's numbers name one state one way: drop copies before translating
        first.sort()
        distinct = _pick(afters, first)
        del afters  # the copies go now, before the translations are made
        return self._buckets(self.model.shared_states(distinct), links[first], self.candidate_keys[first], distinct=True)

    def _buckets(self, afters: list, links: np.ndarray, keys: np.ndarray | None = None, distinct: bool = False) -> list:
        """Split the successors by owner: pickled buckets for the others, this one's kept. Of the
        copies of a state only the first (smallest key) goes: all its owner would keep of them
        (`distinct`: the successors are distinct already, with these `keys`)."""
        partitions = self.spec.partitions
        keys = self.candidate_keys if keys is None else keys
        states: list | np.ndarray = afters
        fingerprints = None
        mode = self.spec.owner_mode
        if mode == "int" and self.model_key is None:
            try:
                states = np.array(afters, dtype=np.uint64)
            except (OverflowError, TypeError, ValueError):  # ints beyond 64 bits: hashed one at a time
                states = afters
        if mode != "digest":
            fingerprints = self._fingerprints(states)
            if not distinct:
                if isinstance(states, np.ndarray):
                    first = np.unique(states, return_index=True)[1]
                elif not self.exact:  # an owner keeps one state per fingerprint
                    first = np.unique(fingerprints, return_index=True)[1]
                else:
                    first = first_copies(states if self.model_key is None else list(map(self.model_key, states)))
                if len(first) < len(keys):
                    first.sort()
                    states = states[first] if isinstance(states, np.ndarray) else _pick(states, first)
                    fingerprints, keys, links = fingerprints[first], keys[first], links[first]
            if partitions == 1:
                owners = None
            elif self.owner_part is not None:
                owners = owners_by_part(states, self.owner_part, partitions)
            else:
                owners = owners_of(fingerprints, partitions)
        else:
            from .digests import partition_of

            owners = np.fromiter((partition_of(self._key(s), partitions) for s in afters), dtype=np.int64,
                                 count=len(afters)) if partitions > 1 else None
        buckets: list = []
        for owner in range(partitions):
            if owners is None:
                picked = None
                bucket = {"keys": keys, "links": links, "fingerprints": fingerprints, "states": states}
            else:
                picked = np.flatnonzero(owners == owner)
                bucket = {"keys": keys[picked], "links": links[picked],
                          "fingerprints": None if fingerprints is None else fingerprints[picked],
                          "states": states[picked] if isinstance(states, np.ndarray) else _pick(states, picked)}
            if owner == self.index:
                self.own_bucket = bucket
                buckets.append(None)
            else:
                raw = pickle.dumps(bucket, protocol=pickle.HIGHEST_PROTOCOL)
                self.sent_states += len(bucket["keys"])
                self.sent_bytes += len(raw)
                buckets.append(raw)
        return buckets

    # -- absorbing

    def absorb(self, incoming: list, pending: frozenset, depth: int) -> dict:
        """Keep the new states among the successors sent here (this partition's own bucket and
        the pickled ones), each with its smallest key, and check them; returns the summary."""
        parts = [self.own_bucket] + [pickle.loads(raw) for raw in incoming if raw is not None]
        self.own_bucket = None
        keys = np.concatenate([p["keys"] for p in parts])
        links = np.concatenate([p["links"] for p in parts])
        arrays = all(isinstance(p["states"], np.ndarray) for p in parts)
        if arrays:
            states = np.concatenate([p["states"] for p in parts])
        else:
            states = [s for p in parts for s in (p["states"].tolist() if isinstance(p["states"], np.ndarray) else p["states"])]
        order = np.argsort(keys, kind="stable")
        base = len(self.parents)
        if self.exact:
            ids, model_key, fresh = self.ids, self.model_key, []
            if arrays:  # int states: the copies of a state dropped in numpy, the first (smallest key) kept
                _, first = np.unique(states[order], return_index=True)
                order = order[np.sort(first)]
            listed = states.tolist() if arrays else states
            for i in order.tolist():
                state = listed[i]
                key = state if model_key is None else model_key(state)
                if key not in ids:
                    ids[key] = base + len(fresh)
                    fresh.append(i)
            chosen = np.array(fresh, dtype=np.int64)
            fingerprints = np.empty(0, dtype=np.uint64)
        else:
            if any(p["fingerprints"] is None for p in parts):
                all_fingerprints = self._fingerprints(states)
            else:
                all_fingerprints = np.concatenate([p["fingerprints"] for p in parts])
            in_order = all_fingerprints[order]
            unique, first = np.unique(in_order, return_index=True)
            absent = self.store.absent(unique)
            picked = np.sort(first[absent])
            chosen = order[picked]
            fingerprints = in_order[picked]
            self.store.add(unique[absent])
        new_keys = keys[chosen]
        self.parents.frombytes(links[chosen].astype(np.int64).tobytes())
        self.action_index.frombytes((new_keys & DEADLOCK_INDEX).astype(np.uint32).tobytes())
        new_states = states[chosen] if arrays else _pick(states, chosen)
        if self.shared:  # checked and expanded in this process's numbers
            new_states = self.model.local_states(new_states)
        kinds = self._visit(new_states.tolist() if arrays else new_states, new_keys, base, pending, depth)
        self._new_level(new_keys, kinds, fingerprints, new_states, base)
        return {"new": len(new_keys), "keys": new_keys, "frontier": int(np.count_nonzero(kinds == FRONTIER)),
                "boundary": int(np.count_nonzero(kinds == BOUNDARY)), "depth_cut": int(np.count_nonzero(kinds == DEPTH_CUT)),
                "event": min((e[:2] for e in self.visit_events), default=None),
                "events": [] if self.spec.stop_at_first else [(self.index,) + e for e in self.visit_events],
                "witnesses": dict(self.witnesses), "outcomes": {outcome for _, outcome in self.outcomes}}

    def _visit(self, states: list, keys: np.ndarray, base: int, pending: frozenset, depth: int) -> np.ndarray:
        """Check the new states in key order (up to the first violation, with stop_at_first);
        returns what became of each: FRONTIER, BOUNDARY or DEPTH_CUT."""
        kinds = np.zeros(len(states), dtype=np.uint8)
        all_hold_in, state_always, within, max_depth = self.all_hold_in, self.state_always, self.within, self.spec.max_depth
        waiting = [(i, p) for i, p in self.sometimes if i in pending]
        events, stop_at_first = self.visit_events, self.spec.stop_at_first
        cut = max_depth is not None and depth >= max_depth
        observe, outcomes = self.observe, self.outcomes
        for position, (state, key) in enumerate(zip(states, keys.tolist())):
            if observe is not None:
                outcomes.append((key, observe(state)))
            if all_hold_in is None or not all_hold_in(state):
                for i, prop in state_always:
                    if not prop.condition(state):
                        events.append((key, VISIT_EVENT, i, prop.reason(state), base + position))
            if waiting:
                for i, prop in [w for w in waiting if w[1].condition(state)]:
                    self.witnesses[i] = (key, base + position)
                    waiting.remove((i, prop))
            if within is not None and not within(state):
                kinds[position] = BOUNDARY
            elif cut:
                kinds[position] = DEPTH_CUT
            if events and stop_at_first:
                break
        return kinds

    # -- what the coordinator asks at the end

    def tally(self, key: int) -> dict:
        """The counts of the level up to `key` (inclusive) in the serial order: where the serial
        search stopped; and the events at `key` itself."""
        new = int(np.searchsorted(self.new_keys, key, side="right"))
        kinds = self.new_kinds[:new]
        rank = key >> ACTION_BITS
        # every event up to the key (with stop_at_first, each partition stopped at its first: only those at the key)
        events = [e for e in self.expand_events if e[0] <= key] + [e for e in self.visit_events if e[0] <= key]
        expanded = self.frontier_ranks[:len(self.pruned)]
        return {"new": new, "frontier": int(np.count_nonzero(kinds == FRONTIER)),
                "boundary": int(np.count_nonzero(kinds == BOUNDARY)), "depth_cut": int(np.count_nonzero(kinds == DEPTH_CUT)),
                "candidates": int(np.searchsorted(self.candidate_keys, key, side="right")),
                "symmetric": int(np.searchsorted(self.symmetric_keys, key, side="right")),
                "frontier_left": int(np.count_nonzero(self.frontier_ranks > rank)),
                "pruned": int(self.pruned[expanded <= rank].sum()),
                "outcomes": {outcome for found, outcome in self.outcomes if found <= key},
                "events": [(self.index,) + event for event in events],
                "witnesses": {i: found for i, found in self.witnesses.items() if found[0] <= key}}

    def links(self, numbers: list[int]) -> list[tuple]:
        """Per local number: ("initial", state) or ("step", the parent's link, action index)."""
        return [("initial", self.initial[n]) if self.parents[n] < 0 else ("step", self.parents[n], self.action_index[n])
                for n in numbers]

    def cpu_seconds(self) -> float:
        """The CPU seconds of this process since the partition was built (the search's, not the
        start-up's: for benchmarks/parallel.py)."""
        return time.process_time() - self.built_at

    def exchanged(self) -> tuple[int, int]:
        """(successors sent to other partitions, their pickled bytes) so far: for benchmarks/parallel.py."""
        return self.sent_states, self.sent_bytes

    def fingerprints(self, key: int | None = None) -> np.ndarray:
        """The fingerprints stored here (those of the states counted up to `key`, at a stop)."""
        stored = self.store.compact()
        if key is not None:
            beyond = self.new_fingerprints[self.new_keys > key]
            stored = stored[~np.isin(stored, beyond)]
        return stored


def first_copies(items: list) -> np.ndarray:
    """The position of the first copy of each distinct item (in no particular order)."""
    count = len(items)
    # of a reversed run, a dict keeps the last value given to a key: the first copy's position
    return np.fromiter(dict(zip(reversed(items), range(count - 1, -1, -1))).values(), dtype=np.int64)


def _pick(items: list, positions: np.ndarray) -> list:
    """items[i] for i in positions, without a Python loop."""
    if len(positions) == 0:
        return []
    if len(positions) == 1:
        return [items[int(positions[0])]]
    return list(itemgetter(*positions.tolist())(items))


# ----------------------------------------------------------------------------- the coordinator


def check_parallel_ready(model, reference: str) -> str:
    """The owner mode for `model`'s states, or ModelError saying why it cannot run in parallel."""
    if getattr(model, "portable_states", True) is False:
        raise ModelError(f"cannot run {reference} in parallel: its states are numbers handed out per process "
                         "(portable_states = False); use --workers 1")
    if ":" not in reference:
        raise ModelError(f"cannot run in parallel: workers import the model, so give it as package.module:ATTR, got {reference!r}")
    initial = list(model.initial_states())
    if not initial:
        return "hash"
    key_of = _key_function(model)
    sample = initial[0] if key_of is None else key_of(initial[0])
    try:
        pickle.dumps((initial[0], list(model.actions(initial[0]))[:1]), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as error:  # any pickling failure is the model's: say which
        raise ModelError(f"cannot run in parallel: its states or actions do not pickle ({type(error).__name__}: {error})") from None
    return owner_mode(sample)


class PartitionedSearch:
    """The coordinator of one partitioned BFS over a transport (`LocalProcesses`, or Dask's),
    which runs a `Partition` per partition and answers `call_all`, `call` and `level`."""

    def __init__(self, model, spec: SearchSpec, transport: Callable, max_states: int | None = None,
                 max_memory_mb: float | None = None, progress=None, quiet: bool = True, hooks: Hooks = NO_HOOKS):
        self.model, self.spec, self.open_transport = model, spec, transport
        self.transport = None
        self.max_states, self.max_memory_mb = max_states, max_memory_mb
        self.properties = list(model.properties())
        self.progress = progress if progress is not None else ProgressLines(quiet)
        self.result = CheckResult(witnesses={p.name: None for p in self.properties if p.expectation == SOMETIMES})
        self.pending = frozenset(i for i, p in enumerate(self.properties) if p.expectation == SOMETIMES)
        self.canonical = _canonical_of(model, spec, hooks)
        self.reduction, self.observe = hooks.reduction or getattr(model, "reduction", None), hooks.observe
        self.shared = getattr(model, "shares_numbering", False)
        self.started = time.perf_counter()
        self.distinct = self.transitions = self.generated_initial = self.symmetric = self.pruned = 0
        self.frontier = 0  # states of the current level to expand
        self.depth = 0
        self.depth_cut = False
        self.ranks: list[np.ndarray] = []
        self.stop_key: int | None = None  # where a stop inside a level cut it (serial order)

    def level_progress(self, expanded: int, generated: int) -> None:
        """A progress line while a level is expanded (the workers report every half second)."""
        self.progress.update(self.distinct, self.frontier - expanded, self.depth,
                             self.generated_initial + self.transitions + generated)

    # -- running

    @cyclic_gc_paused
    def run(self) -> CheckResult:
        """Start the partitions, search, end them. A stop from outside (Ctrl-C, SIGTERM) ends the
        workers at once and propagates with the result so far as its `partial`."""
        finished = False
        with handing_back(self.interrupted):
            try:
                self.transport = self.open_transport(self.spec)
                self.transport.on_progress = self.level_progress
                result = self.search()
                finished = True
                return result
            finally:
                if self.transport is not None:
                    self.transport.close(abort=not finished)

    def interrupted(self) -> CheckResult:
        """A stop from outside: what the completed levels counted, incomplete."""
        result = self.result
        result.complete, result.stopped = False, "interrupted"
        result.queue = self.frontier
        return self._close(collisions=False)

    def search(self) -> CheckResult:
        if self._start():
            return self._close()
        result, spec = self.result, self.spec
        while self.frontier:
            if self.max_states is not None and self.distinct >= self.max_states:  # the initial states alone reach it
                result.complete, result.stopped, result.queue = False, "max_states", self.frontier
                break
            settle = {"settle": self.model.settle} if self.shared else {}
            expanded, absorbed = self.transport.level(self.ranks, self.pending, self.depth + 1, **settle)
            if any(s["memory"] for s in expanded):
                self.stop_key = -1  # the fingerprints of the level half made are not counted
                result.complete, result.stopped, result.queue = False, "memory", self.frontier
                break
            stop = self._stop_key(expanded, absorbed)
            if stop is not None:
                self._stop_at(*stop)
                break
            self._count(expanded, absorbed)
            self.depth += 1
            self._record_events([event for s in expanded + absorbed for event in s["events"]])
            self._witnesses(absorbed, None)
            self.frontier = sum(s["frontier"] for s in absorbed)
            self.ranks = merged_ranks([s["keys"] for s in absorbed])
            self.progress.update(self.distinct, self.frontier, self.depth, self.generated_initial + self.transitions)
            if self.max_memory_mb is not None and self.transport.memory_mb() > self.max_memory_mb:
                result.complete, result.stopped, result.queue = False, "memory", self.frontier
                break
        if spec.stop_at_first and result.violations:
            result.complete, result.stopped = False, result.stopped or "violation"
        return self._close()

    def _start(self) -> bool:
        """Check the initial states here, in the serial order, and hand them to their owners;
        returns whether the search stopped at one."""
        model, result, canonical = self.model, self.result, self.canonical
        key_of = _key_function(model, self.spec.model_fingerprint)
        within, max_depth = getattr(model, "within_bounds", None), self.spec.max_depth
        seen: set = set()
        chosen: list[tuple] = []
        state_always = [p for p in self.properties if p.expectation == ALWAYS and p.over == "state"]
        stopped = False
        for state in model.initial_states():
            self.generated_initial += 1
            if canonical is not None:
                state = canonical(state)
            key = state if key_of is None else key_of(state)
            if key in seen:
                continue
            seen.add(key)
            rank = len(chosen)
            if self.observe is not None:
                result.outcomes.add(self.observe(state))
            for prop in state_always:
                if not prop.condition(state):
                    result.violations.append(Violation(prop, prop.reason(state), Trace([state], [])))
                    stopped = stopped or self.spec.stop_at_first
            for index in [i for i in self.pending if self.properties[i].condition(state)]:
                result.witnesses[self.properties[index].name] = Trace([state], [])
                self.pending = self.pending - {index}
            if within is not None and not within(state):
                kind = BOUNDARY
                result.boundary_states += 1
            elif max_depth is not None and max_depth <= 0:
                kind = DEPTH_CUT
                self._depth_cut()
            else:
                kind = FRONTIER
            chosen.append((rank, state, kind, key))
            if stopped:
                break
        self.distinct = len(chosen)
        self.frontier = sum(1 for entry in chosen if entry[2] == FRONTIER)
        if stopped:
            result.complete, result.stopped, result.queue = False, result.stopped or "violation", self.frontier
            return True
        owner_part = getattr(model, "owner_part", None)
        if owner_part is not None:
            owners = owners_by_part([entry[1] for entry in chosen], owner_part, self.spec.partitions).tolist()
        else:
            owners = self._owners_of([entry[3] for entry in chosen])
        per_partition: list[list] = [[] for _ in range(self.spec.partitions)]
        for entry, owner in zip(chosen, owners):
            per_partition[owner].append(entry)
        self.transport.call_all("seed", [([e[0] for e in part], [e[1] for e in part], [e[2] for e in part])
                                         for part in per_partition])
        self.ranks = [np.array([e[0] for e in part], dtype=np.int64) for part in per_partition]
        return False

    def _owners_of(self, keys: list) -> list[int]:
        partitions, mode = self.spec.partitions, self.spec.owner_mode
        if partitions == 1 or not keys:
            return [0] * len(keys)
        if mode == "digest":
            from .digests import partition_of

            return [partition_of(key, partitions) for key in keys]
        hasher = INT_MODULUS.__rmod__ if mode == "int" else hash
        return owners_of(spread([hasher(key) for key in keys]), partitions).tolist()

    def _count(self, steps: list[dict], states: list[dict]) -> None:
        """Add up a level expanded: what the partitions' expansions made (`steps`: successors,
        symmetric ones, pruned actions) and what became of the new states (`states`)."""
        result = self.result
        result.max_depth = self.depth
        self.transitions += sum(s["candidates"] for s in steps)
        self.symmetric += sum(s["symmetric"] for s in steps)
        self.pruned += sum(s["pruned"] for s in steps)
        self.distinct += sum(s["new"] for s in states)
        result.boundary_states += sum(s["boundary"] for s in states)
        for s in states:
            result.outcomes |= s["outcomes"]
        if any(s["depth_cut"] for s in states):
            self._depth_cut()

    def _depth_cut(self) -> None:
        self.depth_cut = True
        self.result.complete = False
        self.result.stopped = self.result.stopped or "max_depth"

    # -- stopping inside a level

    def _stop_key(self, expanded: list[dict], absorbed: list[dict]) -> tuple[int, bool] | None:
        """(key, whether it is a violation) of the serial search's stop in this level, or None."""
        events = [s["event"] for s in expanded + absorbed if s["event"] is not None] if self.spec.stop_at_first else []
        first = min(events)[0] if events else None
        cut = None
        new = sum(s["new"] for s in absorbed)
        if self.max_states is not None and self.distinct + new >= self.max_states:
            # the serial search checks the bound before each expansion: it stops before the first
            # parent after the one whose successor is the (max_states - distinct)-th new state
            keys = np.sort(np.concatenate([s["keys"] for s in absorbed]))
            parent = int(keys[self.max_states - self.distinct - 1]) >> ACTION_BITS
            cut = parent << ACTION_BITS | DEADLOCK_INDEX
        if first is not None and (cut is None or first <= cut):
            return first, True
        return (cut, False) if cut is not None else None

    def _stop_at(self, key: int, violation: bool) -> None:
        result = self.result
        tallies = self.transport.call_all("tally", [(key,)] * self.spec.partitions)
        self._count(tallies, tallies)
        result.queue = sum(t["frontier_left"] + t["frontier"] for t in tallies)
        self.frontier = 0
        self.stop_key = key
        self._record_events([event for t in tallies for event in t["events"]])
        if not violation:
            result.complete, result.stopped = False, "max_states"
        self._witnesses(tallies, key)

    def _record_events(self, events: list[tuple]) -> None:
        """The violations of a level (`events` from every partition), in the serial order: by key,
        the step's before the state's, each by property."""
        events = sorted(events, key=lambda e: (e[1], e[2], -1 if e[3] is None else e[3]))
        # a step whose action and state the worker could not send (shared numbering) is re-executed from its key
        last_steps = [key & DEADLOCK_INDEX if kind == TRANSITION_EVENT and index is not None and step[1] is None else None
                      for _, key, kind, index, _, _, *step in events]
        traces = self.traces_to([owner << LOCAL_BITS | number for owner, _, _, _, _, number, *_ in events], last_steps)
        for (_, _, kind, index, reason, _, *step), trace in zip(events, traces):
            if kind == TRANSITION_EVENT and index is not None and step[1] is not None:
                trace.states.append(step[1])
                trace.actions.append(step[0])
            self.result.violations.append(Violation(DEADLOCK if index is None else self.properties[index], reason, trace))

    def _witnesses(self, summaries: list[dict], key: int | None) -> None:
        """Record the first witness of each pending `sometimes` property found in the level."""
        firsts: dict[int, tuple] = {}  # property index -> (key, link)
        for owner, summary in enumerate(summaries):
            for index, (found_key, number) in summary["witnesses"].items():
                if index in self.pending and (index not in firsts or found_key < firsts[index][0]):
                    firsts[index] = (found_key, owner << LOCAL_BITS | number)
        for index, trace in zip(firsts, self.traces_to([link for _, link in firsts.values()])):
            self.result.witnesses[self.properties[index].name] = trace
        self.pending = self.pending - set(firsts)

    # -- traces

    def traces_to(self, links: list[int], last_steps: list[int | None] | None = None) -> list[Trace]:
        """Parent links back to an initial state (one round of questions per step back, each
        partition answering for its states), then the actions re-executed, as TLC does;
        `last_steps[i]`: the index of one more action to take at the end of trace i."""
        paths: list[list[int]] = [[] if last is None else [last] for last in (last_steps or [None] * len(links))]
        roots: list = [None] * len(links)
        current = dict(enumerate(links))
        mask = (1 << LOCAL_BITS) - 1
        while current:
            asked: list[list[int]] = [[] for _ in range(self.spec.partitions)]
            for i, link in current.items():
                asked[link >> LOCAL_BITS].append(i)
            answers = self.transport.call_all("links", [([current[i] & mask for i in part],) for part in asked])
            for part, answered in zip(asked, answers):
                for i, answer in zip(part, answered):
                    if answer[0] == "initial":
                        roots[i] = answer[1]
                        del current[i]
                    else:
                        paths[i].append(answer[2])
                        current[i] = answer[1]
        return [self._replay(root, list(reversed(path))) for root, path in zip(roots, paths)]

    def _replay(self, root, indices: list[int]) -> Trace:
        if self.shared:
            return self.model.replay(root, indices)
        state, states, actions = root, [root], []
        model, canonical, reduction = self.model, self.canonical, self.reduction
        for index in indices:
            enabled = list(model.actions(state))
            action = (enabled if reduction is None else reduction(state, enabled))[index]
            state = model.next_state(state, action)
            if canonical is not None:  # the search stored representatives; so does the trace
                state = canonical(state)
            states.append(state)
            actions.append(action)
        return Trace(states, actions)

    # -- the result

    def _close(self, collisions: bool = True) -> CheckResult:
        result = self.result
        self.progress.close()
        result.transitions = self.transitions
        result.generated = self.generated_initial + self.transitions
        result.distinct_states = self.distinct
        if self.reduction is not None:
            result.pruned["actions"] = self.pruned
        if self.canonical is not None:
            result.pruned["symmetric"] = self.symmetric
        if self.spec.fingerprint == "64":
            store = None
            if collisions:
                parts = self.transport.call_all("fingerprints", [(self.stop_key,)] * self.spec.partitions)
                store = FingerprintSet()
                merged = np.concatenate(parts) if parts else np.empty(0, dtype=np.uint64)
                merged.sort()
                store.add(merged)
            report = collision_report(result.distinct_states, result.generated, store)
            if store is None:
                report = {"fingerprint": "64", "collision_probability": None}
            result.fingerprint, result.collision_probability = report["fingerprint"], report["collision_probability"]
        result.seconds = time.perf_counter() - self.started
        return result


def merged_ranks(keys: list[np.ndarray]) -> list[np.ndarray]:
    """Per partition, the rank of each of its (sorted, globally distinct) keys among all of them."""
    ranks = []
    for q, own in enumerate(keys):
        rank = np.arange(len(own), dtype=np.int64)
        for p, other in enumerate(keys):
            if p != q and len(other):
                rank += np.searchsorted(other, own)
        ranks.append(rank)
    return ranks


# ----------------------------------------------------------------------------- local worker processes


def serve(descriptor: int) -> None:
    """A worker process (`python -c` from `LocalProcesses`): on the socket `descriptor`, receive
    the search's spec, this partition's index and the coordinator's sys.path, build the partition
    (importing the model), then answer requests until told to close."""
    import sys
    from multiprocessing.connection import Connection

    from infrastructure.stopping import ignore_stop_signals_in_worker

    ignore_stop_signals_in_worker()
    connection = Connection(descriptor)
    try:
        spec, index, path = connection.recv()
        sys.path[:] = path  # modules the coordinator can import, this worker can
    except BaseException as error:  # noqa: BLE001 - reported to the coordinator, which raises it
        connection.send(("error", _failure(error)))
        return
    _answer(connection, spec, index)


def serve_forked(descriptor: int, spec: SearchSpec, index: int, inherited: list[int]) -> None:
    """A worker process forked by `LocalProcesses`: it has the coordinator's modules already (no
    interpreter to start, nothing to import); it closes the coordinator's ends of the other
    workers' sockets (so that each worker sees the coordinator leave), then serves as `serve`."""
    import os
    from multiprocessing.connection import Connection

    from infrastructure.stopping import ignore_stop_signals_in_worker

    ignore_stop_signals_in_worker()
    for descriptor_to_close in inherited:
        os.close(descriptor_to_close)
    _answer(Connection(descriptor), spec, index)


def _answer(connection, spec: SearchSpec, index: int) -> None:
    """Build partition `index` (the model from the spec's reference), say so, then answer the
    coordinator's requests until told to close; progress inside a level every half second."""
    last = [time.monotonic()]

    def report(expanded: int, generated: int) -> None:
        now = time.monotonic()
        if now - last[0] >= 0.5:
            last[0] = now
            connection.send(("progress", expanded, generated))

    # as in the one-process engine: the search allocates only acyclic values, which the cyclic
    # collector would rescan again and again, freeing none (this process lives for the search)
    gc.disable()
    try:
        partition = Partition(spec, index, report=report)
        connection.send(("ok", None))
    except BaseException as error:  # noqa: BLE001 - reported to the coordinator, which raises it
        connection.send(("error", _failure(error)))
        return
    while True:
        try:
            method, args = connection.recv()
        except EOFError:
            return
        if method == "close":
            return
        try:
            answer = ("ok", getattr(partition, method)(*args))
        except BaseException as error:  # noqa: BLE001
            answer = ("error", _failure(error))
        try:
            connection.send(answer)
        except OSError:  # the coordinator is gone (it stopped): nothing to tell
            return


def build_model(spec: SearchSpec):
    """The model a partition searches: the spec's reference loaded, or called with its arguments."""
    if spec.arguments is None:
        return load_model(spec.reference)
    import importlib

    module, _, attribute = spec.reference.rpartition(":")
    return getattr(importlib.import_module(module), attribute)(*spec.arguments)


def _failure(error: BaseException) -> tuple[str, str]:
    kind = "model" if isinstance(error, ModelError) else "crash"
    return kind, str(error) if kind == "model" else "".join(traceback.format_exception(error))


class Transport:
    """What a transport of the partitioned search answers, `level` built on `call_all`: every
    partition expands, the buckets go to their owners, every owner absorbs."""

    on_progress: Callable | None = None

    def call_all(self, method: str, arguments: list[tuple]) -> list:
        raise NotImplementedError

    def level(self, ranks: list[np.ndarray], pending: frozenset, depth: int, settle: Callable | None = None
              ) -> tuple[list[dict], list[dict]]:
        """`settle(reports)`: for a model that shares its numbering, the coordinator's answers to
        the parts each partition numbered while expanding, which it adopts before bucketing."""
        expanded = self.call_all("expand", [(r,) for r in ranks])
        count = len(expanded)
        if settle is None:
            buckets = [e[1] for e in expanded]
        else:
            answers = settle([e[0].pop("created") for e in expanded])
            buckets = self.call_all("bucket", [(answer,) for answer in answers])
        absorbed = self.call_all("absorb", [([buckets[p][q] for p in range(count) if p != q], pending, depth)
                                            for q in range(count)])
        return [e[0] for e in expanded], absorbed


def forking_is_safe() -> bool:
    """Whether a worker may be forked from this process: the platform forks, and no other thread
    runs here (a fork copies only the calling thread: a lock another thread held would stay held
    in the child)."""
    import multiprocessing
    import threading

    return "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1


def _spawned_worker(descriptor: int):
    """A fresh interpreter serving the socket `descriptor` (`serve`), importing from where this
    model_check does, installed or not."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[1])
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])))
    code = f"from model_check.parallel import serve; serve({descriptor})"
    return subprocess.Popen([sys.executable, "-c", code], pass_fds=[descriptor], env=environment)


def _forked_worker_class():
    import multiprocessing
    import subprocess

    if "fork" not in multiprocessing.get_all_start_methods():
        return None

    class ForkedWorker(multiprocessing.get_context("fork").Process):
        """A forked worker answering as a `subprocess.Popen` does (`wait`, `poll`), which is what
        `LocalProcesses` asks of its workers however they were started."""

        def wait(self, timeout: float | None = None) -> int:
            self.join(timeout)
            if self.exitcode is None:
                raise subprocess.TimeoutExpired(f"worker {self.pid}", timeout)
            return self.exitcode

        def poll(self) -> int | None:
            return self.exitcode

    return ForkedWorker


ForkedWorker = _forked_worker_class()


class LocalProcesses(Transport):
    """The transport of one machine: a worker process per partition, a socket to each; buckets
    travel through the coordinator as the bytes the partitions pickled. A worker is forked from
    this process where that is safe (`forking_is_safe`: it has the modules imported already, so it
    starts in milliseconds, not the ~0.4 s of an interpreter importing numpy and the model), else
    a fresh interpreter, which imports the model itself; either way nothing of the caller's
    `__main__` is re-run and each worker builds its own model from the spec. `start`: "fork",
    "spawn" or None (fork where safe)."""

    start: str | None = None

    def __init__(self, spec: SearchSpec, start: str | None = None):
        import socket
        import sys
        from multiprocessing.connection import Connection

        from infrastructure.stopping import signals_blocked

        start = start or self.start or ("fork" if forking_is_safe() else "spawn")
        if start not in ("fork", "spawn"):
            raise ValueError(f"start must be 'fork' or 'spawn', got {start!r}")
        self.started_by = start
        self.connections: list = []
        self.processes: list = []
        self.reported: dict[int, tuple[int, int]] = {}
        try:
            with signals_blocked():  # a Ctrl-C now must not reach a worker before it ignores SIGINT
                for index in range(spec.partitions):
                    mine, theirs = socket.socketpair()
                    self.connections.append(Connection(mine.detach()))
                    if start == "fork":
                        process = ForkedWorker(target=serve_forked, daemon=True,
                                               args=(theirs.fileno(), spec, index, [c.fileno() for c in self.connections]))
                        process.start()
                    else:
                        process = _spawned_worker(theirs.fileno())
                    self.processes.append(process)
                    theirs.close()
            if start == "spawn":
                for index, connection in enumerate(self.connections):
                    connection.send((spec, index, list(sys.path)))
            self._gather(range(spec.partitions))  # each says it has built its partition
        except BaseException:
            self.close(abort=True)
            raise

    def _gather(self, indices) -> dict[int, object]:
        from multiprocessing.connection import wait

        waiting = {self.connections[i]: i for i in indices}
        answers: dict[int, object] = {}
        while waiting:
            for connection in wait(list(waiting)):
                index = waiting[connection]
                try:
                    message = connection.recv()
                except EOFError:
                    raise ParallelError(f"partition {index}'s worker died (exit code {self.processes[index].wait()})") from None
                if message[0] == "progress":
                    self.reported[index] = message[1:]
                    if self.on_progress is not None:
                        self.on_progress(sum(r[0] for r in self.reported.values()), sum(r[1] for r in self.reported.values()))
                    continue
                del waiting[connection]
                if message[0] == "error":
                    kind, text = message[1]
                    raise (ModelError if kind == "model" else ParallelError)(text)
                answers[index] = message[1]
        return answers

    def call_all(self, method: str, arguments: list[tuple]) -> list:
        for connection, args in zip(self.connections, arguments):
            connection.send((method, args))
        answers = self._gather(range(len(self.connections)))
        return [answers[i] for i in range(len(self.connections))]

    def call(self, index: int, method: str, *args):
        self.connections[index].send((method, args))
        return self._gather([index])[index]

    def level(self, ranks: list[np.ndarray], pending: frozenset, depth: int, settle: Callable | None = None
              ) -> tuple[list[dict], list[dict]]:
        self.reported = {}  # the workers' progress within this level
        return super().level(ranks, pending, depth, settle)

    def memory_mb(self) -> float:
        """The resident memory of the coordinator and its workers together."""
        import psutil

        total = resident_memory_mb()
        for process in self.processes:
            try:
                total += psutil.Process(process.pid).memory_info().rss / 2**20
            except (psutil.Error, ValueError):  # gone
                pass
        return total

    def close(self, abort: bool = False) -> None:
        """Tell the workers to leave and wait for them; on a stop or failure, end them at once."""
        import contextlib
        import subprocess

        from infrastructure.stopping import END_GRACE_SECONDS, end_processes, requested

        if abort or requested() is not None:
            end_processes(self.processes, grace=0.2)
        else:
            for connection in self.connections:
                try:
                    connection.send(("close", ()))
                except (OSError, ValueError):  # a worker already gone
                    pass
            for process in self.processes:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    process.wait(timeout=END_GRACE_SECONDS)
            end_processes([p for p in self.processes if p.poll() is None])
        for connection in self.connections:
            connection.close()


class InProcess(Transport):
    """The partitions in this process, buckets still pickled: the partitioned search without
    worker processes (for debugging a model, and for tests of the search itself)."""

    def __init__(self, spec: SearchSpec, model=None):
        if getattr(model, "shares_numbering", False):  # each partition numbers in tables of its own
            model = None
        self.partitions = [Partition(spec, index, model) for index in range(spec.partitions)]

    def call_all(self, method: str, arguments: list[tuple]) -> list:
        return [getattr(partition, method)(*args) for partition, args in zip(self.partitions, arguments)]

    def call(self, index: int, method: str, *args):
        return getattr(self.partitions[index], method)(*args)

    def memory_mb(self) -> float:
        return resident_memory_mb()

    def close(self, abort: bool = False) -> None:
        self.partitions = []


def default_workers() -> int:
    """All the cores this process may run on."""
    from infrastructure.executors import default_jobs

    return default_jobs()


def parallel_check(reference: str, workers: int | None = None, *, model=None, max_depth: int | None = None,
                   max_states: int | None = None, max_memory_mb: float | None = None, deadlock: bool = False,
                   fingerprint: str = "exact", canonical: bool = False, stop_at_first: bool = True, progress=None,
                   quiet: bool = True, transport: Callable | None = None, arguments: tuple | None = None) -> CheckResult:
    """`engine.check(model, "bfs", ...)` over `workers` partitions (default: all cores), with the
    same result: counts, verdicts, violations and their traces, witnesses, `complete`; `seconds`
    is the wall time. `reference` names the model (`package.module:ATTR`), which every worker
    imports; `model` is the coordinator's copy (default: loaded from the reference). `canonical`
    uses the model's `canonical(state)`. `transport(spec)` makes the partitions' transport
    (default `LocalProcesses`; `InProcess`, or `distributed.DaskPartitions.factory(client)`).
    `arguments`: `reference` names a function every worker calls with them to build its model
    (then `model`, the coordinator's, is required).
    Raises ModelError when the model cannot run in parallel (see the module docstring)."""
    from .engine import FINGERPRINT_MODES

    if fingerprint not in FINGERPRINT_MODES:
        raise ValueError(f"fingerprint must be 'exact' or '64', got {fingerprint!r}")
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    model = load_model(reference) if model is None else model
    spec = SearchSpec(reference, workers, fingerprint, max_depth, deadlock, canonical and getattr(model, "canonical", None) is not None,
                      stop_at_first, check_parallel_ready(model, reference),
                      None if max_memory_mb is None else max_memory_mb / workers, arguments=arguments)
    return PartitionedSearch(model, spec, transport or LocalProcesses, max_states, max_memory_mb, progress, quiet).run()
