"""Shrinking to near-minimal: a breadth-first search over the events of a delta-debugged schedule.

Delta debugging only removes events, so it keeps the order the run happened in and often stops at a
local minimum (an event that cannot go alone, but could with a reordering). `shortest_schedule`
searches the states reachable from the plan's initial state using only the events the
delta-debugged schedule used, matched by a `content_key` that survives re-ordering (a delivery of
the same message between the same nodes, the timeout of the same node in the same view, a client
submission, the same Byzantine action), so messages sent as a consequence of kept events in
another order still count. Breadth-first order makes the first violating sequence found the
shortest one within that set.

Safety: the goal is a step whose first violated property is the schedule's (a state that violates
another property, or where the run would already have been judged live, is not expanded).
Liveness: the verdict is the fuzz's own (the synchronous continuation stalls), so every BFS state is
judged by `execute_plan` on its path, in order of depth, and the shortest whole run (path plus
continuation) is kept; the search stops once the depth reaches it.

Deterministic: states and events are visited in the model's own order; the budgets (states, liveness
judgements, seconds) only stop the search early, and the best schedule found so far is returned (or
None, and the caller keeps its delta-debugged one). Every schedule returned has been re-executed by
`execute_plan` with the same verdict.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass

from hotstuff_spec import SAFETY, Deliver, Drop, FireTimeout, SystemModel, SystemState, violations
from hotstuff_spec.safety_rules import byzantine_quorum
from hotstuff_spec.system import Outcome, event_key, message_key


def content_key(model: SystemModel, state: SystemState, event) -> Hashable:
    """What an event is, independent of when it happens: deliveries and drops by their message and
    channel (not by sequence number), a timeout by its node and the view it ends; others by
    `event_key` (a client submission, a Byzantine node's action)."""
    if isinstance(event, (Deliver, Drop)):
        envelope = event.envelope
        return (type(event).__name__, envelope.dst, envelope.src, message_key(envelope.message))
    if isinstance(event, FireTimeout):
        return ("timeout", event.node, model.behaviours[event.node].timer_view(state.nodes[event.node]))
    return event_key(event)


class _SafetyCheck:
    """The first violated SAFETY property of a step, stateless (BFS states have many histories):
    `violations()` is consulted only for a step that could make a property false, the same
    changes `fastcheck.Judge` watches (without its path-dependent ledger)."""

    def __init__(self, model: SystemModel) -> None:
        self.model = model
        self.honest = frozenset(model.honest_nodes)
        self.quorum = byzantine_quorum(model.config.n, model.config.f)

    def __call__(self, before: SystemState, after: SystemState, outcome: Outcome) -> str | None:
        if not self._suspect(before, after, outcome):
            return None
        found = violations(self.model, after, before, SAFETY)
        return found[0][0].name if found else None

    def _suspect(self, before: SystemState, after: SystemState, outcome: Outcome) -> bool:
        if after.signatures is not before.signatures and len(after.signatures) != len(before.signatures):
            return True
        node = outcome.node
        if node is None or node not in self.honest or after.nodes[node] is before.nodes[node]:
            return False
        old, new = before.nodes[node], after.nodes[node]
        qc = new.qc_high
        return (new.committed is not old.committed or new.locked.view < old.locked.view
                or (qc is not old.qc_high and qc.view > 0 and len(set(qc.voters)) < self.quorum))


@dataclass
class Search:
    """What `shortest_schedule` found: the schedule (None: nothing shorter than the input), the
    states it visited, the liveness judgements it made, and whether it covered every state it
    could reach below its bound (so no shorter schedule over these events exists) or a budget
    stopped it first."""

    schedule: list | None
    states: int
    judgements: int
    complete: bool


def shortest_schedule(model: SystemModel, schedule: Sequence, verdict: str, judge: Callable[[list], list | None],
                      live: Callable[[SystemState], bool], liveness: bool, max_states: int = 20000,
                      max_judgements: int = 400, deadline: float | None = None) -> Search:
    """The shortest event list, from the model's initial state over events whose `content_key`
    some event of `schedule` has, that `judge` (the caller's re-execution: the events it
    applied when the verdict is `verdict`, else None) confirms and that is shorter than
    `schedule`, as `Search.schedule`; None when there is none or the budgets ran out first.

    `live(state)`: the run would be judged live there (such states are not expanded). `liveness`:
    the verdict is a liveness one, judged at every state (at most `max_judgements` times);
    otherwise the goal is a step whose first violated safety property is `verdict`."""
    check = _SafetyCheck(model)
    allowed = set()
    state = model.initial_state()
    for event in schedule:
        allowed.add(content_key(model, state, event))
        state, _ = model.apply(state, event)

    initial = model.initial_state()
    parents: dict[SystemState, tuple[SystemState, object] | None] = {initial: None}

    def path_to(state: SystemState) -> list:
        events = []
        while parents[state] is not None:
            state, event = parents[state]
            events.append(event)
        return events[::-1]

    best: list | None = None
    bound = len(schedule)  # a result must be shorter than this
    judgements = 0

    def stopped() -> Search:
        return Search(best, len(parents), judgements, False)

    frontier = [initial] if not live(initial) else []
    depth = 0
    while frontier and depth < bound:
        if liveness:
            for state in frontier:
                if judgements >= max_judgements or (deadline is not None and time.monotonic() > deadline):
                    return stopped()
                judgements += 1
                found = judge([event_key(e) for e in path_to(state)])
                if found is not None and len(found) < bound:
                    best, bound = found, len(found)
                    if depth >= bound:
                        return Search(best, len(parents), judgements, True)
        if depth + 1 >= bound:
            break  # the next level's schedules are no shorter than the bound
        following = []
        for state in frontier:
            if deadline is not None and time.monotonic() > deadline:
                return stopped()
            for event in model.enabled_events(state):
                if content_key(model, state, event) not in allowed:
                    continue
                after, outcome = model.apply(state, event)
                if after in parents or after == state:
                    continue  # seen, or a no-op (a replay skips those)
                broken = check(state, after, outcome)
                if broken is not None:
                    if not liveness and broken == verdict:
                        found = judge([event_key(e) for e in path_to(state) + [event]])
                        if found is not None and len(found) < bound:
                            return Search(found, len(parents), judgements, True)  # breadth-first: the shortest
                    continue  # a violating state is where a run ends
                parents[after] = (state, event)
                if len(parents) > max_states:
                    return stopped()
                if not live(after):
                    following.append(after)
        frontier = following
        depth += 1
    return Search(best, len(parents), judgements, True)
