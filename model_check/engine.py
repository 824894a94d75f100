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

from . import frontier
from .fingerprints import FingerprintSet, collision_report, hash_function, spread, state_fingerprinter, store_of
from .frontier import Level, SpillDirectory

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


def with_step(trace: Trace, action, after) -> Trace:
    """`trace` extended by one step (a transition property's counterexample: the path to the state, then the step)."""
    trace.states.append(after)
    trace.actions.append(action)
    return trace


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
    spilled_states: int = 0  # frontier states written to disk (fingerprint BFS, model_check/frontier.py)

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
                        trace = with_step(self.trace_to(state_id), action, after)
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


class LevelSearch:
    """What ExactBFS and FingerprintBFS share: the model's properties and shortcuts read once,
    the bounds, the result being filled and the counts `close_counts` reads."""

    def __init__(self, model, max_depth: int | None, max_states: int | None, stop_at_first: bool, quiet: bool,
                 max_memory_mb: float | None, deadlock: bool, progress):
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
        self.depth = self.transitions = self.generated_initial = self.pruned_actions = self.pruned_symmetric = 0
        self.reduction = self.canonical = None


class ExactBFS(LevelSearch):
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
        super().__init__(model, max_depth, max_states, stop_at_first, quiet, max_memory_mb, deadlock, progress)
        self.parents: dict = {}  # state -> the state it was first reached from (ROOT: initial)
        self.level: list = []  # the states of the level being expanded
        self.next_level: list = []
        self.expanded_in_level = self.expansions = 0
        self.distinct_before_level = sys.maxsize  # the initial states are at depth 0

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
                            trace = with_step(self.trace_to(state), action, after)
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
    spill_mb: float | None = None,
    spill_dir: str | None = None,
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
    `spill_mb` (fingerprint BFS): once resident memory passes it, the frontier goes to disk in
    chunks, in a temporary directory under `spill_dir` removed at the end (model_check/frontier.py);
    0 spills from the start. Elsewhere the frontier stays in memory: in exact mode it holds
    pointers to states the visited set keeps anyway.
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
                              deadlock=deadlock, progress=progress, spill_mb=spill_mb, spill_dir=spill_dir).run()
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


class FingerprintBFS(LevelSearch):
    """One breadth-first exploration in fingerprint mode; `run` returns the CheckResult."""

    def __init__(self, model, max_depth: int | None = None, max_states: int | None = None, stop_at_first: bool = True,
                 quiet: bool = True, reduction: Callable | None = None, canonical: Callable | None = None,
                 observe: Callable | None = None, max_memory_mb: float | None = None, deadlock: bool = False, progress=None,
                 spill_mb: float | None = None, spill_dir: str | None = None, spill_chunk: int | None = None):
        super().__init__(model, max_depth, max_states, stop_at_first, quiet, max_memory_mb, deadlock, progress)
        # The frontier spills to disk once memory passes spill_mb, in files of spill_chunk states (model_check/frontier.py).
        self.spill_mb, self.spilling = spill_mb, spill_mb is not None and spill_mb <= 0
        self.spill_chunk = spill_chunk if spill_chunk is not None else frontier.SPILL_CHUNK
        self.spill_directory = SpillDirectory(spill_dir)
        self.reduction, self.canonical, self.observe = reduction, canonical, observe
        self.model_key = getattr(model, "fingerprint", None)
        self.store = FingerprintSet()
        self.parents = array("I")
        self.action_index = array("H")
        self.initial: dict[int, Hashable] = {}  # id -> state, for the initial states only
        self.hasher: Callable[[Hashable], int] = hash
        self.level, self.next = Level(False), Level(False)  # the level being expanded, the one being reached
        self.events: list[tuple] = []  # (position, order, Violation) of the chunk being settled
        self.stop_event: tuple[int, int] | None = None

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

    def fingerprints_of(self, states: list) -> np.ndarray:
        """The spread 64-bit fingerprints of a batch of states, hashed in C (map over a builtin hasher)."""
        keys = states if self.model_key is None else map(self.model_key, states)
        return spread(map(self.hasher, keys), len(states))

    def visit_all(self, states: list, positions: np.ndarray, parents: np.ndarray, indices: np.ndarray, depth: int) -> int:
        """Record the new states at `positions` of `states` (in order; their parents' numbers and
        action indices given), check each as the engine's Search.visit and queue it; returns how
        many were visited: all, unless one stopped the search (the others are unrecorded)."""
        count = positions.size
        if not count:
            return 0
        base = len(self.parents)
        if base + count >= NO_PARENT:
            raise OverflowError("fingerprint mode numbers at most 2**32 - 1 states")
        if self.action_index.typecode == "H" and int(indices.max()) > 0xFFFF:
            self.action_index = array("I", self.action_index)
        self.parents.frombytes(parents.astype(np.uint32).tobytes())
        self.action_index.frombytes(indices.astype(np.uint16 if self.action_index.typecode == "H" else np.uint32).tobytes())
        where = positions.tolist()
        new_states = [states[position] for position in where]
        result, level, observe, all_hold_in, state_always = self.result, self.next, self.observe, self.all_hold_in, self.state_always
        pending, within, events, stop_at_first = self.pending_witness, self.within, self.events, self.stop_at_first
        at_depth_bound = self.max_depth is not None and depth >= self.max_depth
        if observe is None and not state_always and not pending and within is None and not at_depth_bound:
            self.queue(new_states, range(base, base + count))  # nothing to check: queued in bulk
            return count
        for offset, state in enumerate(new_states):
            state_id = base + offset
            if observe is not None:
                result.outcomes.add(observe(state))
            stop = False
            if all_hold_in is None or not all_hold_in(state):
                for prop in state_always:
                    if not prop.condition(state):
                        events.append((where[offset], VISIT, Violation(prop, prop.reason(state), self.trace_to(state_id))))
                        stop = stop or stop_at_first
            if pending:
                record_witnesses(self, state, state_id)
            if within is not None and not within(state):
                result.boundary_states += 1
            elif at_depth_bound:
                result.complete, result.stopped = False, result.stopped or "max_depth"
            else:
                try:
                    level.states.append(state)
                except (OverflowError, TypeError):  # not an int below 2**64 after all: a list from now on
                    level.as_list()
                    level.states.append(state)
                level.ids.append(state_id)
            if stop:
                del self.parents[state_id + 1:], self.action_index[state_id + 1:]
                return offset + 1
        return count

    def queue(self, states: list, ids: range) -> None:
        level, before = self.next, len(self.next.states)
        try:
            level.states.extend(states)
        except (OverflowError, TypeError):  # as in visit_all, for a whole batch
            del level.states[before:]
            level.as_list()
            level.states.extend(states)
        level.ids.extend(ids)

    def start(self) -> bool:
        canonical, states = self.canonical, []
        for state in self.model.initial_states():
            states.append(state if canonical is None else canonical(state))
        self.generated_initial = len(states)
        if not states:
            return False
        self.hasher = hash_function(states[0] if self.model_key is None else self.model_key(states[0]))
        self.next = Level(type(states[0]) is int)
        fingerprints = self.fingerprints_of(states)
        unique, first = np.unique(fingerprints, return_index=True)
        positions = np.sort(first)
        for state_id, position in enumerate(positions.tolist()):
            self.initial[state_id] = states[position]
        visited = self.visit_all(states, positions, np.full(positions.size, NO_PARENT, dtype=np.uint32), positions, 0)
        for state_id in range(visited, positions.size):
            del self.initial[state_id]
        kept = fingerprints[positions[:visited]]
        kept.sort()
        self.store.add(kept)
        if self.settle_events():
            self.generated_initial = self.stop_event[0] + 1  # as one at a time: the initial states up to the stop
            return True
        return False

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

    def settle(self, candidates: tuple[list, array], starts: list[int], parent_ids: array, depth: int, cut: tuple | None) -> bool:
        """Look a chunk's successors up and visit the new ones in order, none past `cut` (the
        step of the first event found while generating, with stop_at_first); count the chunk's
        transitions; returns whether the search stops. `starts[k]` is where the successors of the
        chunk's k-th expanded state begin, `parent_ids[k]` that state's number."""
        states, indices = candidates
        generated = len(states)
        if states:
            fingerprints = self.fingerprints_of(states)
            unique, first = np.unique(fingerprints, return_index=True)
            fresh = self.store.absent(unique)
            positions = np.sort(first[fresh])
            if cut is not None:
                positions = positions[:np.searchsorted(positions, cut[0], side="left" if cut[1] == DEADLOCKED else "right")]
            owners = np.searchsorted(np.array(starts, dtype=np.int64), positions, side="right") - 1
            parents = np.frombuffer(parent_ids, dtype=np.uint32)[owners]
            visited = self.visit_all(states, positions, parents, np.frombuffer(indices, dtype=np.uint32)[positions], depth)
            if visited == int(fresh.sum()):
                self.store.add(unique[fresh])
            else:  # cut or stopped: only what was visited is stored
                kept = fingerprints[positions[:visited]]
                kept.sort()
                self.store.add(kept)
        states.clear()
        del indices[:]
        stop = self.settle_events()
        if stop:  # the one-at-a-time search counted the transitions up to the step it stopped at
            position, order = self.stop_event
            self.transitions += position + (0 if order == DEADLOCKED else 1)
        else:
            self.transitions += generated
        return stop

    def left_on_queue(self, expanded: int) -> int:
        """States left: of the level being expanded (`expanded` of them taken), and of the next."""
        return len(self.level) - expanded + len(self.next)

    def stopped_in(self, starts: list[int]) -> int:
        """How many of the chunk's states the one-at-a-time search had expanded when it stopped at
        `stop_event`: up to the one whose step it is (for a deadlock, the last state without
        successors at that position; else the state whose successor sits there)."""
        return bisect_right(starts, self.stop_event[0])

    def expand_level(self, depth: int) -> bool:
        """Expand every state of the current level (depth `depth`), a segment at a time; returns whether to stop."""
        expanded = 0
        for states, ids in self.level.segments():
            stop = self.expand_segment(states, ids, expanded, depth)
            if stop:
                return True
            expanded += len(ids)
        return False

    def expand_segment(self, states, ids: array, before: int, depth: int) -> bool:
        """Expand a segment of the current level (`before` states of the level came before it);
        returns whether to stop."""
        model, canonical = self.model, self.canonical
        actions_of, reduction, next_state, successor = model.actions, self.reduction, model.next_state, self.successor
        all_hold_on_step, transition_always = self.all_hold_on_step, self.transition_always
        stop_at_first, deadlock, is_terminal = self.stop_at_first, self.deadlock, self.is_terminal
        events = self.events
        after_states: list = []
        indices = array("I")  # per successor, the index of its action among its parent's
        candidates = (after_states, indices)
        result, max_states, parents = self.result, self.max_states, self.parents
        add_state, add_index = after_states.append, indices.append
        # Nothing but the successor to compute: the loop below, with nothing else in it.
        plain = successor is None and not transition_always and canonical is None
        change = None
        for chunk_start in range(0, len(states), CHUNK):
            cut = None
            starts: list[int] = []  # per state of the chunk, the position of its first successor
            chunk_ids = ids[chunk_start:chunk_start + CHUNK]
            j = chunk_start
            for j in range(chunk_start, min(chunk_start + CHUNK, len(states))):
                if max_states is not None and len(parents) + len(after_states) >= max_states:
                    if self.settle(candidates, starts, chunk_ids, depth + 1, None):
                        result.queue = self.left_on_queue(before + chunk_start + self.stopped_in(starts))
                        return True
                    starts = [0] * len(starts)  # settled: the chunk's states before j have no candidates left
                    if len(parents) >= max_states:  # where the one-at-a-time search checks its bound
                        result.complete, result.stopped = False, "max_states"
                        result.queue = self.left_on_queue(before + j)
                        return True
                state, state_id = states[j], ids[j]
                actions = list(actions_of(state))
                if reduction is not None:
                    reduced = reduction(state, actions)
                    self.pruned_actions += len(actions) - len(reduced)
                    actions = reduced
                produced = len(after_states)
                starts.append(produced)
                if plain:
                    for index, action in enumerate(actions):
                        after = next_state(state, action)
                        if after is not None:
                            add_state(after)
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
                                    trace = with_step(self.trace_to(state_id), action, after)
                                    events.append((len(after_states), TRANSITION, Violation(prop, prop.reason(state, after), trace)))
                                    cut = cut or (len(after_states), TRANSITION)
                        if canonical is not None:
                            representative = canonical(after)
                            if representative is not after:
                                self.pruned_symmetric += 1
                            after = representative
                        add_state(after)
                        add_index(index)
                        if cut is not None and stop_at_first:
                            break
                if deadlock and len(after_states) == produced and (is_terminal is None or not is_terminal(state)):
                    events.append((produced, DEADLOCKED, Violation(DEADLOCK, DEADLOCK.reason(state), self.trace_to(state_id))))
                    cut = cut or (produced, DEADLOCKED)
                if cut is not None and stop_at_first:
                    break
            if self.settle(candidates, starts, chunk_ids, depth + 1, cut if stop_at_first else None):
                result.queue = self.left_on_queue(before + chunk_start + self.stopped_in(starts))
                return True
            self.progress.update(len(parents), self.left_on_queue(before + j + 1), depth, self.generated_initial + self.transitions)
            if self.memory_checked_chunk(before + j + 1):
                return True
        return False

    def memory_checked_chunk(self, expanded: int) -> bool:
        """After a chunk: start spilling the next level once memory passes `spill_mb` (and write its
        tail once it holds SPILL_CHUNK states); stop, incomplete, past `max_memory_mb`. Returns whether to stop."""
        if self.max_memory_mb is None and self.spill_mb is None:
            return False
        memory = resident_memory_mb()
        if self.spill_mb is not None and not self.spilling and memory > self.spill_mb:
            self.spilling = True
        if self.spilling and len(self.next.ids) >= self.spill_chunk:
            self.next.spill(self.spill_directory)
        if self.max_memory_mb is not None and memory > self.max_memory_mb:
            self.result.complete, self.result.stopped = False, "memory"
            self.result.queue = self.left_on_queue(expanded)
            return True
        return False

    @cyclic_gc_paused
    def run(self) -> CheckResult:
        """As Search.run: a stop from outside propagates with the result so far as its `partial`;
        spilled chunks are removed however the search ends."""
        try:
            with handing_back(self.interrupted):
                return self.search()
        finally:
            self.spill_directory.close()

    def interrupted(self) -> CheckResult:
        self.result.complete, self.result.stopped = False, "interrupted"
        self.result.max_depth = self.depth
        return self.report()

    def search(self) -> CheckResult:
        result = self.result
        stop = self.start()
        depth = 0
        while self.next and not stop:
            self.level, self.next = self.next, Level(self.next.int_states)
            if self.max_states is not None and len(self.parents) >= self.max_states:
                result.complete, result.stopped = False, "max_states"
                result.queue = len(self.level)
                break
            self.depth = depth
            stop = self.expand_level(depth)
            depth += 1
        result.max_depth = self.depth
        if stop and result.violations:
            result.complete, result.stopped = False, result.stopped or "violation"
        return self.report()

    def report(self) -> CheckResult:
        result = close_counts(self)
        report = collision_report(result.distinct_states, result.generated, self.store)
        result.fingerprint, result.collision_probability = report["fingerprint"], report["collision_probability"]
        result.spilled_states = self.spill_directory.states
        return result
