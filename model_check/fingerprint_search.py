"""Breadth-first search in fingerprint mode: 64-bit fingerprints in batches, compact parent links, traces re-executed.

The same search as the engine's `Search` with BFS (same states visited in the same order, same
counts, verdicts and traces), with what it keeps per distinct state cut to

    8 bytes   its fingerprint, in a `FingerprintSet` (model_check/fingerprints.py)
    4 bytes   the number of its parent (array 'I')
    2 bytes   which of its parent's actions led to it (array 'H'; 'I' once a state has more)

and no depth (BFS goes level by level) and no state but the frontier's (two levels at most; int
states below 2**64 in an array of 8-byte words): a trace is rebuilt as TLC does, by following
the parent numbers back to an initial state and re-executing the recorded actions forward.

States are expanded in chunks of CHUNK; their successors are fingerprinted in Python, and
deduplicated and looked up in numpy, a chunk at a time. A successor is new exactly when the
one-at-a-time search would have found it new (not stored, and first of its chunk), and new
states are visited in the order they were generated, so the ids, violations, witnesses and
counts are the one-at-a-time search's. Where that search would have stopped inside a chunk (a
violation, with stop_at_first) the chunk is cut at the same successor; near max_states a chunk
is settled before each expansion so the bound is checked where that search checks it.
"""

from __future__ import annotations

import time
from array import array
from bisect import bisect_right
from collections.abc import Callable, Hashable

import numpy as np

from infrastructure.gc_pause import cyclic_gc_paused

from .engine import (
    DEADLOCK,
    CheckResult,
    Progress,
    Trace,
    Violation,
    close_counts,
    record_witnesses,
    resident_memory_mb,
    split_properties,
)
from .fingerprints import FingerprintSet, collision_report, hash_function, spread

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
