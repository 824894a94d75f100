"""Map replicas and c-marking: what each agent believes about the area, and how it picks a move.

A `MapReplica` is built only by applying observations in order: with consensus (situations A and
B) the committed commands of the agent's own HotStuff replica, validated deterministically, so
every regular agent holds the same replica for the same committed prefix; without consensus
(situation C) every broadcast it hears, merged as is.

c-marking (Simonin, Charpillet, Thierry 2014): each cell holds a mark; an agent standing on a cell
rewrites it as 1 + the least mark among its marked neighbours (home is 0), so the marks converge to
the BFS distance field from home. Exploring agents prefer unmarked neighbours, else move at
random; ties are broken by a seeded random draw; obstacles are never entered.
"""

from __future__ import annotations

import random
from collections import deque

from .observations import MalformedObservation, Observation, decode

UNMARKED = -1
BLOCKED_BITS = (1, 2, 4, 8)  # north, east, south, west: the order of World.grid_neighbours


class MapReplica:
    """An agent's replica of the shared map.

    validating=True (consensus): an observation is rejected, and its agent excluded for good, when
    it proves its author Byzantine: a move faster than one cell per round, a position off the grid,
    a mark on another cell than the author's own, or a mark below the Manhattan distance from home
    (no path is that short). Each proof is in the author's own signed reports, so no agent can get
    another excluded (an obstacle is only another agent's report: standing on one proves nothing). A target report is confirmed once f+1
    distinct agents reported it, so at least one regular agent saw it; it is rejected once f+1
    distinct agents stood on the cell and saw nothing, which proves every claimant Byzantine. Both
    counts are of agents not excluded, and both drop by one for each agent excluded
    (`reporters_needed`): once the f Byzantine agents are known, one report is certain.
    Marks are recomputed by the c-marking rule from the replica itself, so a plausible lie
    cannot lower them. validating=False (no consensus): everything heard is believed.
    """

    def __init__(self, geometry: tuple[tuple[int | None, ...], ...], width: int, home: int, agents: int, f: int, validating: bool):
        self.geometry = geometry
        self.width = width
        self.height = len(geometry) // width
        self.home = home
        self.home_row, self.home_col = divmod(home, width)
        self.f = f
        self.validating = validating
        self.agents = agents
        self.excluded: set[int] = set()
        self.rejected: list[tuple[int, str]] = []  # (agent, reason) in application order
        self.log: list = []  # every command applied, in order: the replica is a function of it
        self.applied = 0
        self._replaying = False
        self._reset()

    def _reset(self) -> None:
        size = len(self.geometry)
        self.marks = [UNMARKED] * size
        self.marks[self.home] = 0
        self.visited = bytearray(size)
        self.visited[self.home] = 1
        self.obstacle = bytearray(size)
        self.positions = [self.home] * self.agents
        self.last_round = [0] * self.agents
        self.sightings: dict[int, set[int]] = {}
        self.refutations: dict[int, set[int]] = {}
        self.visitors: dict[int, set[int]] = {}  # cell -> distinct agents that reported standing on it
        self.confirmed: int | None = None

    # -- reading

    def vouchers(self, cell: int) -> int:
        """How many distinct, non-excluded agents reported standing on `cell`."""
        visitors = self.visitors.get(cell)
        return len(visitors - self.excluded) if visitors else 0

    def cell_of(self, index: int) -> tuple[int, int]:
        return divmod(index, self.width)

    def index_of(self, row: int, col: int) -> int | None:
        width = self.width
        if 0 <= col < width and 0 <= row < self.height:
            return row * width + col
        return None

    def manhattan_from_home(self, index: int) -> int:
        r, c = divmod(index, self.width)
        return abs(r - self.home_row) + abs(c - self.home_col)

    def c_mark(self, index: int, extra: dict[int, int] | None = None) -> int:
        """The c-marking rewrite of `index`: 0 at home, else 1 + the least marked neighbour."""
        if index == self.home:
            return 0
        best = None
        for j in self.geometry[index]:
            if j is None:
                continue
            mark = self.marks[j]
            if extra is not None and j in extra and (mark == UNMARKED or extra[j] < mark):
                mark = extra[j]
            if mark != UNMARKED and (best is None or mark < best):
                best = mark
        return UNMARKED if best is None else best + 1

    def open_claims(self) -> list[int]:
        """Reported target cells neither confirmed nor rejected, whose claimants are not excluded."""
        if self.confirmed is not None:
            return []
        return sorted(cell for cell, agents in self.sightings.items() if agents - self.excluded)

    # -- writing

    def apply(self, command: object, observation: Observation | None = None) -> None:
        """Apply one (committed or heard) command; `observation`, when the caller has it, is
        `decode(command)` already (it saves parsing what the trial has just encoded). When it proves an
        agent Byzantine, the replica is rebuilt from its log without that agent's reports: a liar's
        earlier marks (cells it claimed to have explored) are withdrawn, so the others go and explore them."""
        self.applied += 1
        self.log.append(command)
        excluded = len(self.excluded)
        self._apply_one(command, observation)
        while len(self.excluded) > excluded:
            excluded = len(self.excluded)
            self._reset()
            self._replaying = True
            for logged in self.log:
                self._apply_one(logged)
            self._replaying = False

    def _apply_one(self, command: object, observation: Observation | None = None) -> None:
        if observation is None:
            try:
                observation = decode(command)
            except MalformedObservation as error:
                if not self._replaying:
                    self.rejected.append((-1, str(error)))
                return
        if not 0 <= observation.agent < len(self.positions):
            if not self._replaying:
                self.rejected.append((-1, f"observation of unknown agent {observation.agent}"))
            return
        if self.validating:
            self._apply_validated(observation)
        else:
            self._apply_believed(observation)

    def _reject(self, agent: int, reason: str) -> None:
        if agent not in self.excluded:
            self.excluded.add(agent)
            self.rejected.append((agent, reason))

    def _apply_validated(self, obs: Observation) -> None:
        agent = obs.agent
        if agent in self.excluded or obs.round <= self.last_round[agent]:
            return  # an excluded agent is no longer heard; an older report is stale (reordered)
        here = self.index_of(*obs.position)
        if here is None:
            return self._reject(agent, f"agent {agent} reported position {obs.position} off the grid")
        (r0, c0), (r1, c1) = divmod(self.positions[agent], self.width), obs.position
        if abs(r1 - r0) + abs(c1 - c0) > obs.round - self.last_round[agent]:
            return self._reject(agent, f"agent {agent} jumped from {(r0, c0)} to {obs.position} in {obs.round - self.last_round[agent]} round(s)")
        if self.obstacle[here]:
            # Believed obstacles are other agents' reports, not facts: standing on one proves that
            # this agent or the reporter lied, not which, so nobody is excluded and the cell is free.
            self.obstacle[here] = 0
        for row, col, value in obs.marks:
            if row != r1 or col != c1:
                return self._reject(agent, f"agent {agent} wrote a mark on {(row, col)} while reporting position {obs.position}")
            if value < abs(r1 - self.home_row) + abs(c1 - self.home_col):  # the Manhattan distance from home
                return self._reject(agent, f"agent {agent} wrote mark {value} on {obs.position}, below its distance from home")
        self.positions[agent] = here
        self.last_round[agent] = obs.round
        self.visited[here] = 1
        _add(self.visitors, here, agent)
        if obs.blocked:
            self._learn_obstacles(here, obs.blocked)
        if obs.marks:
            mark = self.c_mark(here)
            self.marks[here] = mark if mark != UNMARKED else obs.marks[0][2]
        _add(self.sightings if obs.seen else self.refutations, here, agent)
        if here in self.sightings:
            self._settle(here)

    def reporters_needed(self) -> int:
        """How many distinct agents, none excluded, make a report certain: f+1 less those proven
        Byzantine. At most f agents are Byzantine and every excluded one is (its exclusion is a proof),
        so at most f - |excluded| of the others are, and f - |excluded| + 1 of them include a regular one."""
        return max(1, self.f + 1 - len(self.excluded))

    def _settle(self, cell: int) -> None:
        claimants = self.sightings.get(cell, set()) - self.excluded
        if not claimants:
            return
        needed = self.reporters_needed()
        if len(self.refutations.get(cell, set()) - self.excluded) >= needed:
            for agent in sorted(claimants):
                self._reject(agent, f"agent {agent} claimed the target on {self.cell_of(cell)}; {needed} agents found nothing there")
        elif self.confirmed is None and len(claimants) >= needed:
            self.confirmed = cell

    def _learn_obstacles(self, here: int, blocked: int) -> None:
        for bit, j in zip(BLOCKED_BITS, self.geometry[here]):
            if blocked & bit and j is not None and not self.visited[j]:
                self.obstacle[j] = 1

    def _apply_believed(self, obs: Observation) -> None:
        here = self.index_of(*obs.position)
        if here is None:
            return
        agent = obs.agent
        self.positions[agent] = here
        if obs.round > self.last_round[agent]:
            self.last_round[agent] = obs.round
        self.visited[here] = 1
        _add(self.visitors, here, agent)
        if obs.blocked:
            self._learn_obstacles(here, obs.blocked)
        marks = self.marks
        for row, col, value in obs.marks:
            cell = self.index_of(row, col)
            if cell is not None:
                marks[cell] = value
        if obs.seen:
            self.sightings.setdefault(here, set()).add(agent)


def _add(sets: dict[int, set[int]], cell: int, agent: int) -> None:
    """sets[cell].add(agent), without building a set to throw away when cell has one (setdefault would)."""
    members = sets.get(cell)
    if members is None:
        sets[cell] = {agent}
    else:
        members.add(agent)


class AgentMind:
    """What one agent decides on: its map replica plus what it sensed itself and has not seen
    committed yet (its own marks and the obstacles next to it): an agent trusts its own senses."""

    def __init__(self, replica: MapReplica, rng: random.Random):
        self.replica = replica
        self.rng = rng
        self.own_marks: dict[int, int] = {}
        self.own_obstacles: set[int] = set()
        self.own_visited: set[int] = set()
        self.plan: list[int] = []  # frontier mode: the remaining path to an unmarked cell

    def is_marked(self, index: int) -> bool:
        return self.replica.marks[index] != UNMARKED or index in self.own_marks

    def write_mark(self, here: int) -> int:
        """c-marking rewrite of the agent's own cell, on replica + own marks."""
        mark = self.replica.c_mark(here, self.own_marks)
        if mark == UNMARKED:
            mark = self.replica.manhattan_from_home(here)
        self.own_marks[here] = mark
        self.own_visited.add(here)
        return mark

    def sense(self, here: int, free_neighbours: tuple[int, ...]) -> int:
        """Record the obstacles around `here`; return the BLOCKED mask of an observation."""
        mask = 0
        for bit, j in zip(BLOCKED_BITS, self.replica.geometry[here]):
            if j is not None and j not in free_neighbours:
                mask |= bit
                self.own_obstacles.add(j)
        return mask

    def explore(self, free_neighbours: tuple[int, ...], here: int | None = None, frontier: bool = False, vouched_by: int = 1) -> int:
        """c-marking move: an unmarked free neighbour if any, else any free neighbour, at random.
        frontier=True replaces the random fallback by a shortest known path to the nearest
        unmarked cell (an option: c-marking as swarm/README.md describes it moves at random). vouched_by=v > 1 puts
        a tier before the fallback: a marked neighbour fewer than v distinct agents stood on (and
        not this agent), since with v = f+1 a cell only Byzantine agents "searched" may hide the target."""
        unmarked = [j for j in free_neighbours if not self.is_marked(j)]
        if unmarked:
            self.plan = []
            return unmarked[self.rng.randrange(len(unmarked))]
        if vouched_by > 1:
            doubtful = [j for j in free_neighbours if j not in self.own_visited and self.replica.vouchers(j) < vouched_by]
            if doubtful:
                self.plan = []
                return doubtful[self.rng.randrange(len(doubtful))]
        if frontier and here is not None:
            step = self._toward_frontier(here, free_neighbours)
            if step is not None:
                return step
        return free_neighbours[self.rng.randrange(len(free_neighbours))]

    def _passable(self, cell: int) -> bool:
        replica = self.replica
        return bool(replica.visited[cell] or cell in self.own_visited) and not replica.obstacle[cell] and cell not in self.own_obstacles

    def _toward_frontier(self, here: int, free_neighbours: tuple[int, ...]) -> int | None:
        """Next step of the current plan to an unmarked cell, replanned (BFS through known-free
        cells, a random one of the nearest unmarked cells) when the plan's goal got marked."""
        plan = self.plan
        if plan and not self.is_marked(plan[-1]) and plan[0] in free_neighbours and not self.replica.obstacle[plan[-1]]:
            return plan.pop(0)
        geometry = self.replica.geometry
        parent = {here: here}
        frontier_cells: list[int] = []
        layer = [here]
        while layer and not frontier_cells:
            following = []
            for cell in layer:
                for j in geometry[cell]:
                    if j is None or j in parent or j in self.own_obstacles or self.replica.obstacle[j]:
                        continue
                    if not self.is_marked(j):
                        parent[j] = cell
                        frontier_cells.append(j)
                    elif self._passable(j):
                        parent[j] = cell
                        following.append(j)
            layer = following
        if not frontier_cells:
            self.plan = []
            return None
        goal = frontier_cells[self.rng.randrange(len(frontier_cells))]
        path = [goal]
        while parent[path[-1]] != here:
            path.append(parent[path[-1]])
        path.reverse()
        if path[0] not in free_neighbours:
            self.plan = []
            return None
        self.plan = path[1:]
        return path[0]

    def step_towards(self, here: int, goal: int, free_neighbours: tuple[int, ...]) -> int | None:
        """First move of a shortest path to `goal` through cells known to be free (visited by
        someone, not a known obstacle); None when no such path is known."""
        replica = self.replica
        if goal == here:
            return None
        parent = {goal: goal}
        queue = deque([goal])  # search back from the goal, so the first step is read off directly
        while queue:
            cell = queue.popleft()
            for j in replica.geometry[cell]:
                if j is None or j in parent:
                    continue
                if j == here:
                    return cell if cell in free_neighbours else None
                if (replica.visited[j] or j in self.own_visited) and not replica.obstacle[j] and j not in self.own_obstacles:
                    parent[j] = cell
                    queue.append(j)
        return None
