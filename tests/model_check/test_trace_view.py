"""Readable traces for any model: fields by name, what changed marked, sets sorted, a model's decode used."""

from dataclasses import dataclass
from typing import NamedTuple

from model_check.engine import Trace
from model_check.trace_view import concrete_trace, fields_of, render_trace, show


class Point(NamedTuple):
    x: int
    y: int


@dataclass(frozen=True)
class Box:
    items: frozenset
    label: str


def test_fields_come_from_the_shape_of_the_state():
    assert fields_of(Point(1, 2)) == {"x": 1, "y": 2}
    assert fields_of(Box(frozenset(), "a")) == {"items": frozenset(), "label": "a"}
    assert fields_of({"a": 1, 2: "b"}) == {"a": 1, "2": "b"}
    assert fields_of((1, "two")) == {"[0]": 1, "[1]": "two"}
    assert fields_of(7) == {"state": 7}


def test_sets_print_sorted_whatever_their_order():
    assert show(frozenset({"zeta", "alpha", "mid"})) == "{'alpha', 'mid', 'zeta'}"
    assert show((frozenset(), (1,), [frozenset({3, 1})])) == "({}, (1,), [{1, 3}])"


def test_only_changed_fields_are_shown_after_the_first_state():
    trace = Trace([Box(frozenset(), "empty"), Box(frozenset({"b", "a"}), "empty"), Box(frozenset({"b", "a"}), "full")],
                  ["add", "label"])
    assert render_trace(trace).splitlines() == [
        "State 1 (initial)",
        "    items = {}",
        "    label = empty",
        "State 2, after 'add'",
        "  * items = {'a', 'b'}",
        "    (1 other field unchanged)",
        "State 3, after 'label'",
        "  * label = full",
        "    (1 other field unchanged)",
    ]


def test_a_models_decode_and_decode_action_are_used():
    text = render_trace(Trace([0, 5], [5]), decode=lambda n: {"low": n % 4, "high": n // 4}, decode_action=lambda a: f"add {a}")
    assert text.splitlines() == ["State 1 (initial)", "    low = 0", "    high = 0", "State 2, after add 5",
                                 "  * low = 1", "  * high = 1"]


class Swap:
    """Two counters, either may be raised to 2; canonical sorts them."""

    def initial_states(self):
        return [(0, 0)]

    def actions(self, state):
        return [0, 1]

    def next_state(self, state, action):
        raised = list(state)
        raised[action] += 1
        return tuple(raised) if raised[action] <= 2 else None


def test_a_reduced_trace_becomes_a_path_of_the_model():
    canonical = lambda s: tuple(sorted(s))  # noqa: E731
    reduced = Trace([(0, 0), (0, 1), (1, 1)], [1, 1])  # between representatives: "raise the second" twice
    concrete = concrete_trace(Swap(), reduced, canonical)
    assert concrete.states == [(0, 0), (1, 0), (1, 1)] and concrete.actions == [0, 1]
    state = (0, 0)
    for action, after in zip(concrete.actions, concrete.states[1:]):
        state = Swap().next_state(state, action)
        assert state == after
