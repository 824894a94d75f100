"""A readable trace for any model: each state shown by field, and after the first only what changed, marked `*`.

A state's fields come from the model's `decode(state)` when it has one, else from the state:
a dataclass's fields, a NamedTuple's names, a dict's keys, a tuple's positions, or the whole
value. A field that is a string prints as it is; other values print with sets sorted, so the text does not depend on PYTHONHASHSEED. Actions
print through the model's `decode_action` when it has one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from .engine import Trace


def show(value: object) -> str:
    """A value's text with set elements sorted by their text (a set's order varies between runs)."""
    if isinstance(value, (set, frozenset)):
        inner = ", ".join(sorted(show(v) for v in value))
        return "{" + inner + "}" if value else "{}"
    if isinstance(value, tuple) and not hasattr(value, "_fields"):
        inner = ", ".join(show(v) for v in value)
        return f"({inner},)" if len(value) == 1 else f"({inner})"
    if isinstance(value, list):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{show(k)}: {show(v)}" for k, v in value.items()) + "}"
    return repr(value)


def fields_of(state: object) -> dict[str, object]:
    """A state's fields by name (see the module docstring)."""
    if dataclasses.is_dataclass(state) and not isinstance(state, type):
        return {f.name: getattr(state, f.name) for f in dataclasses.fields(state)}
    if isinstance(state, tuple) and hasattr(state, "_fields"):
        return dict(zip(state._fields, state))
    if isinstance(state, dict):
        return {str(key): value for key, value in state.items()}
    if isinstance(state, tuple):
        return {f"[{i}]": value for i, value in enumerate(state)}
    return {"state": state}


def render_trace(trace: Trace, decode: Callable | None = None, decode_action: Callable | None = None) -> str:
    """The trace as text: the first state in full, then per step the action and the changed fields."""
    lines = []
    previous: dict[str, str] | None = None
    for number, state in enumerate(trace.states):
        shown = {name: value if isinstance(value, str) else show(value)  # a field's own text needs no quotes
                 for name, value in fields_of(decode(state) if decode else state).items()}
        if previous is None:
            lines.append("State 1 (initial)")
            lines.extend(f"    {name} = {text}" for name, text in shown.items())
        else:
            action = trace.actions[number - 1]
            lines.append(f"State {number + 1}, after {decode_action(action) if decode_action else show(action)}")
            changed = [name for name, text in shown.items() if previous.get(name) != text]
            lines.extend(f"  * {name} = {shown[name]}" for name in changed)
            lines.extend(f"  * {name} removed" for name in previous if name not in shown)
            unchanged = len(shown) - len(changed)
            if unchanged:
                lines.append(f"    ({unchanged} other field{'s' if unchanged != 1 else ''} unchanged)")
        if trace.lasso_start is not None and number == trace.lasso_start:
            lines.append("    <- the cycle starts here")
        previous = shown
    return "\n".join(lines)


def concrete_trace(model, trace: Trace, canonical: Callable) -> Trace:
    """A trace of a symmetry-reduced search (a path between representatives) as a path of the
    model itself: from an initial state, at each step an action whose successor has the next
    representative as its canonical form (one exists when `canonical` commutes with the
    successors, which the command checks). The trace unchanged if some step has none."""
    state = next((s for s in model.initial_states() if canonical(s) == trace.states[0]), None)
    if state is None:
        return trace
    states, actions = [state], []
    for target in trace.states[1:]:
        wanted = canonical(target)
        step = next(((action, after) for action in model.actions(state)
                     if (after := model.next_state(state, action)) is not None and canonical(after) == wanted), None)
        if step is None:
            return trace
        actions.append(step[0])
        state = step[1]
        states.append(state)
    return Trace(states, actions, trace.lasso_start)
