"""The HotStuff model for the engine: a Scenario's very own SystemModel, its bounds and its properties.

`model_check/checking.py` checks it (`check_hotstuff`); the GST adversary that liveness is judged
under lives with the other network adversaries, in `adversaries/gst.py`.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, replace
from functools import partial

from adversaries.gst import GlobalStabilisation  # noqa: F401  (re-exported: it was defined here)
from adversaries.scenario import Scenario
from hotstuff_spec.errors import InvalidMessage
from hotstuff_spec.properties import (
    ALL_PROPERTIES,
    EACH_HONEST_NODE,
    HONEST_NODES_AND_ADVERSARY,
    HONEST_NODES_AND_SUBMITTED,
    READS,
    SAFETY,
    SIGNATURES,
    SOME_BLOCK_COMMITTED,
)
from hotstuff_spec.properties import Property as SpecProperty
from hotstuff_spec.system import SystemModel, SystemState
from infrastructure.errors import InputError
from infrastructure.interning import Interner

from .engine import Property


class BoundsError(InputError):
    """A scenario the bounds do not admit (more faulty identities than the Byzantine budget)."""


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
    if reads == HONEST_NODES_AND_ADVERSARY:
        return lambda state: (tuple([intern(state.nodes[i]) for i in honest]), state.adversary)
    return lambda state: tuple([intern(state.nodes[i]) for i in honest])  # HONEST_NODES, EACH_HONEST_NODE


class HotStuffModel:
    """Engine adapter over `scenario.model()`: actions are `enabled_events`, the successor is
    `apply` (no copy of the protocol lives here)."""

    portable_states = False  # `fingerprint` numbers node states per process: model_check/parallel.py runs it in one process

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
            raise BoundsError(f"scenario has {faulty} faulty identities, over the Byzantine budget of {budget}")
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
    last = system.adversary.last_view(state.adversary) if getattr(system.adversary, "horizon", None) is not None else None
    if last is not None:
        views = [b.timer_view(node) for b, node in zip(system.behaviours, state.nodes)]
        if any(v is not None and v > last for v in views):
            return f"quiet end at the view horizon v{last} (no honest progress before it)"
    return "deadlock"


def spec_property(name: str) -> SpecProperty:
    for prop in ALL_PROPERTIES:
        if prop.name == name:
            return prop
    raise KeyError(f"unknown property {name!r}; known: {', '.join(p.name for p in ALL_PROPERTIES)}")



def liveness_scenario(scenario: Scenario, horizon: int, gst: int = 0, dead_first: bool = False) -> Scenario:
    """The scenario with the GST adversary and a view horizon (what liveness is judged under);
    `dead_first` turns on its dead-deliveries-first reduction (see GlobalStabilisation)."""
    params = {"gst": gst, "horizon": horizon} | ({"dead_first": True} if dead_first else {})
    return replace(scenario, adversary={"name": "gst", "params": params})
