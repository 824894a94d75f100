"""The HotStuff model for the engine: a Scenario's very own SystemModel, plus bounds and GST."""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial

import adversaries.network  # noqa: F401  (registers the network adversaries schedules may name)
import adversaries.strategies  # noqa: F401  (registers the Byzantine strategies, even when `adversaries` is a namespace import)
from adversaries.interning import Interner
from adversaries.registry import NETWORK_ADVERSARIES
from adversaries.scenario import Scenario, Schedule
from hotstuff_spec.errors import InvalidMessage
from hotstuff_spec.properties import (
    ALL_PROPERTIES,
    EACH_HONEST_NODE,
    EVERY_HONEST_COMMITS,
    HONEST_NODES_AND_SUBMITTED,
    READS,
    SAFETY,
    SIGNATURES,
    SOME_BLOCK_COMMITTED,
)
from hotstuff_spec.properties import Property as SpecProperty
from hotstuff_spec.system import Deliver, Drop, FireTimeout, HonestReplica, Silent, SystemModel, SystemState, event_key

from .engine import CheckResult, Property, Violation, check
from .liveness import check_eventually


@dataclass(frozen=True)
class Bounds:
    """What keeps the search finite.

    max_view: states where an honest replica is beyond this view are reached and checked, but not
    expanded. max_in_flight: likewise for states with more messages in flight. max_depth and
    max_states cut the search (the result is then marked incomplete). byzantine_budget: how many
    faulty identities (Byzantine, silent or twinned) the scenario may have; None means f.
    """

    max_view: int = 2
    max_in_flight: int | None = None
    max_depth: int | None = None
    max_states: int | None = None
    byzantine_budget: int | None = None

    def to_json(self) -> dict:
        return {"max_view": self.max_view, "max_in_flight": self.max_in_flight, "max_depth": self.max_depth,
                "max_states": self.max_states, "byzantine_budget": self.byzantine_budget}


@dataclass(frozen=True, slots=True)
class GlobalStabilisation:
    """A network adversary for GST: before step `gst` the scenario's network semantics apply as
    configured (drops, timeouts at any moment); from step `gst` on, nothing is dropped and a timer
    fires only when no message is deliverable (delivery is reliable and faster than timeouts), and
    only at a replica in the lowest view (timers run at one rate, so the laggard's expires first;
    without this, one replica could time out view after view while the others stand still).

    horizon: a replica whose view exceeds it takes no further steps (no deliveries to it, no
    timer), so every run of a bounded model ends in a quiet state; liveness is judged there.
    Its state is the number of steps taken, saturating at `gst`.

    The horizon is absolute, so a quiet end there is a liveness counterexample only if enough
    synchronous views lie between GST and the horizon; early timeouts before GST eat into them
    (n=4, a silent replica, GST after 3 steps: the spec "fails" at horizon v8 because one replica
    timed out to v3 before GST, and passes at v10; see tests/model_check/test_liveness_horizon.py).
    Hence the liveness corpus takes GST at step 0 and puts the asynchrony into a Byzantine leader
    of an early view (explicit leaders), so the views from its last one to the horizon are the
    honest-leader window the spec is held to.

    dead_first: after GST, a delivery that is dead (a no-op at its receiver now and in every state
    the receiver can still reach: anything sent to a silent node, or at an honest replica what
    model_check/por.py calls stale) is admitted first and alone. This prunes interleavings only,
    like the partial-order reduction of por.py, and is exact for both the safety verdicts and
    EveryHonestCommits: a dead delivery changes nothing but the in-flight set; while pending it
    holds back every timer anyway (after GST a timer waits for all deliverable messages), and
    only its receiver freezing at the horizon disables it, which leaves the node states, hence
    every verdict, as they were. Each such step shrinks the in-flight set, so every cycle still
    passes a fully expanded state. Off for FIFO or duplicating networks (a dead message need not
    be deliverable there, or stays so).
    """

    gst: int = 0
    horizon: int | None = None
    dead_first: bool = False
    # (state, model, its first dead envelope) for the state last asked about: admits is asked once
    # per enabled event of one state. Holding the state keeps its id unique.
    _dead_memo: list = field(default_factory=lambda: [None, None, None], init=False, repr=False, compare=False)

    def initial(self, model: SystemModel) -> Hashable:
        return min(0, self.gst)

    def _frozen(self, model: SystemModel, state: SystemState, node: int) -> bool:
        if self.horizon is None:
            return False
        view = model.behaviours[node].timer_view(state.nodes[node])
        return view is not None and view > self.horizon

    def admits(self, model: SystemModel, state: SystemState, event: object) -> bool:
        if isinstance(event, (Deliver, Drop)) and self._frozen(model, state, event.envelope.dst):
            return False
        if isinstance(event, FireTimeout) and self._frozen(model, state, event.node):
            return False
        if state.adversary < self.gst:
            return True
        if isinstance(event, Drop):
            return False
        if self.dead_first:
            dead = self._first_dead(model, state)
            if dead is not None:
                return isinstance(event, Deliver) and event.envelope == dead
        if isinstance(event, FireTimeout):
            if any(not self._frozen(model, state, e.dst) for e in state.in_flight):
                return False
            views = [model.behaviours[i].timer_view(n) for i, n in enumerate(state.nodes)]
            live = [v for i, v in enumerate(views) if v is not None and not self._frozen(model, state, i)]
            return views[event.node] == min(live)
        return True

    def _first_dead(self, model: SystemModel, state: SystemState):
        """The dead envelope delivered first (lowest event key), or None; remembered for the
        state last asked about (see `_dead_memo`)."""
        memo = self._dead_memo
        if memo[0] is state and memo[1] is model:
            return memo[2]
        found = None
        if not (model.network.ordered or model.network.duplicating):
            best = None
            for envelope in state.in_flight:
                if self._frozen(model, state, envelope.dst):
                    continue
                behaviour = getattr(model.behaviours[envelope.dst], "inner", model.behaviours[envelope.dst])
                if isinstance(behaviour, Silent):
                    dead = True
                elif type(behaviour) is HonestReplica:
                    from .por import dead_at  # por.py builds on this module

                    dead = dead_at(model.config, model.rules, state.nodes[envelope.dst], model.identities[envelope.src],
                                   envelope.src, envelope.message)
                else:
                    dead = False  # a Byzantine strategy may react to anything
                if dead:
                    key = event_key(Deliver(envelope))
                    if best is None or key < best:
                        best, found = key, envelope
        memo[:] = [state, model, found]
        return found

    def advance(self, model: SystemModel, state: SystemState, event: object, after: SystemState) -> Hashable:
        return min(state.adversary + 1, self.gst)


NETWORK_ADVERSARIES.setdefault("gst", GlobalStabilisation)


class MemoizedBehaviour:
    """A behaviour whose `receive` and `act` results are remembered per (node state, event).

    Behaviours are pure functions of their state and the event (the system model's contract), and
    the same local step recurs in many global states (the other nodes differ), so remembering it
    is exact; a rejection (InvalidMessage) is remembered too and raised again. Returning the very
    same successor object each time also lets equal states share memory.
    """

    __slots__ = ("inner", "honest", "name", "_receive", "_act", "_intern")

    def __init__(self, inner, intern: Interner):
        self.inner = inner
        self._intern = intern
        self.honest = inner.honest
        self.name = inner.name
        self._receive: dict = {}
        self._act: dict = {}

    def init(self, config, rules, identity):
        return self.inner.init(config, rules, identity)

    def receive(self, config, rules, state, event):
        key = (self._intern(state), event)
        hit = self._receive.get(key)
        if hit is None:
            try:
                hit = self.inner.receive(config, rules, state, event)
            except InvalidMessage as error:
                hit = error
            self._receive[key] = hit
        if isinstance(hit, InvalidMessage):
            raise hit.with_traceback(None)
        return hit

    def choices(self, config, rules, state):
        return self.inner.choices(config, rules, state)

    def act(self, config, rules, state, choice):
        key = (self._intern(state), choice)
        hit = self._act.get(key)
        if hit is None:
            hit = self._act[key] = self.inner.act(config, rules, state, choice)
        return hit

    def timer_view(self, state):
        return self.inner.timer_view(state)


def engine_property(prop: SpecProperty, check: Callable[..., str | None], project: Callable | None = None) -> Property:
    """The spec's property `prop` read by the engine, `check(*states)` being its full check on
    the model's states (the reason is recomputed only on failure). With `project`, which maps a
    state to the part `prop.reads`, a verdict is remembered per part; a transition property read
    EACH_HONEST_NODE holds on a step that changed no honest node. Tests check the remembered
    verdicts against direct evaluation."""
    verdicts: dict = {}
    if prop.over == "transition":
        def condition(before, after) -> bool:
            return check(before, after) is None

        if project is not None:
            holds_on_step, each_node = condition, prop.reads == EACH_HONEST_NODE

            def condition(before, after) -> bool:
                key = (project(before), project(after))
                if each_node and key[0] == key[1]:
                    return True  # no honest node changed: the step compares each node with itself
                verdict = verdicts.get(key)
                if verdict is None:
                    verdict = verdicts[key] = holds_on_step(before, after)
                return verdict

        return Property(prop.name, prop.expectation, condition, "transition", lambda a, b: check(a, b) or "")

    def condition(state) -> bool:
        return check(state) is None

    if project is not None:
        holds_in = condition

        def condition(state) -> bool:
            key = project(state)
            verdict = verdicts.get(key)
            if verdict is None:
                verdict = verdicts[key] = holds_in(state)
            return verdict

    return Property(prop.name, prop.expectation, condition, "state", lambda s: check(s) or "")


def _part_read(system: SystemModel, reads: str | None, intern: Interner | None):
    """state -> the part of it a property `reads` (interned node states), or None: not remembered
    by part (no memo, or a property that does not say what it reads)."""
    honest = system.honest_nodes
    if intern is None or reads not in READS:
        return None
    if reads == SIGNATURES:
        return lambda state: state.signatures
    if reads == HONEST_NODES_AND_SUBMITTED:
        return lambda state: (tuple([intern(state.nodes[i]) for i in honest]), state.submitted)
    return lambda state: tuple([intern(state.nodes[i]) for i in honest])  # HONEST_NODES, EACH_HONEST_NODE


class HotStuffModel:
    """Engine adapter over `scenario.model()`: actions are `enabled_events`, the successor is
    `apply` (no copy of the protocol lives here)."""

    def __init__(self, scenario: Scenario, bounds: Bounds = Bounds(), properties: Sequence[SpecProperty] | None = None,
                 memoize: bool = True):
        self.scenario = scenario
        self.bounds = bounds
        self.system = scenario.model()
        self.intern = Interner() if memoize else None
        if memoize:  # the same SystemModel, its behaviours remembering their (pure) steps
            self.system = replace(self.system, behaviours=tuple(MemoizedBehaviour(b, self.intern) for b in self.system.behaviours))
        budget = scenario.f if bounds.byzantine_budget is None else bounds.byzantine_budget
        faulty = len(self.system.faulty_identities)
        if faulty > budget:
            raise ValueError(f"scenario has {faulty} faulty identities, over the Byzantine budget of {budget}")
        chosen = tuple(SAFETY) + (SOME_BLOCK_COMMITTED,) if properties is None else tuple(properties)
        self.spec_properties = chosen
        self._properties = [engine_property(p, partial(p.check, self.system), _part_read(self.system, p.reads, self.intern))
                            for p in chosen]
        # Views bound every node with a view timer (honest replicas, twins, strategies with an honest core).
        self._timer_view = tuple(b.timer_view for b in self.system.behaviours)

    def initial_states(self):
        return [self.system.initial_state()]

    def actions(self, state: SystemState):
        return self.system.enabled_events(state)

    def next_state(self, state: SystemState, action) -> SystemState:
        return self.system.apply(state, action)[0]

    def properties(self):
        return self._properties

    def fingerprint(self, state: SystemState) -> Hashable:
        """Exact: node states by their interned numbers, the rest of the state as it is."""
        if self.intern is None:
            return state
        intern = self.intern
        return (tuple([intern(node) for node in state.nodes]), state.in_flight, state.signatures, state.submitted,
                state.sent, state.adversary)

    def end_kind(self, state: SystemState) -> str:
        return quiet_end_kind(self.system, state)

    def within_bounds(self, state: SystemState) -> bool:
        max_view = self.bounds.max_view
        for timer_view, node_state in zip(self._timer_view, state.nodes):
            view = timer_view(node_state)
            if view is not None and view > max_view:
                return False
        limit = self.bounds.max_in_flight
        return limit is None or len(state.in_flight) <= limit


def quiet_end_kind(system: SystemModel, state: SystemState) -> str:
    """Why nothing is enabled in `state`: the GST adversary's view horizon, or a true deadlock."""
    horizon = getattr(system.adversary, "horizon", None)
    if horizon is not None:
        views = [b.timer_view(node) for b, node in zip(system.behaviours, state.nodes)]
        if any(v is not None and v > horizon for v in views):
            return f"quiet end at the view horizon v{horizon} (no honest progress before it)"
    return "deadlock"


def spec_property(name: str) -> SpecProperty:
    for prop in ALL_PROPERTIES:
        if prop.name == name:
            return prop
    raise KeyError(f"unknown property {name!r}; known: {', '.join(p.name for p in ALL_PROPERTIES)}")


@dataclass
class HotStuffReport:
    """The outcome of checking one scenario: the engine's result plus the schedule of a failure."""

    scenario: Scenario
    bounds: Bounds
    result: CheckResult
    violation: Violation | None
    liveness: bool
    schedule: Schedule | None = None

    @property
    def ok(self) -> bool:
        return self.violation is None

    def to_json(self) -> dict:
        violation = self.violation
        return {
            "result": "ok" if self.ok else "violation",
            "property": None if violation is None else violation.property.name,
            "reason": None if violation is None else violation.reason,
            "distinct_states": self.result.distinct_states,
            "transitions": self.result.transitions,
            "boundary_states": self.result.boundary_states,
            "max_depth": self.result.max_depth,
            "complete": self.result.complete,
            "stopped": self.result.stopped,
            "seconds": round(self.result.seconds, 3),
            "states_per_second": round(self.result.states_per_second) if self.result.seconds > 0 else None,
            "trace_length": None if violation is None else len(violation.trace),
            "lasso_start": None if violation is None else violation.trace.lasso_start,
            "witnesses": {name: (None if trace is None else len(trace)) for name, trace in self.result.witnesses.items()},
            "pruned": dict(self.result.pruned),
            "bounds": self.bounds.to_json(),
            "liveness": self.liveness,
            "scenario": self.scenario.to_json(),
        }


def liveness_scenario(scenario: Scenario, horizon: int, gst: int = 0, dead_first: bool = False) -> Scenario:
    """The scenario with the GST adversary and a view horizon (what liveness is judged under);
    `dead_first` turns on its dead-deliveries-first reduction (see GlobalStabilisation)."""
    params = {"gst": gst, "horizon": horizon} | ({"dead_first": True} if dead_first else {})
    return replace(scenario, adversary={"name": "gst", "params": params})


def check_hotstuff(
    scenario: Scenario,
    bounds: Bounds = Bounds(),
    liveness: bool = False,
    strategy: str = "bfs",
    quiet: bool = True,
    properties: Sequence[SpecProperty] | None = None,
    symmetry: bool = False,
    observe: Callable[[SystemState], Hashable] | None = None,
    cluster=None,
    packed: bool = True,
    por: bool = False,
    max_memory_mb: float | None = None,
) -> HotStuffReport:
    """Check the safety properties (and, with `liveness`, EveryHonestCommits on fair lassos) of
    `scenario` within `bounds`; a failure comes with its replayable schedule. `observe(state)`
    over the visited states is collected in `report.result.outcomes` (what an audit compares); it
    is given a SystemState, or on packed states a read-only stand-in with the same attributes.
    `cluster` (a DaskExecutor or distributed.Client) runs the BFS partitioned across its workers,
    with the same result; liveness, DFS and symmetry reduction need the single-process engine.
    `packed` explores packed states (model_check/packed.py: same states, same verdicts, several
    times faster); the object model is used for FIFO networks, on a cluster, or with packed=False.
    `por` adds the partial-order reduction of model_check/por.py (safety only, packed states).
    `max_memory_mb` stops the search, incomplete, when the process's resident memory passes it."""
    chosen = tuple(properties) if properties is not None else tuple(SAFETY) + (SOME_BLOCK_COMMITTED,)
    if liveness and EVERY_HONEST_COMMITS not in chosen:
        chosen += (EVERY_HONEST_COMMITS,)
    from .packed import PackedHotStuffModel, packable, packed_twin_symmetry

    packed = packed and cluster is None and packable(scenario)
    model = PackedHotStuffModel(scenario, bounds, chosen) if packed else HotStuffModel(scenario, bounds, chosen)
    canonical = None
    if symmetry:
        from .reductions import twin_symmetry

        canonical = packed_twin_symmetry(model) if packed else twin_symmetry(model.system, model.intern, scenario.adversary)
    reduction = None
    if por:
        if liveness:
            raise ValueError("the partial-order reduction keeps safety verdicts only: drop --liveness or --reduce por")
        if not packed:
            raise ValueError("the partial-order reduction needs packed states (not FIFO networks, not a Dask cluster)")
        from .por import dead_delivery_reduction

        reduction = dead_delivery_reduction(model)
    if observe is not None and packed:
        observe_system = observe

        def observe(state):  # the observer reads a lazily decoded view (usually just the nodes)
            return observe_system(model.view(state))
    if cluster is not None:
        if liveness or strategy != "bfs" or symmetry:
            raise ValueError("a Dask cluster runs the BFS safety check only: drop --liveness, --strategy dfs and --reduce symmetry")
        from .distributed import distributed_check

        result = distributed_check(model, cluster, max_depth=bounds.max_depth, max_states=bounds.max_states, quiet=quiet,
                                   observe=observe)
    else:
        result = check(model, strategy=strategy, max_depth=bounds.max_depth, max_states=bounds.max_states,
                       record_graph=liveness, quiet=quiet, canonical=canonical, observe=observe, reduction=reduction,
                       max_memory_mb=max_memory_mb)
    violation = result.violations[0] if result.violations else None
    if violation is None and liveness and result.complete:
        eventual = next(p for p in model.properties() if p.name == EVERY_HONEST_COMMITS.name)
        violation = check_eventually(model, result, eventual)
    if packed:  # what the search returned, back in the spec's objects
        result.violations = [model.decode_violation(v) for v in result.violations]
        result.witnesses = {name: None if t is None else model.decode_trace(t) for name, t in result.witnesses.items()}
        violation = None if violation is None else model.decode_violation(violation)
    report = HotStuffReport(scenario, bounds, result, violation, liveness)
    if violation is not None:
        if symmetry:  # the reduced trace may jump between twins; re-derive a concrete one
            full = check_hotstuff(scenario, bounds, liveness, strategy, True, properties, symmetry=False, packed=packed,
                                  por=por)
            violation = full.violation
            report.violation = violation
        report.schedule = schedule_of(scenario, violation)
    return report


def schedule_of(scenario: Scenario, violation: Violation) -> Schedule:
    trace = violation.trace
    lasso = trace.lasso_start
    expect = {"property": violation.property.name, "step": len(trace) - 1 if lasso is None else None,
              "reason": violation.reason}
    return Schedule.from_trace(scenario, list(trace.actions), expect, lasso_start=lasso,
                               origin={"tool": "model_check", "search": "bfs"})
