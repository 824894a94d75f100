"""Shrinking helpers: one-step scenario simplifications and a bounded breadth-first search for the smallest violating run.

`simpler_scenarios` lists the ways a failing scenario can be made simpler (no network adversary, or
fewer of its faults; its first view dropped; honest or silent nodes instead of Byzantine ones,
fewer strategy parameters; no twin; fewer workload commands; an earlier GST; a reliable network
once no adversary decides the drops), for the fuzz shrinker's beam search, each judged by the
fuzz's own re-execution. A schedule moves to a simpler scenario by its events' roles
(`role_key`: a delivery by channel, message type and view, not by block id; `transplanted` plays
them on the new model), since a new leader schedule or workload renames every block. A twin pair
become one Byzantine node (`replaces_twin_pair`) carries no script; the shrinker then also tries
its explicit leader schedule cut short (`shorter_leader_schedules`).

A schedule's size is what its replay executes (`Candidate.size`): a safety schedule's events; a
liveness schedule's scripted prefix (the stem) plus the synchronous continuation the replay
regenerates from it (the loop). Candidates rank by size, then by the length of the script.

`shortest_schedule` searches the states reachable from the model's initial state breadth-first,
over every enabled event (`any_event`) or only over the events of a given schedule, matched by a
`content_key` that survives re-ordering (a delivery of the same message between the same nodes, the
timeout of the same node in the same view, a client submission, the same Byzantine action).
Breadth-first order makes the first violating sequence found the shortest one within that set.

Safety: the goal is a step whose first violated property is the schedule's, or one of a set of
them (a state that violates another property, or where the run would already have been judged
live, is not expanded).
Liveness: the verdict is the fuzz's own (the synchronous continuation stalls), so every BFS state is
judged by the caller's `judge` on its path, in order of depth, and the smallest result is kept; the
search stops once the depth reaches its size (a prefix of depth d replays at least d events).

Deterministic: states and events are visited in the model's own order; the budgets (states, liveness
judgements, seconds) only stop the search early, and the best schedule found so far is returned (or
None, and the caller keeps its delta-debugged one). Every schedule returned has been confirmed by
`judge`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection, Hashable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

from hotstuff_spec import SAFETY, Deliver, Drop, FireTimeout, SystemModel, SystemState, violations
from hotstuff_spec.safety_rules import byzantine_quorum
from hotstuff_spec.system import Outcome, event_key, message_key

from .network import message_view
from .scenario import NodeSpec, Scenario

SIMPLE_FAULTS = (("drop_rate", 0.0), ("delay_rate", 0.0), ("early_timeouts", False), ("timers", None))


def simpler_scenarios(scenario: Scenario) -> Iterator[tuple[str, Scenario]]:
    """One-step simplifications of `scenario`, each with a stable description, simplest first:
    no network adversary (or, with none, a reliable network instead of a lossy one), then one fault fewer (a rate or early timeouts off, no timer restriction,
    one view's partition healed, GST one view earlier); per Byzantine node honest, silent, or one
    strategy parameter back to its default; a twin removed; the last workload command removed."""
    adversary = scenario.adversary
    if adversary:
        yield "no network adversary", replace(scenario, adversary=None)
    elif scenario.network.get("lossy"):
        # without an adversary to say which, a lossy network may drop any message (and the
        # synchronous driver drops every one it may)
        yield "reliable network", replace(scenario, network={**scenario.network, "lossy": False})
    if adversary:
        params = dict(adversary.get("params") or {})

        def faults(**changes) -> Scenario:
            return replace(scenario, adversary={**adversary, "params": {**params, **changes}})

        for name, plain in SIMPLE_FAULTS:
            if params.get(name, plain) != plain:
                yield f"{name}={plain}", faults(**{name: plain})
        partitions = list(params.get("partitions") or ())
        for view, labels in enumerate(partitions, 1):
            if labels is not None:
                yield f"no partition in view {view}", faults(partitions=partitions[:view - 1] + [None] + partitions[view:])
        gst = params.get("gst")
        if isinstance(gst, int) and gst > 1:
            yield f"gst={gst - 1}", faults(gst=gst - 1)
    earlier = _one_view_earlier(scenario)
    if earlier is not None:
        yield "view 1 dropped", earlier
    nodes = list(scenario.nodes)
    for index, node in enumerate(nodes):
        if index >= scenario.n and not (adversary or {}).get("params", {}).get("timers"):
            yield f"no twin of {node.identity}", _without_node(scenario, index)
            if nodes[node.identity].strategy == "honest":
                # one node fewer: a Byzantine replica that equivocates when it leads, as its twin pair could
                equivocating = NodeSpec(node.identity, "equivocating-leader")
                single = _without_node(scenario, index)
                yield f"twin of {node.identity} as an equivocating leader", replace(
                    single, nodes=single.nodes[:node.identity] + (equivocating,) + single.nodes[node.identity + 1:])
        if node.strategy == "honest":
            continue
        yield f"node {index} honest", replace(scenario, nodes=tuple(nodes[:index] + [NodeSpec(node.identity)] + nodes[index + 1:]))
        if node.strategy != "silent":
            yield f"node {index} silent", replace(scenario, nodes=tuple(nodes[:index] + [NodeSpec(node.identity, "silent")] + nodes[index + 1:]))
        for key in sorted(node.params):
            simpler = NodeSpec(node.identity, node.strategy, {k: v for k, v in node.params.items() if k != key})
            yield f"node {index} default {key}", replace(scenario, nodes=tuple(nodes[:index] + [simpler] + nodes[index + 1:]))
    if scenario.workload:
        yield f"workload of {len(scenario.workload) - 1}", replace(scenario, workload=scenario.workload[:-1])


def replaces_twin_pair(before: Scenario, after: Scenario) -> bool:
    """Did `after` turn a twin pair of `before` into one Byzantine node? Its messages are then the
    strategy's own, which no script of the pair's carries over."""
    return (len(after.nodes) < len(before.nodes)
            and any(node.strategy != "honest" and before.nodes[node.identity].strategy == "honest" for node in after.nodes))


def shorter_leader_schedules(scenario: Scenario, views: int) -> Iterator[tuple[str, Scenario]]:
    """The explicit leader schedule cut after view k (round-robin from view k + 1), for every k
    below `views` + 1 whose cut changes a leader of views 1..`views` + 1 (views past a schedule's
    reach do not matter to it), the longest cut first: a Byzantine leader that leads fewer views."""
    leaders, config = scenario.leaders, scenario.config()
    reach = min(len(leaders), views + 1)
    for k in range(reach - 1, -1, -1):
        cut = replace(scenario, leaders=tuple(leaders[:k]))
        shorter = cut.config()
        if any(shorter.leader(view) != config.leader(view) for view in range(k + 1, reach + 1)):
            yield (f"leaders of views 1-{k} only" if k > 1 else "leaders of view 1 only" if k else "round-robin leaders"), cut


def _one_view_earlier(scenario: Scenario) -> Scenario | None:
    """The scenario with its first view cut: view v + 1's leader, partition and timers become view
    v's, GST one view earlier. None when view 1 has nothing to cut (round-robin leaders and no
    per-view adversary: dropping it would only rename the replicas)."""
    if not scenario.leaders:
        return None
    adversary = scenario.adversary
    if adversary:
        params = dict(adversary.get("params") or {})
        if params.get("partitions"):
            params["partitions"] = list(params["partitions"])[1:]
        if params.get("timers") is not None:
            params["timers"] = [[node, view - 1] for node, view in params["timers"] if view > 1]
        if isinstance(params.get("gst"), int) and params["gst"] > 1:
            params["gst"] -= 1
        adversary = {**adversary, "params": params}
    return replace(scenario, leaders=tuple(scenario.leaders[1:]), adversary=adversary)


def _without_node(scenario: Scenario, index: int) -> Scenario:
    """The scenario without node `index` (a twin, after every replica's node), its label dropped
    from every partition."""
    nodes = scenario.nodes[:index] + scenario.nodes[index + 1:]
    adversary = scenario.adversary
    if adversary and (adversary.get("params") or {}).get("partitions"):
        params = dict(adversary["params"])
        params["partitions"] = [None if labels is None else list(labels[:index]) + list(labels[index + 1:])
                                for labels in params["partitions"]]
        adversary = {**adversary, "params": params}
    return replace(scenario, nodes=nodes, adversary=adversary)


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


def role_key(model: SystemModel, state: SystemState, event, shift: int = 0, node=None) -> Hashable | None:
    """What an event does with its blocks unnamed, so that it survives a scenario change that
    renames them (a shorter workload, a new leader schedule): a delivery or drop by its channel,
    message type and view, a timeout by its node and view, others by `event_key`. Views move
    `shift` earlier (the scenario lost its first `shift` views) and nodes are renamed by `node`
    (a twin's events become its replica's when the twin is gone); None for an event of a lost view."""
    rename = node or (lambda index: index)
    if isinstance(event, (Deliver, Drop)):
        envelope = event.envelope
        view = message_view(envelope.message) - shift
        if view < 1 and shift:
            return None
        return (type(event).__name__, rename(envelope.dst), rename(envelope.src), type(envelope.message).__name__, view)
    if isinstance(event, FireTimeout):
        view = model.behaviours[event.node].timer_view(state.nodes[event.node])
        if view is not None and view - shift < 1 and shift:
            return None
        return ("timeout", rename(event.node), None if view is None else view - shift)
    return event_key(event)


def roles_of(model: SystemModel, events: Sequence, shift: int = 0, node=None) -> list:
    """The `role_key` of every event of a run of `model` (views shifted, nodes renamed), those of
    lost views left out."""
    state, roles = model.initial_state(), []
    for event in events:
        role = role_key(model, state, event, shift, node)
        if role is not None:
            roles.append(role)
        state, _ = model.apply(state, event)
    return roles


def transplanted(model: SystemModel, roles: Sequence) -> list:
    """Event keys of a run of `model` that plays `roles` in order: each the first enabled event
    with that role that changes the state, a role no event plays skipped."""
    state, keys = model.initial_state(), []
    for role in roles:
        for event in model.enabled_events(state):
            if role_key(model, state, event) == role:
                after, outcome = model.apply(state, event)
                if outcome.changed:
                    keys.append(event_key(event))
                    state = after
                    break
    return keys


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


class Candidate(NamedTuple):
    """A schedule the caller's re-execution confirmed: its event keys, its size (the events its
    replay executes: a safety schedule's own; a liveness prefix's plus the continuation) and the
    property it violates."""

    keys: list
    size: int
    verdict: str = ""

    @property
    def rank(self) -> tuple[int, int]:
        """Smaller is better: fewer events replayed, then a shorter script."""
        return self.size, len(self.keys)


@dataclass
class Search:
    """What `shortest_schedule` found: the schedule (None: nothing shorter than the input), the
    states it visited, the liveness judgements it made, and whether it covered every state it
    could reach below its bound (so no shorter schedule over these events exists) or a budget
    stopped it first."""

    schedule: Candidate | None
    states: int
    judgements: int
    complete: bool


def shortest_schedule(model: SystemModel, schedule: Sequence, verdict: str | Collection[str], judge: Callable[[list], Candidate | None],
                      live: Callable[[SystemState], bool], liveness: bool, size: int | None = None, max_states: int = 20000,
                      max_judgements: int = 400, deadline: float | None = None, any_event: bool = False) -> Search:
    """The smallest schedule, from the model's initial state over events whose `content_key` some
    event of `schedule` has (over every enabled event with `any_event`), that `judge` (the caller's
    re-execution: the Candidate it would keep when the verdict is `verdict`, else None) confirms
    and that ranks before `schedule` (of `size` events replayed, by default its length), as
    `Search.schedule`; None when there is none or the budgets ran out first.

    `live(state)`: the run would be judged live there (such states are not expanded). `liveness`:
    the verdict is a liveness one, judged at every state (at most `max_judgements` times; a prefix
    of depth d replays at least d events, so the search stops at the best size); otherwise the
    goal is a step whose first violated safety property is `verdict` (or one of them)."""
    wanted = {verdict} if isinstance(verdict, str) else set(verdict)
    check = _SafetyCheck(model)
    allowed = set()
    state = model.initial_state()
    for event in () if any_event else schedule:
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

    best: Candidate | None = None
    rank = (len(schedule) if size is None else size, len(schedule))  # a result must rank before this
    judgements = 0

    def stopped() -> Search:
        return Search(best, len(parents), judgements, False)

    frontier = [initial] if not live(initial) else []
    depth = 0
    while frontier and depth < rank[0]:
        if liveness:
            for state in frontier:
                if judgements >= max_judgements or (deadline is not None and time.monotonic() > deadline):
                    return stopped()
                judgements += 1
                found = judge([event_key(e) for e in path_to(state)])
                if found is not None and found.rank < rank:
                    best, rank = found, found.rank
                    if depth >= rank[0]:
                        return Search(best, len(parents), judgements, True)
        if depth + 1 >= rank[0]:
            break  # the next level's schedules are no smaller than the bound
        following = []
        for state in frontier:
            if deadline is not None and time.monotonic() > deadline:
                return stopped()
            for event in model.enabled_events(state):
                if not any_event and content_key(model, state, event) not in allowed:
                    continue
                after, outcome = model.apply(state, event)
                if after in parents or after == state:
                    continue  # seen, or a no-op (a replay skips those)
                broken = check(state, after, outcome)
                if broken is not None:
                    if not liveness and broken in wanted:
                        found = judge([event_key(e) for e in path_to(state) + [event]])
                        if found is not None and found.rank < rank:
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

