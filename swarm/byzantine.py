"""Byzantine agents' lies about the map (their consensus misbehaviour is a registry strategy).

A Byzantine agent flies like the others (c-marking on the map it reads) but reports what it likes:
- false-target: claims the target on its reported cell (with probability `lie_rate` a round);
- hide-target: never reports the target, even standing on it (which also "refutes" it);
- false-position: reports a made-up walk, one plausible step a round, through unmarked cells
  (so that regular agents believe those cells explored);
- false-marks: writes marks on other cells than its own (with probability `lie_rate` a round,
  three unmarked cells near its reported position), as if they had been explored;
- false-obstacles: reports every free neighbour of its reported cell as blocked (not in the
  default set: it is ours, not the paper's; it tries to frame the regular agents that later stand
  on those cells).
With consensus the map replicas reject what is provably false (a mark off the author's cell, a
jump, a claim refuted by f+1 agents) and exclude the author; the plausible fake walk cannot be
told from a real one. Without consensus every lie is believed.
"""

from __future__ import annotations

import random

from .mapping import BLOCKED_BITS, AgentMind
from .observations import Observation
from .world import World

DEFAULT_LIES = ("false-target", "hide-target", "false-position", "false-marks")  # the paper's three and false marks
LIES = DEFAULT_LIES + ("false-obstacles",)


class ByzantineAgent:
    def __init__(self, agent: int, world: World, lies: tuple[str, ...], lie_rate: float, rng: random.Random):
        unknown = sorted(set(lies) - set(LIES))
        if unknown:
            raise ValueError(f"unknown lies {unknown}; known: {', '.join(LIES)}")
        self.agent = agent
        self.world = world
        self.lies = frozenset(lies)
        self.lie_rate = lie_rate
        self.rng = rng
        self.fake = world.index(world.start)

    def observe(self, round_: int, here: int, blocked: int, mind: AgentMind) -> Observation:
        world = self.world
        target = world.index(world.target)
        if "false-position" in self.lies:
            options = world.neighbours[self.fake]
            unmarked = [j for j in options if not mind.is_marked(j)]
            choices = unmarked or options
            if choices:
                self.fake = choices[self.rng.randrange(len(choices))]
            reported, blocked = self.fake, 0
            seen = False  # it was not there: it cannot know
        else:
            reported = here
            seen = here == target and "hide-target" not in self.lies
        if "false-target" in self.lies and reported != target and self.rng.random() < self.lie_rate:
            seen = True
        if "false-obstacles" in self.lies:
            blocked = 0
            for bit, j in zip(BLOCKED_BITS, world.grid_neighbours(reported)):
                if j is not None:
                    blocked |= bit
        row, col = world.cell(reported)
        mark = mind.replica.c_mark(reported, mind.own_marks)
        mark = mind.replica.manhattan_from_home(reported) if mark < 0 else mark
        mind.own_marks[reported] = mark
        marks = [(row, col, mark)]
        if "false-marks" in self.lies and self.rng.random() < self.lie_rate:
            marks.extend(self._false_marks(reported, mind))
        return Observation(round_, self.agent, (row, col), seen, blocked, tuple(marks))

    def _false_marks(self, around: int, mind: AgentMind, count: int = 3, radius: int = 4) -> list[tuple[int, int, int]]:
        world = self.world
        row, col = world.cell(around)
        cells = [
            (r, c) for r in range(row - radius, row + radius + 1) for c in range(col - radius, col + radius + 1)
            if world.in_grid((r, c)) and (r, c) != (row, col) and not mind.is_marked(world.index((r, c)))
        ]
        self.rng.shuffle(cells)
        home_row, home_col = world.start
        return [(r, c, abs(r - home_row) + abs(c - home_col) + 1) for r, c in cells[:count]]
