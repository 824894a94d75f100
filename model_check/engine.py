"""A generic explicit-state model checker: BFS/DFS over a small `Model` interface, with traces.

A model is anything with `initial_states()`, `actions(state)`, `next_state(state, action)` and
`properties()`; optionally `within_bounds(state)` (states outside are reached and checked but not
expanded), `fingerprint(state)` (what the visited set stores), and two shortcuts a fast model may
offer: `all_hold_in(state)` and `all_hold_on_step(before, after, change)`, True only when every
`always` state (transition) property holds there; on False the engine evaluates each property
itself. A model offering `all_hold_on_step` offers `successor(state, action)` too, returning
(next_state(state, action), change): `change` says what the step changed, in the model's terms.

The search is a `Search` object (visit, expand, run, report) with BFS or DFS as its `Strategy`;
`check` is its one-call form.

Fingerprints. `fingerprint="exact"` (the default) keeps the states themselves in the visited set
(Python compares with `__eq__` on every hash collision, so two distinct states are never merged).
A model may instead return a 128-bit digest (e.g. `blake2b(encoding, digest_size=16)`) from
`fingerprint`; the engine treats whatever it returns as exact. `fingerprint="64"` keeps 64-bit
fingerprints instead (model_check/fingerprints.py: BFS in a compact numpy store with parent links
as array indices, below; DFS in a dict), and reports TLC's collision
probability estimates in `CheckResult.collision_probability`.

Deadlock. With `deadlock=True` an expanded state with no successor is a violation of DEADLOCK,
unless the model's optional `is_terminal(state)` says the run may end there. A search that stops
at its first violation is not complete (`stopped="violation"`).
"""

from __future__ import annotations

import os
import resource
import sys
import time
from array import array
from bisect import bisect_right
from collections import deque
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from infrastructure.gc_pause import cyclic_gc_paused
from infrastructure.stopping import handing_back

from .fingerprints import FingerprintSet, collision_report, hash_function, spread, state_fingerprinter, store_of

ALWAYS, SOMETIMES, EVENTUALLY = "always", "sometimes", "eventually"


@dataclass(frozen=True)
class Property:
    """A named predicate with an expectation.

    over="state": condition(state) -> bool; over="transition": condition(before, after) -> bool.
    `explain` (same arguments) returns the sentence reported when an `always` property fails.
    """

    name: str
    expectation: str
    condition: Callable[..., bool]
    over: str = "state"
    explain: Callable[..., str] | None = None

    @staticmethod
    def always(name: str, condition: Callable[[Any], bool], explain=None) -> Property:
        return Property(name, ALWAYS, condition, "state", explain)

    @staticmethod
    def always_transition(name: str, condition: Callable[[Any, Any], bool], explain=None) -> Property:
        return Property(name, ALWAYS, condition, "transition", explain)

    @staticmethod
    def sometimes(name: str, condition: Callable[[Any], bool]) -> Property:
        return Property(name, SOMETIMES, condition)

    @staticmethod
    def eventually(name: str, condition: Callable[[Any], bool]) -> Property:
        return Property(name, EVENTUALLY, condition)

    def reason(self, *states: Any) -> str:
        if self.explain is not None:
            return self.explain(*states)
        return f"{self.name} does not hold"


def _no_deadlock(state) -> bool:
    return True


DEADLOCK = Property("Deadlock", ALWAYS, _no_deadlock,
                    explain=lambda state: "no action is enabled, and the model does not mark this state terminal (is_terminal)")
FINGERPRINT_MODES = ("exact", "64")


def split_properties(properties: Sequence[Property]) -> tuple[list, list, list]:
    """(always state properties, always transition properties, sometimes properties)."""
    return ([p for p in properties if p.expectation == ALWAYS and p.over == "state"],
            [p for p in properties if p.expectation == ALWAYS and p.over == "transition"],
            [p for p in properties if p.expectation == SOMETIMES])


def record_witnesses(search, state: Hashable, state_id: int) -> None:
    """Record `state` (number `state_id`) as the witness of each of a search's pending `sometimes`
    properties true there."""
    if not any(p.condition(state) for p in search.pending_witness):  # the common case: no list built
        return
    for prop in [p for p in search.pending_witness if p.condition(state)]:
        search.result.witnesses[prop.name] = search.trace_to(state_id)
        search.pending_witness.remove(prop)


def close_counts(search) -> CheckResult:
    """A finished search's result with its counts filled in (any search keeping `result`,
    `progress`, `transitions`, `generated_initial`, `parents`, `started` and the pruning tallies)."""
    result = search.result
    search.progress.close()
    result.transitions = search.transitions
    result.generated = search.generated_initial + search.transitions
    result.distinct_states = len(search.parents)
    result.seconds = time.perf_counter() - search.started
    if search.reduction is not None:
        result.pruned["actions"] = search.pruned_actions
    if search.canonical is not None:
        result.pruned["symmetric"] = search.pruned_symmetric
    return result


class Model(Protocol):
    def initial_states(self) -> Iterable[Hashable]: ...

    def actions(self, state: Hashable) -> Iterable[Hashable]: ...

    def next_state(self, state: Hashable, action: Hashable) -> Hashable | None: ...

    def properties(self) -> Sequence[Property]: ...


@dataclass
class Trace:
    """states[0] is initial; actions[i] leads from states[i] to states[i + 1]. For a lasso,
    actions[lasso_start:] lead from states[lasso_start] back to that same state."""

    states: list
    actions: list
    lasso_start: int | None = None

    def __len__(self) -> int:
        return len(self.actions)


@dataclass
class Violation:
    property: Property
    reason: str
    trace: Trace


@dataclass
class CheckResult:
    """What a search found. `complete` is False when a depth or state bound cut the search short
    (states outside `within_bounds` do not count: they are the model's own boundary)."""

    violations: list[Violation] = field(default_factory=list)
    witnesses: dict[str, Trace | None] = field(default_factory=dict)
    distinct_states: int = 0
    transitions: int = 0
    boundary_states: int = 0
    max_depth: int = 0
    seconds: float = 0.0
    complete: bool = True
    pruned: dict[str, int] = field(default_factory=dict)
    stopped: str | None = None  # why an incomplete search stopped: "max_states", "max_depth", "memory", "violation" or "interrupted"
    generated: int = 0  # states computed, duplicates included (TLC's "states generated"): initial states + transitions
    queue: int = 0  # states left to expand when the search stopped
    fingerprint: str = "exact"
    collision_probability: dict | None = None  # fingerprint mode: TLC's estimates (model_check/fingerprints.py)
    graph: Any = None  # networkx.DiGraph over state ids, when recorded (liveness)
    outcomes: set = field(default_factory=set)  # observe(state) over visited states, when asked

    @property
    def ok(self) -> bool:
        return not self.violations

    @property
    def states_per_second(self) -> float:
        return self.distinct_states / self.seconds if self.seconds > 0 else float("inf")


def resident_memory_mb() -> float:
    """This process's resident memory now (/proc/self/statm), or its peak where /proc is absent
    (ru_maxrss, KiB on Linux): what a memory limit compares, so earlier searches in the same
    process do not count against a later one."""
    try:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def default_memory_limit_mb(share: float = 0.8) -> float | None:
    """`share` of the machine's physical memory, or None where the OS does not say."""
    try:
        return share * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**20
    except (ValueError, OSError, AttributeError):
        return None


class Progress:
    """A one-line progress report on stderr, shown only once a run has lasted `delay` seconds."""

    def __init__(self, quiet: bool, delay: float = 1.0, stream=None):
        self.quiet, self.delay = quiet, delay
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.perf_counter()
        self.last = self.start
        self.shown = False

    def update(self, states: int, queue: int, depth: int, generated: int | None = None) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        if now - self.start < self.delay or now - self.last < 0.25:
            return
        self.last = now
        rate = states / (now - self.start)
        self.stream.write(f"\r  states {states:>11,}  {rate:>9,.0f}/s  queue {queue:>9,}  depth {depth:>4}")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


class ProgressLines:
    """TLC-style progress: every `interval` seconds a line on stderr with a timestamp, states
    generated, distinct states, states left on the queue, depth and distinct states per second."""

    def __init__(self, quiet: bool, interval: float = 3.0, stream=None, clock=time.perf_counter):
        self.quiet, self.interval, self.clock = quiet, interval, clock
        self.stream = stream if stream is not None else sys.stderr
        self.start = self.last = clock()
        self.lines = 0

    def update(self, states: int, queue: int, depth: int, generated: int | None = None) -> None:
        if self.quiet:
            return
        now = self.clock()
        if now - self.last < self.interval:
            return
        self.last = now
        self.stream.write(progress_line(generated, states, queue, depth, states / max(now - self.start, 1e-9)) + "\n")
        self.stream.flush()
        self.lines += 1

    def close(self) -> None:
        pass


def progress_line(generated: int | None, distinct: int, queue: int, depth: int, rate: float, lead: str = "") -> str:
    """One progress or summary line (`lead` after the timestamp): what TLC's progress reports say, on one line."""
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    told = "" if generated is None else f"{generated:,} generated, "
    return f"{stamp}  {lead}{told}{distinct:,} distinct, {queue:,} left on queue, depth {depth}, {rate:,.0f} distinct states/s"


def _reconstruct(model: Model, parents: tuple[list, list], states_by_id, state_id: int, canonical=None) -> Trace:
    """Follow parent pointers back to an initial state, then replay the actions forward (states
    are recomputed rather than stored, so the search keeps one pointer and one action per state).
    parents = (parent id per state, -1 for an initial state; the action that led to it)."""
    parent_of, action_of = parents
    actions = []
    root = state_id
    while parent_of[root] >= 0:
        actions.append(action_of[root])
        root = parent_of[root]
    actions.reverse()
    state = states_by_id[root]
    states = [state]
    for action in actions:
        state = model.next_state(state, action)
        if canonical is not None:  # the search stored representatives; so does the trace
            state = canonical(state)
        states.append(state)
    return Trace(states, actions)


@dataclass(frozen=True)
class Strategy:
    """The order a search expands states in. `take` picks a frontier end: "first" (BFS, a
    shortest counterexample) or "last" (DFS, less queue memory). `revisits`: a state reached again
    at a smaller depth is re-expanded (DFS; so a depth bound stays exact); without it a state is
    expanded once, the first time it is taken."""

    name: str
    take: str
    revisits: bool

    def frontier(self) -> deque:
        return deque()


BFS = Strategy("bfs", take="first", revisits=False)
DFS = Strategy("dfs", take="last", revisits=True)
STRATEGIES = {strategy.name: strategy for strategy in (BFS, DFS)}


class Search:
    """One exploration of a model: `visit` records a state reached for the first time and checks
    it, `expand` takes a state's transitions (checking each), `run` drives them in the strategy's
    order within the bounds, and `report` completes the result.

    States are numbered in discovery order; per number the search keeps a parent pointer, the
    action from the parent, the depth and two flags. `visited` maps what the visited set stores
    (the state, or the model's fingerprint) to the number, and `frontier` holds (number, state)
    pairs to expand; both are parameters so that a partitioned search can bring its own.
    """

    def __init__(self, model: Model, strategy: Strategy = BFS, max_depth: int | None = None, max_states: int | None = None,
                 stop_at_first: bool = True, record_graph: bool = False, quiet: bool = True,
                 reduction: Callable[[Hashable, list], list] | None = None,
                 canonical: Callable[[Hashable], Hashable] | None = None,
                 observe: Callable[[Hashable], Hashable] | None = None, max_memory_mb: float | None = None,
                 visited: dict | None = None, frontier: deque | None = None, deadlock: bool = False,
                 fingerprint: str = "exact", progress=None):
        self.started = time.perf_counter()
        self.model, self.strategy = model, strategy
        self.max_depth, self.max_states, self.stop_at_first = max_depth, max_states, stop_at_first
        self.reduction, self.canonical, self.observe, self.max_memory_mb = reduction, canonical, observe, max_memory_mb
        properties = list(model.properties())
        self.state_always, self.transition_always, self.pending_witness = split_properties(properties)
        self.eventual = [p for p in properties if p.expectation == EVENTUALLY] if record_graph else []
        self.holds: list[frozenset] = []  # id -> names of the eventually properties true there (graph only)
        self.record_graph = record_graph
        self.within = getattr(model, "within_bounds", None)
        self.fingerprint = getattr(model, "fingerprint", None)
        self.fingerprint_mode = fingerprint
        self.deadlock, self.is_terminal = deadlock, getattr(model, "is_terminal", None)
        self.generated_initial = 0
        self.all_hold_in = getattr(model, "all_hold_in", None) if self.state_always else None
        # all_hold_on_step(before, after, change) is told what the step changed, by the model's successor().
        self.all_hold_on_step = getattr(model, "all_hold_on_step", None) if self.transition_always else None
        self.result = CheckResult(witnesses={p.name: None for p in self.pending_witness})
        self.progress = progress if progress is not None else Progress(quiet)
        self.ids: dict[Hashable, int] = {} if visited is None else visited
        self.parents: list[int] = []  # id -> parent id, -1 for an initial state
        self.actions_to: list = []  # id -> the action from its parent
        self.depths: list[int] = []
        self.states_by_id: dict = {}  # id -> state, for the initial states (traces replay from them)
        self.edges: list[tuple[int, int, Hashable]] | None = [] if record_graph else None
        # Kept for the state graph and DFS re-expansion only (BFS takes each state once, never twice):
        self.keeps_flags = record_graph or strategy.revisits
        self.expanded = bytearray()  # id -> 1 once expanded
        self.expandable = bytearray()  # id -> 1 when within the model's bounds (boundary states are never expanded)
        self.frontier: deque = strategy.frontier() if frontier is None else frontier
        self.pruned_actions = self.pruned_symmetric = self.transitions = 0
        # What visit and expand read on every call, as one tuple each (cheaper than an attribute each).
        self._visiting = (self.parents, self.ids, self.fingerprint, self.actions_to, self.depths, self.states_by_id,
                          self.expanded, observe, record_graph, self.all_hold_in, self.state_always, self.within,
                          self.expandable, max_depth, self.frontier, self.keeps_flags)
        successor = model.successor if self.all_hold_on_step is not None else None
        self._expanding = (model.actions, reduction, self.ids, canonical, self.fingerprint, self.all_hold_on_step,
                           self.transition_always, self.depths, successor, model.next_state, self.edges, strategy.revisits)
        # The common case, states stored as they are and nothing but state properties: a loop with nothing else in it.
        plain = (reduction is None and canonical is None and self.fingerprint is None and fingerprint == "exact"
                 and not record_graph and not strategy.revisits and not self.transition_always and observe is None)
        if plain:
            self.expand = self._expand_plain

    def key_of(self, state: Hashable) -> Hashable:
        return state if self.fingerprint is None else self.fingerprint(state)

    def trace_to(self, state_id: int) -> Trace:
        return _reconstruct(self.model, (self.parents, self.actions_to), self.states_by_id, state_id, self.canonical)

    def violated(self, prop: Property, reason: str, trace: Trace) -> bool:
        """Record a violation; returns whether the search must stop."""
        self.result.violations.append(Violation(prop, reason, trace))
        return self.stop_at_first

    def visit(self, state: Hashable, parent: int | None, action, depth: int) -> tuple[int, bool]:
        """Record a new state and check it; returns (its id, whether the search must stop)."""
        (parents, ids, fingerprint, actions_to, depths, states_by_id, expanded, observe, record_graph, all_hold_in,
         state_always, within, expandable, max_depth, frontier, keeps_flags) = self._visiting
        result = self.result
        state_id = len(parents)
        ids[state if fingerprint is None else fingerprint(state)] = state_id
        parents.append(-1 if parent is None else parent)
        actions_to.append(action)
        depths.append(depth)
        if parent is None:
            states_by_id[state_id] = state
        if observe is not None:
            result.outcomes.add(observe(state))
        if record_graph:
            self.holds.append(frozenset(p.name for p in self.eventual if p.condition(state)))
        stop = False
        if all_hold_in is None or not all_hold_in(state):
            for prop in state_always:
                if not prop.condition(state):
                    stop = self.violated(prop, prop.reason(state), self.trace_to(state_id)) or stop
        if self.pending_witness:
            record_witnesses(self, state, state_id)
        inside = within is None or within(state)
        if keeps_flags:
            expanded.append(0)
            expandable.append(1 if inside else 0)
        if not inside:
            result.boundary_states += 1
        elif max_depth is not None and depth >= max_depth:
            result.complete = False
            result.stopped = result.stopped or "max_depth"
        else:
            frontier.append((state_id, state))
        return state_id, stop

    def start(self) -> bool:
        """Visit the initial states; returns whether the search must stop."""
        canonical, ids = self.canonical, self.ids
        for state in self.model.initial_states():
            self.generated_initial += 1
            if canonical is not None:
                state = canonical(state)
            if self.fingerprint_mode == "64" and self.generated_initial == 1:
                self.fingerprint = state_fingerprinter(self.fingerprint, state)
                self._visiting = self._visiting[:2] + (self.fingerprint,) + self._visiting[3:]
                self._expanding = self._expanding[:4] + (self.fingerprint,) + self._expanding[5:]
            if self.key_of(state) in ids:
                continue
            if self.visit(state, None, None, 0)[1]:
                return True
        return False

    def expand(self, state_id: int, state: Hashable) -> bool:
        """Take every transition of a state, checking each and visiting new successors; returns
        whether the search must stop."""
        (actions_of, reduction, ids, canonical, fingerprint, all_hold_on_step, transition_always, depths, successor,
         next_state, edges, revisits) = self._expanding
        depth, visit = depths[state_id], self.visit
        actions = list(actions_of(state))
        if reduction is not None:
            reduced = reduction(state, actions)
            self.pruned_actions += len(actions) - len(reduced)
            actions = reduced
        stop = False
        transitions = 0
        for action in actions:
            if successor is None:
                after = next_state(state, action)
            else:
                after, change = successor(state, action)
            if after is None:
                continue
            transitions += 1
            if all_hold_on_step is None or not all_hold_on_step(state, after, change):
                for prop in transition_always:
                    if not prop.condition(state, after):
                        trace = self.trace_to(state_id)
                        trace.states.append(after)
                        trace.actions.append(action)
                        stop = self.violated(prop, prop.reason(state, after), trace) or stop
            if canonical is not None:
                representative = canonical(after)
                if representative is not after:
                    self.pruned_symmetric += 1
                after = representative
            known = ids.get(after if fingerprint is None else fingerprint(after))
            if known is None:
                known, stopped = visit(after, state_id, action, depth + 1)
                stop = stop or stopped
            elif revisits and depth + 1 < depths[known]:
                depths[known] = depth + 1  # reached sooner: re-expand so the depth bound stays exact
                self.parents[known], self.actions_to[known] = state_id, action
                if self.expandable[known] and (self.max_depth is None or depth + 1 < self.max_depth):
                    self.expanded[known] = 0
                    self.frontier.append((known, after))
            if edges is not None:
                edges.append((state_id, known, action))
            if stop:
                break
        self.transitions += transitions
        if not transitions and self.deadlock and not stop and (self.is_terminal is None or not self.is_terminal(state)):
            stop = self.violated(DEADLOCK, DEADLOCK.reason(state), self.trace_to(state_id))
        return stop

    def _expand_plain(self, state_id: int, state: Hashable) -> bool:
        """`expand` and `visit` in one, where nothing but state properties is checked on states
        stored as they are (no reduction, symmetry, fingerprint, graph or observer): the hot loop
        of most searches, without a call per new state."""
        ids, parents, actions_to, depths, frontier = self.ids, self.parents, self.actions_to, self.depths, self.frontier
        all_hold_in, state_always, within, max_depth = self.all_hold_in, self.state_always, self.within, self.max_depth
        next_state, result = self.model.next_state, self.result
        depth = depths[state_id] + 1
        stop = False
        transitions = 0
        for action in self.model.actions(state):
            after = next_state(state, action)
            if after is None:
                continue
            transitions += 1
            if after in ids:
                continue
            new_id = len(parents)
            ids[after] = new_id
            parents.append(state_id)
            actions_to.append(action)
            depths.append(depth)
            if all_hold_in is None or not all_hold_in(after):
                for prop in state_always:
                    if not prop.condition(after):
                        stop = self.violated(prop, prop.reason(after), self.trace_to(new_id)) or stop
            if self.pending_witness:
                record_witnesses(self, after, new_id)
            if within is not None and not within(after):
                result.boundary_states += 1
            elif max_depth is not None and depth >= max_depth:
                result.complete = False
                result.stopped = result.stopped or "max_depth"
            else:
                frontier.append((new_id, after))
            if stop:
                break
        self.transitions += transitions
        if not transitions and self.deadlock and not stop and (self.is_terminal is None or not self.is_terminal(state)):
            stop = self.violated(DEADLOCK, DEADLOCK.reason(state), self.trace_to(state_id))
        return stop

    @cyclic_gc_paused
    def run(self) -> CheckResult:
        """Search until the frontier is empty, a bound is hit, or a violation stops it. A stop from
        outside (Ctrl-C, SIGTERM: infrastructure.stopping) propagates, with the result so far as its
        `partial`, marked `stopped="interrupted"`."""
        with handing_back(self.interrupted):
            return self.search()

    def interrupted(self) -> CheckResult:
        """The result of a search stopped anywhere: what it had counted, incomplete, without a
        state graph (no liveness verdict is drawn from a cut search)."""
        result = self.result
        result.complete, result.stopped = False, "interrupted"
        result.max_depth = max(self.depths, default=0)
        self.edges = None
        return self.report()

    def search(self) -> CheckResult:
        result, frontier, expanded, depths, max_states = self.result, self.frontier, self.expanded, self.depths, self.max_states
        stop = self.start()
        take = frontier.popleft if self.strategy.take == "first" else frontier.pop
        keeps_flags = self.keeps_flags
        deepest = expansions = 0
        while frontier and not stop:
            if max_states is not None and len(depths) >= max_states:
                result.complete, result.stopped = False, "max_states"
                break
            state_id, state = take()
            if keeps_flags:
                expanded[state_id] = 1
            depth = depths[state_id]
            if depth > deepest:
                deepest = depth
            stop = self.expand(state_id, state)
            expansions += 1
            if not expansions & 1023:
                self.progress.update(len(depths), len(frontier), depth, self.generated_initial + self.transitions)
                if self.max_memory_mb is not None and resident_memory_mb() > self.max_memory_mb:
                    result.complete, result.stopped = False, "memory"
                    break
        result.max_depth = deepest
        if frontier and not stop:
            result.complete = False
        if stop:  # at a violation: whatever was left is unexplored
            result.complete, result.stopped = False, result.stopped or "violation"
        result.queue = len(frontier)
        return self.report()

    def report(self) -> CheckResult:
        """The result, with the counts and (when recorded) the state graph."""
        result = close_counts(self)
        if self.fingerprint_mode == "64":
            report = collision_report(result.distinct_states, result.generated, store_of(self.ids))
            result.fingerprint, result.collision_probability = report["fingerprint"], report["collision_probability"]
        if self.edges is not None:
            result.graph = _graph(self.edges, len(self.parents), self.expanded, self.holds)
            result.graph.graph["parents"] = (self.parents, self.actions_to)
            result.graph.graph["initial_states"] = self.states_by_id
        return result


ROOT = None  # what an initial state's parent is, in ExactBFS (a successor is never None: None means not enabled)


class ExactBFS:
    """Breadth-first search in exact mode, level by level, for the common case: no reduction,
    symmetry, model fingerprint, observer or state graph (`check` picks it then; `Search` does the
    rest). The same states in the same order, counts, verdicts, witnesses and traces as `Search`
    with BFS, with less per state: the visited set maps each state to the state it was first
    reached from (a pointer to an object alive anyway, where `Search` keeps an id, a depth and an
    action), a level is a list of states, and a trace is rebuilt by following the parents back and
    re-executing, as TLC does: the action of each step is the parent's first action leading to the
    child, the one that discovered it."""

    def __init__(self, model, max_depth: int | None = None, max_states: int | None = None, stop_at_first: bool = True,
                 quiet: bool = True, max_memory_mb: float | None = None, deadlock: bool = False, progress=None):
        self.started = time.perf_counter()
        self.model = model
        self.max_depth, self.max_states, self.stop_at_first, self.max_memory_mb = max_depth, max_states, stop_at_first, max_memory_mb
        self.state_always, self.transition_always, self.pending_witness = split_properties(list(model.properties()))
        self.within = getattr(model, "within_bounds", None)
        self.all_hold_in = getattr(model, "all_hold_in", None) if self.state_always else None
        self.all_hold_on_step = getattr(model, "all_hold_on_step", None) if self.transition_always else None
        self.successor = model.successor if self.all_hold_on_step is not None else None
        self.deadlock, self.is_terminal = deadlock, getattr(model, "is_terminal", None)
        self.result = CheckResult(witnesses={p.name: None for p in self.pending_witness})
        self.progress = progress if progress is not None else Progress(quiet)
        self.parents: dict = {}  # state -> the state it was first reached from (ROOT: initial)
        self.level: list = []  # the states of the level being expanded
        self.next_level: list = []
        self.expanded_in_level = self.depth = self.expansions = 0
        self.distinct_before_level = sys.maxsize  # the initial states are at depth 0
        self.transitions = self.generated_initial = 0
        self.reduction = self.canonical = None  # what close_counts asks

    def trace_to(self, state) -> Trace:
        """Parents back to an initial state; each step's action is the parent's first action leading to the child."""
        parents, states = self.parents, [state]
        while (state := parents[state]) is not ROOT:
            states.append(state)
        states.reverse()
        actions_of, next_state = self.model.actions, self.model.next_state
        actions = [next(action for action in actions_of(before) if next_state(before, action) == after)
                   for before, after in zip(states, states[1:])]
        return Trace(states, actions)

    def violated(self, prop: Property, reason: str, trace: Trace) -> bool:
        self.result.violations.append(Violation(prop, reason, trace))
        return self.stop_at_first

    def visit_checks(self, state, depth: int) -> bool:
        """Check a new state and queue it (as Search.visit, the parent already recorded); returns whether to stop."""
        stop = False
        if self.all_hold_in is None or not self.all_hold_in(state):
            for prop in self.state_always:
                if not prop.condition(state):
                    stop = self.violated(prop, prop.reason(state), self.trace_to(state)) or stop
        if self.pending_witness:
            record_witnesses(self, state, state)
        if self.within is not None and not self.within(state):
            self.result.boundary_states += 1
        elif self.max_depth is not None and depth >= self.max_depth:
            self.result.complete, self.result.stopped = False, self.result.stopped or "max_depth"
        else:
            self.next_level.append(state)
        return stop

    def start(self) -> bool:
        for state in self.model.initial_states():
            self.generated_initial += 1
            if state in self.parents:
                continue
            self.parents[state] = ROOT
            if self.visit_checks(state, 0):
                return True
        return False

    def left_on_queue(self) -> int:
        return len(self.level) - self.expanded_in_level + len(self.next_level)

    def expand_level(self, depth: int) -> bool:
        """Expand the states of `self.level` (depth `depth`) into `self.next_level`; returns whether
        to stop. One loop with the visit inlined: the hot loop of most searches."""
        model, parents, result, progress = self.model, self.parents, self.result, self.progress
        actions_of, next_state, successor = model.actions, model.next_state, self.successor
        all_hold_in, state_always, transition_always = self.all_hold_in, self.state_always, self.transition_always
        all_hold_on_step, pending, within = self.all_hold_on_step, self.pending_witness, self.within
        deadlock, is_terminal, max_states, max_memory_mb = self.deadlock, self.is_terminal, self.max_states, self.max_memory_mb
        at_depth_bound = self.max_depth is not None and depth + 1 >= self.max_depth
        queue = self.next_level.append
        change = None
        before = self.expansions  # expansions before this level: progress and memory every 1024 of the whole search
        for expanded, state in enumerate(self.level, 1):
            if max_states is not None and len(parents) >= max_states:
                result.complete, result.stopped = False, "max_states"
                return True
            self.expanded_in_level = expanded
            stop = False
            transitions = 0
            for action in actions_of(state):
                if successor is None:
                    after = next_state(state, action)
                else:
                    after, change = successor(state, action)
                if after is None:
                    continue
                transitions += 1
                if transition_always and (all_hold_on_step is None or not all_hold_on_step(state, after, change)):
                    for prop in transition_always:
                        if not prop.condition(state, after):
                            trace = self.trace_to(state)
                            trace.states.append(after)
                            trace.actions.append(action)
                            stop = self.violated(prop, prop.reason(state, after), trace) or stop
                if after not in parents:
                    parents[after] = state
                    if all_hold_in is None or not all_hold_in(after):
                        for prop in state_always:
                            if not prop.condition(after):
                                stop = self.violated(prop, prop.reason(after), self.trace_to(after)) or stop
                    if pending:
                        record_witnesses(self, after, after)
                    if within is not None and not within(after):
                        result.boundary_states += 1
                    elif at_depth_bound:
                        result.complete, result.stopped = False, result.stopped or "max_depth"
                    else:
                        queue(after)
                if stop:
                    break
            self.transitions += transitions
            if not transitions and deadlock and not stop and (is_terminal is None or not is_terminal(state)):
                stop = self.violated(DEADLOCK, DEADLOCK.reason(state), self.trace_to(state))
            if stop:
                return True
            if not (before + expanded) & 1023:
                progress.update(len(parents), self.left_on_queue(), depth, self.generated_initial + self.transitions)
                if max_memory_mb is not None and resident_memory_mb() > max_memory_mb:
                    result.complete, result.stopped = False, "memory"
                    return True
        return False

    @cyclic_gc_paused
    def run(self) -> CheckResult:
        """As Search.run: a stop from outside propagates with the result so far as its `partial`."""
        with handing_back(self.interrupted):
            return self.search()

    def interrupted(self) -> CheckResult:
        self.result.complete, self.result.stopped = False, "interrupted"
        self.result.max_depth = self.depth + (len(self.parents) > self.distinct_before_level)  # as Search: the deepest state reached
        self.result.queue = self.left_on_queue()
        return close_counts(self)

    def search(self) -> CheckResult:
        result = self.result
        stop = self.start()
        depth = 0
        while self.next_level and not stop:
            self.level, self.next_level, self.expanded_in_level = self.next_level, [], 0
            if self.max_states is not None and len(self.parents) >= self.max_states:
                result.complete, result.stopped = False, "max_states"
                break
            self.depth, self.distinct_before_level = depth, len(self.parents)
            stop = self.expand_level(depth)
            self.expansions += self.expanded_in_level
            depth += 1
        result.max_depth = self.depth
        if stop and result.violations:
            result.complete, result.stopped = False, result.stopped or "violation"
        result.queue = self.left_on_queue()
        return close_counts(self)


def check(
    model: Model,
    strategy: str = "bfs",
    max_depth: int | None = None,
    max_states: int | None = None,
    stop_at_first: bool = True,
    record_graph: bool = False,
    quiet: bool = True,
    reduction: Callable[[Hashable, list], list] | None = None,
    canonical: Callable[[Hashable], Hashable] | None = None,
    observe: Callable[[Hashable], Hashable] | None = None,
    max_memory_mb: float | None = None,
    deadlock: bool = False,
    fingerprint: str = "exact",
    progress=None,
) -> CheckResult:
    """Explore every reachable state (within bounds), checking `always` properties on each state
    and each transition and looking for a witness of each `sometimes` property.

    BFS finds a shortest counterexample; DFS uses less queue memory and re-expands a state when it
    is reached again at a smaller depth (so a depth bound stays exact). `reduction(state, actions)`
    may return a subset of the actions (partial-order reduction); `canonical(state)` maps a state
    to the representative of its symmetry class. Both are counted in `pruned`. `observe(state)`
    is collected over every visited state into `result.outcomes` (what reductions must preserve).
    `max_memory_mb` stops the search (incomplete, `stopped="memory"`) once the process's resident
    memory passes it, rather than letting the machine run out. `deadlock` reports a state without
    successors (unless `model.is_terminal(state)`) as a DEADLOCK violation. `fingerprint` is "exact"
    or "64" (see the module docstring); `progress` replaces the default progress reporter.
    """
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be 'bfs' or 'dfs', got {strategy!r}")
    if fingerprint not in FINGERPRINT_MODES:
        raise ValueError(f"fingerprint must be 'exact' or '64', got {fingerprint!r}")
    if fingerprint == "64" and record_graph:
        raise ValueError("fingerprint mode does not record the state graph (liveness): use fingerprint='exact'")
    if fingerprint == "64" and strategy == "bfs":
        return FingerprintBFS(model, max_depth=max_depth, max_states=max_states, stop_at_first=stop_at_first, quiet=quiet,
                              reduction=reduction, canonical=canonical, observe=observe, max_memory_mb=max_memory_mb,
                              deadlock=deadlock, progress=progress).run()
    if (strategy == "bfs" and fingerprint == "exact" and not record_graph and reduction is None and canonical is None
            and observe is None and getattr(model, "fingerprint", None) is None):
        return ExactBFS(model, max_depth=max_depth, max_states=max_states, stop_at_first=stop_at_first, quiet=quiet,
                        max_memory_mb=max_memory_mb, deadlock=deadlock, progress=progress).run()
    return Search(model, STRATEGIES[strategy], max_depth=max_depth, max_states=max_states, stop_at_first=stop_at_first,
                  record_graph=record_graph, quiet=quiet, reduction=reduction, canonical=canonical, observe=observe,
                  max_memory_mb=max_memory_mb, deadlock=deadlock, fingerprint=fingerprint, progress=progress).run()


def _graph(edges, count: int, expanded: list[bool], holds: list[frozenset]):
    import networkx as nx

    graph = nx.MultiDiGraph()
    graph.add_nodes_from((i, {"expanded": expanded[i], "holds": holds[i]}) for i in range(count))
    graph.add_edges_from((a, b, {"action": action}) for a, b, action in edges)
    return graph


def trace_from(model: Model, graph, state_id: int) -> Trace:
    """The recorded parent-pointer path from an initial state to `state_id` of a recorded graph."""
    return _reconstruct(model, graph.graph["parents"], graph.graph["initial_states"], state_id)


# ----------------------------------------------------------------------------- fingerprint mode, BFS
# Breadth-first search in fingerprint mode: 64-bit fingerprints in batches, compact parent links, traces re-executed.
#
# The same search as the engine's `Search` with BFS (same states visited in the same order, same
# counts, verdicts and traces), with what it keeps per distinct state cut to
#
#     8 bytes   its fingerprint, in a `FingerprintSet` (model_check/fingerprints.py)
#     4 bytes   the number of its parent (array 'I')
#     2 bytes   which of its parent's actions led to it (array 'H'; 'I' once a state has more)
#
# and no depth (BFS goes level by level) and no state but the frontier's (two levels at most; int
# states below 2**64 in an array of 8-byte words): a trace is rebuilt as TLC does, by following
# the parent numbers back to an initial state and re-executing the recorded actions forward.
#
# States are expanded in chunks of CHUNK; their successors are fingerprinted in Python, and
# deduplicated and looked up in numpy, a chunk at a time. A successor is new exactly when the
# one-at-a-time search would have found it new (not stored, and first of its chunk), and new
# states are visited in the order they were generated, so the ids, violations, witnesses and
# counts are the one-at-a-time search's. Where that search would have stopped inside a chunk (a
# violation, with stop_at_first) the chunk is cut at the same successor; near max_states a chunk
# is settled before each expansion so the bound is checked where that search checks it.

CHUNK = 1024  # states expanded per batch of lookups (the engine checks memory every 1024 expansions too)
NO_PARENT = 0xFFFFFFFF
# The order of events at one successor position: a deadlock (of a state expanded before that
# successor was generated) precedes the successor's transition check, which precedes its visit.
DEADLOCKED, TRANSITION, VISIT = 0, 1, 2


class FingerprintBFS:
    """One breadth-first exploration in fingerprint mode; `run` returns the CheckResult."""

    def __init__(self, model, max_depth: int | None = None, max_states: int | None = None, stop_at_first: bool = True,
                 quiet: bool = True, reduction: Callable | None = None, canonical: Callable | None = None,
                 observe: Callable | None = None, max_memory_mb: float | None = None, deadlock: bool = False, progress=None):
        self.started = time.perf_counter()
        self.model = model
        self.max_depth, self.max_states, self.stop_at_first = max_depth, max_states, stop_at_first
        self.reduction, self.canonical, self.observe, self.max_memory_mb = reduction, canonical, observe, max_memory_mb
        self.state_always, self.transition_always, self.pending_witness = split_properties(list(model.properties()))
        self.within = getattr(model, "within_bounds", None)
        self.model_key = getattr(model, "fingerprint", None)
        self.all_hold_in = getattr(model, "all_hold_in", None) if self.state_always else None
        self.all_hold_on_step = getattr(model, "all_hold_on_step", None) if self.transition_always else None
        self.successor = model.successor if self.all_hold_on_step is not None else None
        self.deadlock, self.is_terminal = deadlock, getattr(model, "is_terminal", None)
        self.result = CheckResult(witnesses={p.name: None for p in self.pending_witness})
        self.progress = progress if progress is not None else Progress(quiet)
        self.store = FingerprintSet()
        self.parents = array("I")
        self.action_index = array("H")
        self.initial: dict[int, Hashable] = {}  # id -> state, for the initial states only
        self.hasher: Callable[[Hashable], int] = hash
        self.level_states: list = []
        self.level_ids = array("I")
        self.transitions = self.generated_initial = self.pruned_actions = self.pruned_symmetric = 0
        self.events: list[tuple] = []  # (position, order, Violation) of the chunk being settled
        self.stop_event: tuple[int, int] | None = None
        self.int_states = False
        self.next_states: list | array = []
        self.next_ids = array("I")

    # ------------------------------------------------------------------ traces

    def enabled(self, state) -> list:
        actions = list(self.model.actions(state))
        return self.reduction(state, actions) if self.reduction is not None else actions

    def trace_to(self, state_id: int) -> Trace:
        """Parent numbers back to an initial state, then the recorded actions re-executed."""
        path = []
        while self.parents[state_id] != NO_PARENT:
            path.append(self.action_index[state_id])
            state_id = self.parents[state_id]
        state = self.initial[state_id]
        states, actions = [state], []
        for index in reversed(path):
            action = self.enabled(state)[index]
            state = self.model.next_state(state, action)
            if self.canonical is not None:
                state = self.canonical(state)
            states.append(state)
            actions.append(action)
        return Trace(states, actions)

    # ------------------------------------------------------------------ visiting

    def key(self, state) -> int:
        return self.hasher(state if self.model_key is None else self.model_key(state))

    def record(self, parent: int, index: int) -> int:
        state_id = len(self.parents)
        if state_id >= NO_PARENT:
            raise OverflowError("fingerprint mode numbers at most 2**32 - 1 states")
        self.parents.append(parent)
        if index > 0xFFFF and self.action_index.typecode == "H":
            self.action_index = array("I", self.action_index)
        self.action_index.append(index)
        return state_id

    def visit(self, state, parent: int, index: int, depth: int, position: int) -> bool:
        """Record a new state and check it (as the engine's Search.visit); returns whether to stop."""
        state_id = self.record(parent, index)
        result = self.result
        if self.observe is not None:
            result.outcomes.add(self.observe(state))
        stop = False
        if self.all_hold_in is None or not self.all_hold_in(state):
            for prop in self.state_always:
                if not prop.condition(state):
                    self.events.append((position, VISIT, Violation(prop, prop.reason(state), self.trace_to(state_id))))
                    stop = stop or self.stop_at_first
        if self.pending_witness:
            record_witnesses(self, state, state_id)
        if self.within is not None and not self.within(state):
            result.boundary_states += 1
        elif self.max_depth is not None and depth >= self.max_depth:
            result.complete = False
            result.stopped = result.stopped or "max_depth"
        else:
            try:
                self.next_states.append(state)
            except (OverflowError, TypeError):  # not an int below 2**64 after all: a list from now on
                self.next_states = list(self.next_states)
                self.next_states.append(state)
                self.int_states = False
            self.next_ids.append(state_id)
        return stop

    def start(self) -> bool:
        canonical, seen = self.canonical, set()
        for index, state in enumerate(self.model.initial_states()):
            self.generated_initial += 1
            if canonical is not None:
                state = canonical(state)
            if index == 0:
                self.hasher = hash_function(state if self.model_key is None else self.model_key(state))
                self.int_states = type(state) is int
                self.next_states = self.new_level()
            fingerprint = int(spread([self.key(state)])[0])
            if fingerprint in seen:
                continue
            seen.add(fingerprint)
            self.initial[len(self.parents)] = state
            if self.visit(state, NO_PARENT, index, 0, 0):
                break
        self.store.add(np.array(sorted(seen), dtype=np.uint64))
        return self.settle_events()

    def settle_events(self) -> bool:
        """Move the chunk's violations into the result in the one-at-a-time order; returns whether
        the search stops. With stop_at_first that search stops at the step of the first event,
        having checked every property there: the events kept are that step's."""
        if not self.events:
            return False
        events = sorted(self.events, key=lambda event: event[:2])
        self.events = []
        if self.stop_at_first:
            position, order = self.stop_event = events[0][:2]
            events = [e for e in events if e[0] == position and (e[1] == DEADLOCKED) == (order == DEADLOCKED)]
        self.result.violations.extend(violation for _, _, violation in events)
        return self.stop_at_first

    # ------------------------------------------------------------------ expanding

    def settle(self, candidates: tuple[list, list, list, list], depth: int, cut: tuple | None) -> bool:
        """Look a chunk's successors up and visit the new ones in order, none past `cut` (the
        step of the first event found while generating, with stop_at_first); count the chunk's
        transitions; returns whether the search stops."""
        keys, states, parents, indices = candidates
        generated = len(keys)
        if keys:
            fingerprints = spread(keys)
            unique, first = np.unique(fingerprints, return_index=True)
            fresh = self.store.absent(unique)
            positions = np.sort(first[fresh]).tolist()
            visited = len(positions)
            for count, position in enumerate(positions):
                if cut is not None and (position > cut[0] or (position == cut[0] and cut[1] == DEADLOCKED)):
                    visited = count
                    break
                if self.visit(states[position], parents[position], indices[position], depth, position):
                    visited = count + 1
                    break
            if visited == len(positions):
                self.store.add(unique[fresh])
            else:  # a stop: only what was visited is stored
                kept = fingerprints[np.array(positions[:visited], dtype=np.int64)]
                kept.sort()
                self.store.add(kept)
        for part in candidates:
            part.clear()
        stop = self.settle_events()
        if stop:  # the one-at-a-time search counted the transitions up to the step it stopped at
            position, order = self.stop_event
            self.transitions += position + (0 if order == DEADLOCKED else 1)
        else:
            self.transitions += generated
        return stop

    def new_level(self):
        """Where the next level's states go: int states in an array of 8-byte words (a Python int
        takes 28 to 36 bytes and a list slot 8 more), other states in a list."""
        return array("Q") if self.int_states else []

    def left_on_queue(self, expanded: int) -> int:
        return len(self.level_states) - expanded + len(self.next_states)

    def stopped_in(self, starts: list[int]) -> int:
        """How many of the chunk's states the one-at-a-time search had expanded when it stopped at
        `stop_event`: up to the one whose step it is (for a deadlock, the last state without
        successors at that position; else the state whose successor sits there)."""
        return bisect_right(starts, self.stop_event[0])

    def expand_level(self, depth: int) -> bool:
        """Expand every state of the current level (depth `depth`); returns whether to stop."""
        model, canonical, hasher, model_key = self.model, self.canonical, self.hasher, self.model_key
        actions_of, reduction, next_state, successor = model.actions, self.reduction, model.next_state, self.successor
        all_hold_on_step, transition_always = self.all_hold_on_step, self.transition_always
        stop_at_first, deadlock, is_terminal = self.stop_at_first, self.deadlock, self.is_terminal
        states, ids, events = self.level_states, self.level_ids, self.events
        keys: list[int] = []
        after_states: list = []
        parent_ids: list[int] = []
        indices: list[int] = []
        candidates = (keys, after_states, parent_ids, indices)
        result, max_states, parents = self.result, self.max_states, self.parents
        add_key, add_state, add_parent, add_index = keys.append, after_states.append, parent_ids.append, indices.append
        # Nothing but the successor and its fingerprint to compute: the loop below, with nothing else in it.
        plain = successor is None and not transition_always and canonical is None and model_key is None
        change = None
        for chunk_start in range(0, len(states), CHUNK):
            cut = None
            starts: list[int] = []  # per state of the chunk, the position of its first successor
            j = chunk_start
            for j in range(chunk_start, min(chunk_start + CHUNK, len(states))):
                if max_states is not None and len(parents) + len(keys) >= max_states:
                    if self.settle(candidates, depth + 1, None):
                        result.queue = self.left_on_queue(chunk_start + self.stopped_in(starts))
                        return True
                    starts = [0] * len(starts)  # settled: the chunk's states before j have no candidates left
                    if len(parents) >= max_states:  # where the one-at-a-time search checks its bound
                        result.complete, result.stopped = False, "max_states"
                        result.queue = self.left_on_queue(j)
                        return True
                state, state_id = states[j], ids[j]
                actions = list(actions_of(state))
                if reduction is not None:
                    reduced = reduction(state, actions)
                    self.pruned_actions += len(actions) - len(reduced)
                    actions = reduced
                produced = len(keys)
                starts.append(produced)
                if plain:
                    for index, action in enumerate(actions):
                        after = next_state(state, action)
                        if after is not None:
                            add_key(hasher(after))
                            add_state(after)
                            add_parent(state_id)
                            add_index(index)
                else:
                    for index, action in enumerate(actions):
                        if successor is None:
                            after = next_state(state, action)
                        else:
                            after, change = successor(state, action)
                        if after is None:
                            continue
                        if all_hold_on_step is None or not all_hold_on_step(state, after, change):
                            for prop in transition_always:
                                if not prop.condition(state, after):
                                    trace = self.trace_to(state_id)
                                    trace.states.append(after)
                                    trace.actions.append(action)
                                    events.append((len(keys), TRANSITION, Violation(prop, prop.reason(state, after), trace)))
                                    cut = cut or (len(keys), TRANSITION)
                        if canonical is not None:
                            representative = canonical(after)
                            if representative is not after:
                                self.pruned_symmetric += 1
                            after = representative
                        keys.append(hasher(after if model_key is None else model_key(after)))
                        after_states.append(after)
                        parent_ids.append(state_id)
                        indices.append(index)
                        if cut is not None and stop_at_first:
                            break
                if deadlock and len(keys) == produced and (is_terminal is None or not is_terminal(state)):
                    events.append((len(keys), DEADLOCKED, Violation(DEADLOCK, DEADLOCK.reason(state), self.trace_to(state_id))))
                    cut = cut or (len(keys), DEADLOCKED)
                if cut is not None and stop_at_first:
                    break
            if self.settle(candidates, depth + 1, cut if stop_at_first else None):
                result.queue = self.left_on_queue(chunk_start + self.stopped_in(starts))
                return True
            self.progress.update(len(parents), self.left_on_queue(j + 1), depth, self.generated_initial + self.transitions)
            if self.max_memory_mb is not None and resident_memory_mb() > self.max_memory_mb:
                result.complete, result.stopped = False, "memory"
                result.queue = self.left_on_queue(j + 1)
                return True
        return False

    @cyclic_gc_paused
    def run(self) -> CheckResult:
        result = self.result
        stop = self.start()
        depth = deepest = 0
        while self.next_states and not stop:
            self.level_states, self.level_ids = self.next_states, self.next_ids
            self.next_states, self.next_ids = self.new_level(), array("I")
            if self.max_states is not None and len(self.parents) >= self.max_states:
                result.complete, result.stopped = False, "max_states"
                result.queue = len(self.level_states)
                break
            deepest = depth
            stop = self.expand_level(depth)
            depth += 1
        result.max_depth = deepest
        if stop and result.violations:
            result.complete, result.stopped = False, result.stopped or "violation"
        return self.report()

    def report(self) -> CheckResult:
        result = close_counts(self)
        report = collision_report(result.distinct_states, result.generated, self.store)
        result.fingerprint, result.collision_probability = report["fingerprint"], report["collision_probability"]
        return result
