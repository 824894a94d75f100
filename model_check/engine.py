"""A generic explicit-state model checker: BFS/DFS over a small `Model` interface, with traces.

A model is anything with `initial_states()`, `actions(state)`, `next_state(state, action)` and
`properties()`; optionally `within_bounds(state)` (states outside are reached and checked but not
expanded), `fingerprint(state)` (what the visited set stores), and two shortcuts a fast model may
offer: `all_hold_in(state)` and `all_hold_on_step(before, after)`, True only when every `always`
state (transition) property holds there; on False the engine evaluates each property itself.

Fingerprints. By default the visited set holds the states themselves (exact: Python compares
with `__eq__` on every hash collision, so two distinct states are never merged; the collision
bound is zero). A model may instead return a 128-bit digest (e.g. `blake2b(encoding,
digest_size=16)`) from `fingerprint`; with N distinct states the probability that any two
collide is at most N(N-1)/2 / 2**128, below 1.5e-27 for N = 10**9. The engine treats whatever
`fingerprint` returns as exact, so the choice, and its bound, belongs to the model.
"""

from __future__ import annotations

import os
import resource
import sys
import time
from collections import deque
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from infrastructure.gc_pause import cyclic_gc_paused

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
    stopped: str | None = None  # why an incomplete search stopped: "max_states", "max_depth" or "memory"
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

    def update(self, states: int, queue: int, depth: int) -> None:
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


def _reconstruct(model: Model, parents: tuple[list, list], states_by_id: list | None, state_id: int, canonical=None) -> Trace:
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


@cyclic_gc_paused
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
) -> CheckResult:
    """Explore every reachable state (within bounds), checking `always` properties on each state
    and each transition and looking for a witness of each `sometimes` property.

    BFS finds a shortest counterexample; DFS uses less queue memory and re-expands a state when it
    is reached again at a smaller depth (so a depth bound stays exact). `reduction(state, actions)`
    may return a subset of the actions (partial-order reduction); `canonical(state)` maps a state
    to the representative of its symmetry class. Both are counted in `pruned`. `observe(state)`
    is collected over every visited state into `result.outcomes` (what reductions must preserve).
    `max_memory_mb` stops the search (incomplete, `stopped="memory"`) once the process's resident
    memory passes it, rather than letting the machine run out.
    """
    if strategy not in ("bfs", "dfs"):
        raise ValueError(f"strategy must be 'bfs' or 'dfs', got {strategy!r}")
    started = time.perf_counter()
    properties = list(model.properties())
    state_always = [p for p in properties if p.expectation == ALWAYS and p.over == "state"]
    transition_always = [p for p in properties if p.expectation == ALWAYS and p.over == "transition"]
    pending_witness = [p for p in properties if p.expectation == SOMETIMES]
    eventual = [p for p in properties if p.expectation == EVENTUALLY] if record_graph else []
    holds: list[frozenset] = []  # id -> names of the eventually properties true there (graph only)
    within = getattr(model, "within_bounds", None)
    fingerprint = getattr(model, "fingerprint", None)
    all_hold_in = getattr(model, "all_hold_in", None) if state_always else None
    all_hold_on_step = getattr(model, "all_hold_on_step", None) if transition_always else None
    result = CheckResult(witnesses={p.name: None for p in pending_witness})
    progress = Progress(quiet)

    ids: dict[Hashable, int] = {}
    parents: list[int] = []  # id -> parent id, -1 for an initial state
    actions_to: list = []  # id -> the action from its parent
    depths: list[int] = []
    states_by_id: list = []  # id -> state, kept only for initial states (traces replay from them)
    edges: list[tuple[int, int, Hashable]] | None = [] if record_graph else None
    expanded = bytearray()  # id -> 1 once expanded
    expandable = bytearray()  # id -> 1 when within the model's bounds (boundary states are never expanded)
    frontier: deque = deque()
    pruned_actions = pruned_symmetric = 0

    def key_of(state):
        return state if fingerprint is None else fingerprint(state)

    def trace_to(state_id: int) -> Trace:
        return _reconstruct(model, (parents, actions_to), states_by_id, state_id, canonical)

    def violated(prop: Property, reason: str, trace: Trace) -> bool:
        result.violations.append(Violation(prop, reason, trace))
        return stop_at_first

    def visit(state, parent: int | None, action, depth: int) -> tuple[int, bool]:
        """Record a new state; returns (its id, whether the search must stop)."""
        state_id = len(parents)
        ids[key_of(state)] = state_id
        parents.append(-1 if parent is None else parent)
        actions_to.append(action)
        depths.append(depth)
        states_by_id.append(state if parent is None else None)
        expanded.append(0)
        if observe is not None:
            result.outcomes.add(observe(state))
        if record_graph:
            holds.append(frozenset(p.name for p in eventual if p.condition(state)))
        stop = False
        if all_hold_in is None or not all_hold_in(state):
            for prop in state_always:
                if not prop.condition(state):
                    stop = violated(prop, prop.reason(state), trace_to(state_id)) or stop
        if pending_witness:
            for prop in [p for p in pending_witness if p.condition(state)]:
                result.witnesses[prop.name] = trace_to(state_id)
                pending_witness.remove(prop)
        inside = within is None or within(state)
        expandable.append(1 if inside else 0)
        if not inside:
            result.boundary_states += 1
        elif max_depth is not None and depth >= max_depth:
            result.complete = False
            result.stopped = result.stopped or "max_depth"
        else:
            frontier.append((state_id, state))
        return state_id, stop

    stop = False
    for state in model.initial_states():
        if canonical is not None:
            state = canonical(state)
        if key_of(state) in ids:
            continue
        _, stop = visit(state, None, None, 0)
        if stop:
            break
    pop = frontier.popleft if strategy == "bfs" else frontier.pop
    next_state = model.next_state
    transitions = deepest = expansions = 0
    while frontier and not stop:
        if max_states is not None and len(parents) >= max_states:
            result.complete, result.stopped = False, "max_states"
            break
        state_id, state = pop()
        if expanded[state_id] and strategy == "bfs":
            continue
        expanded[state_id] = 1
        depth = depths[state_id]
        if depth > deepest:
            deepest = depth
        actions = list(model.actions(state))
        if reduction is not None:
            reduced = reduction(state, actions)
            pruned_actions += len(actions) - len(reduced)
            actions = reduced
        for action in actions:
            after = next_state(state, action)
            if after is None:
                continue
            transitions += 1
            if all_hold_on_step is None or not all_hold_on_step(state, after):
                for prop in transition_always:
                    if not prop.condition(state, after):
                        trace = trace_to(state_id)
                        trace.states.append(after)
                        trace.actions.append(action)
                        stop = violated(prop, prop.reason(state, after), trace) or stop
            if canonical is not None:
                representative = canonical(after)
                if representative is not after:
                    pruned_symmetric += 1
                after = representative
            known = ids.get(after if fingerprint is None else fingerprint(after))
            if known is None:
                known, stopped = visit(after, state_id, action, depth + 1)
                stop = stop or stopped
            elif strategy == "dfs" and depth + 1 < depths[known]:
                depths[known] = depth + 1  # reached sooner: re-expand so the depth bound stays exact
                parents[known], actions_to[known] = state_id, action
                if expandable[known] and (max_depth is None or depth + 1 < max_depth):
                    expanded[known] = 0
                    frontier.append((known, after))
            if edges is not None:
                edges.append((state_id, known, action))
            if stop:
                break
        expansions += 1
        if not expansions & 1023:
            progress.update(len(parents), len(frontier), depth)
            if max_memory_mb is not None and resident_memory_mb() > max_memory_mb:
                result.complete, result.stopped = False, "memory"
                break
    result.transitions, result.max_depth = transitions, deepest
    if frontier and not stop:
        result.complete = False
    progress.close()
    result.distinct_states = len(parents)
    result.seconds = time.perf_counter() - started
    if reduction is not None:
        result.pruned["actions"] = pruned_actions
    if canonical is not None:
        result.pruned["symmetric"] = pruned_symmetric
    if edges is not None:
        result.graph = _graph(edges, len(parents), expanded, holds)
        result.graph.graph["parents"] = (parents, actions_to)
        result.graph.graph["initial_states"] = states_by_id
    return result


def _graph(edges, count: int, expanded: list[bool], holds: list[frozenset]):
    import networkx as nx

    graph = nx.MultiDiGraph()
    graph.add_nodes_from((i, {"expanded": expanded[i], "holds": holds[i]}) for i in range(count))
    graph.add_edges_from((a, b, {"action": action}) for a, b, action in edges)
    return graph


def trace_from(model: Model, graph, state_id: int) -> Trace:
    """The recorded parent-pointer path from an initial state to `state_id` of a recorded graph."""
    return _reconstruct(model, graph.graph["parents"], graph.graph["initial_states"], state_id)
