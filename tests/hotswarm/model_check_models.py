"""Small models the `hotswarm model-check` tests load by file path (path/to/model_check_models.py:ATTR)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from model_check.engine import Property


class Mutex(NamedTuple):
    pcs: tuple  # per process: "idle", "waiting" or "critical"
    lock: int | None  # who holds it


@dataclass(frozen=True)
class LockMutex:
    """Two processes take a lock around their critical section; `broken` skips the lock check."""

    broken: bool = False
    processes: int = 2

    def initial_states(self):
        return [Mutex(("idle",) * self.processes, None)]

    def actions(self, state):
        return [(kind, p) for p in range(self.processes) for kind in ("request", "enter", "leave")]

    def next_state(self, state, action):
        kind, p = action
        pcs = list(state.pcs)
        if kind == "request" and pcs[p] == "idle":
            pcs[p] = "waiting"
            return Mutex(tuple(pcs), state.lock)
        if kind == "enter" and pcs[p] == "waiting" and (self.broken or state.lock is None):
            pcs[p] = "critical"
            return Mutex(tuple(pcs), p)
        if kind == "leave" and pcs[p] == "critical":
            pcs[p] = "idle"
            return Mutex(tuple(pcs), None)
        return None

    def properties(self):
        return [Property.always("MutualExclusion", lambda s: s.pcs.count("critical") <= 1,
                                lambda s: f"{s.pcs.count('critical')} processes in the critical section")]

    def canonical(self, state):
        """The processes are interchangeable: sort them (the lock holder renumbered with them)."""
        order = sorted(range(self.processes), key=lambda p: (state.pcs[p], p != state.lock))
        holder = None if state.lock is None else order.index(state.lock)
        return Mutex(tuple(state.pcs[p] for p in order), holder)


def broken_mutex() -> LockMutex:
    return LockMutex(broken=True)


@dataclass(frozen=True)
class Table:
    forks: tuple  # per fork: the philosopher holding it, or None
    eaten: tuple  # per philosopher: meals so far


class Philosophers:
    """Each philosopher takes the left fork, then the right, eats, and puts both down, until each
    has eaten `meals` times: all holding their left fork is a deadlock; all fed is terminal."""

    def __init__(self, count: int = 3, meals: int = 1):
        self.count, self.meals = count, meals

    def initial_states(self):
        return [Table((None,) * self.count, (0,) * self.count)]

    def actions(self, state):
        return [(kind, p) for p in range(self.count) for kind in ("left", "right", "eat")]

    def next_state(self, state, action):
        kind, p = action
        left, right = p, (p + 1) % self.count
        forks = list(state.forks)
        if state.eaten[p] >= self.meals:
            return None
        if kind == "left" and forks[left] is None:
            forks[left] = p
        elif kind == "right" and forks[left] == p and forks[right] is None:
            forks[right] = p
        elif kind == "eat" and forks[left] == p and forks[right] == p:
            forks[left] = forks[right] = None
            eaten = list(state.eaten)
            eaten[p] += 1
            return Table(tuple(forks), tuple(eaten))
        else:
            return None
        return Table(tuple(forks), state.eaten)

    def is_terminal(self, state):
        return all(meals >= self.meals for meals in state.eaten)

    def properties(self):
        return [Property.sometimes("AllFed", self.is_terminal)]


class Grid:
    """A walk on a size x size grid (steps right and up): enough states for progress lines; every corner
    state but the last has a successor, and the last is terminal."""

    def __init__(self, size: int = 70):
        self.size = size

    def initial_states(self):
        return [(0, 0)]

    def actions(self, state):
        return ["right", "up"]

    def next_state(self, state, action):
        x, y = state
        if action == "right":
            return (x + 1, y) if x + 1 < self.size else None
        return (x, y + 1) if y + 1 < self.size else None

    def is_terminal(self, state):
        return state == (self.size - 1, self.size - 1)

    def properties(self):
        return [Property.always("InGrid", lambda s: max(s) < self.size)]


class BrokenCanonical(LockMutex):
    """A `canonical` that is not idempotent (it rotates the processes)."""

    def canonical(self, state):
        return Mutex(state.pcs[1:] + state.pcs[:1], state.lock)


class CoarseCanonical(LockMutex):
    """A `canonical` that forgets the lock: it merges states with different successors."""

    def canonical(self, state):
        return Mutex(tuple(sorted(state.pcs)), None)


NOT_A_MODEL = 42


def needs_arguments(size):
    return Grid(size)


def returns_a_string():
    return "not a model"


class WrongProperties(Grid):
    def properties(self):
        return [lambda state: True]
