"""Models the parallel-search tests name by reference (this file's path:ATTR), so that worker processes can import them."""

from __future__ import annotations

from dataclasses import dataclass

from examples.byzantine_voting import ByzantineVoting
from model_check.engine import Property


def small_voting() -> ByzantineVoting:
    """n = 3, f = 0: 10,639 states, agreement holds."""
    return ByzantineVoting(3, 0)


def small_broken_voting() -> ByzantineVoting:
    """n = 3, f = 0 with a quorum of 1: two nodes decide differently after 6 steps."""
    return ByzantineVoting(3, 0, quorum=1)


@dataclass(frozen=True)
class Counter:
    """Counts up to `top`; `numbered` says its states are numbers handed out per process."""

    top: int = 5
    numbered: bool = False

    @property
    def portable_states(self) -> bool:
        return not self.numbered

    def initial_states(self):
        return [0]

    def actions(self, state):
        return ["up"]

    def next_state(self, state, action):
        return state + 1 if state < self.top else None

    def is_terminal(self, state):
        return state == self.top

    def properties(self):
        return [Property.always("Small", lambda s: s <= self.top)]


def numbered_counter() -> Counter:
    return Counter(numbered=True)


class Opaque:
    """A state part that neither pickles nor has a process-stable digest."""

    def __init__(self):
        self.closure = lambda: None

    def __hash__(self):
        return 0

    def __eq__(self, other):
        return isinstance(other, Opaque)


class OpaqueStates(Counter):
    def initial_states(self):
        return [(0, Opaque())]

    def next_state(self, state, action):
        return None
