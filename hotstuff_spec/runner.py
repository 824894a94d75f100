"""Deterministic drivers for the system model: run a schedule policy and record the trace."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from .properties import SAFETY, Property, violations
from .system import ClientSubmit, Deliver, FireTimeout, Outcome, SystemEvent, SystemModel, SystemState, event_key
from .types import message_view

Policy = Callable[[SystemModel, SystemState, Sequence[SystemEvent]], SystemEvent]


def _priority(model: SystemModel, state: SystemState, event: SystemEvent) -> tuple[int, int]:
    if isinstance(event, ClientSubmit):
        return (0, 0)  # clients first: their commands are pending before the next proposal
    if isinstance(event, Deliver):
        return (1, message_view(event.envelope.message) or 0)
    if isinstance(event, FireTimeout):  # only once no message is in flight; laggards first
        return (2, model.behaviours[event.node].timer_view(state.nodes[event.node]) or 0)
    return (3, 0)


def lowest_view_first_key(model: SystemModel, state: SystemState, event: SystemEvent) -> tuple:
    """The order of `lowest_view_first`: the least key goes first."""
    return (_priority(model, state, event), event_key(event))


def lowest_view_first(model: SystemModel, state: SystemState, events: Sequence[SystemEvent]) -> SystemEvent:
    """Synchronous-network policy: submissions first, then the message of the lowest view (ties
    by the deterministic event order), and timeouts, lowest view first, only when all is quiet."""
    return min(events, key=lambda e: lowest_view_first_key(model, state, e))


@dataclass
class Trace:
    """A run: the events applied, their outcomes, the final state, and the first violation."""

    initial: SystemState
    final: SystemState
    events: list[SystemEvent] = field(default_factory=list)
    outcomes: list[Outcome] = field(default_factory=list)
    violation: tuple[Property, str, int] | None = None  # (property, reason, step index)
    states: list[SystemState] = field(default_factory=list)  # after each step, if recorded

    def commits(self, node: int) -> list:
        return list(self.final.nodes[node].committed)


def run(
    model: SystemModel,
    policy: Policy = lowest_view_first,
    max_steps: int = 1000,
    until: Callable[[SystemState], bool] | None = None,
    properties: Sequence[Property] = SAFETY,
    state: SystemState | None = None,
    record_states: bool = False,
) -> Trace:
    """Apply `policy`'s choice until no event is enabled, `until(state)`, a safety violation, or
    `max_steps`; every `always` property is checked after each step."""
    state = model.initial_state() if state is None else state
    trace = Trace(initial=state, final=state)
    for index in range(max_steps):
        events = model.enabled_events(state)
        if not events or (until is not None and until(state)):
            break
        event = policy(model, state, events)
        after, outcome = model.apply(state, event)
        trace.events.append(event)
        trace.outcomes.append(outcome)
        if record_states:
            trace.states.append(after)
        found = violations(model, after, state, properties)
        state = after
        if found:
            prop, reason = found[0]
            trace.violation = (prop, reason, index)
            break
    trace.final = state
    return trace
