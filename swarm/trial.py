"""One exploration trial: n agents find one target, rounds of sense/broadcast, agree, move.

Each round (swarm/README.md, after the paper's three steps): (1) every agent locates itself, senses its cell (the target is seen
only from the target cell itself, like the paper's downward QR code) and its four neighbours
(obstacles), writes its c-mark and broadcasts the observation; (2) with consensus (situations A,
A-f and B) the observations are submitted to the hotstuff_spec model and one view of consensus runs
(see swarm.consensus); every regular agent applies what its own replica committed to its map
replica; without consensus (C) each agent merges the broadcasts it hears directly; (3) every
agent picks its move: with consensus, toward an open target claim it has not checked itself
(a claim needs f+1 distinct reporters, less the agents proven Byzantine, to be confirmed), else by c-marking.

Done: A/A-f/B when a regular agent's replica confirms a target (f+1 distinct committed sightings less
one per agent excluded, so no k <= f Byzantine agents can fake it); C when every regular agent has stood on the target. A
trial still running after the worst case of traversing the area (World.worst_case_rounds: 2·F
rounds for F reachable cells) fails, recorded at that bound.
"""

from __future__ import annotations

import hashlib
import random
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from infrastructure.gc_pause import cyclic_gc_paused
from swarm.mavlink.flight import Flight, SwarmEvent, VehicleTrack

from .byzantine import DEFAULT_LIES, LIES, ByzantineAgent
from .consensus import SIGNATURE, ConsensusEngine, swarm_scenario
from .mapping import AgentMind, MapReplica
from .observations import Observation
from .radio import RadioModel
from .world import Cell, World, build_world, parse_map

# A: no Byzantine agent; A-f: A without the k agents that are Byzantine in B (n - k honest agents, so B
# against A-f isolates what consensus under a Byzantine member costs, the lost explorers aside);
# B: k Byzantine agents, with consensus; C: k Byzantine agents, without consensus.
SITUATIONS = ("A", "A-f", "B", "C")
CONTROLS = ("A", "A-f")  # the situations with no Byzantine agent
ENVIRONMENTS = ("open", "obstacles")
DEFAULT_OBSTACLE_DENSITY = 0.2
EXPLORATIONS = ("random", "frontier")


def derive_seed(*parts: object) -> int:
    """A 63-bit seed from a master seed and labels, stable across processes (never `hash`)."""
    text = "/".join(str(p) for p in parts).encode()
    return int.from_bytes(hashlib.blake2b(text, digest_size=8).digest(), "big") >> 1


class TrialError(ValueError):
    """A trial that cannot be set up (n < 3k+1, unknown situation, ...); the message names it."""


@dataclass(frozen=True)
class TrialSpec:
    """Everything a trial depends on; trials with equal specs give equal results."""

    situation: str = "A"
    environment: str = "open"
    n: int = 4
    byzantine: int | None = None  # k, used in B and C; default (n-1)//3
    width: int = 20
    height: int = 20
    obstacle_density: float = DEFAULT_OBSTACLE_DENSITY
    map_text: str | None = None  # a map file's text: the obstacles environment's layout
    start: Cell = (0, 0)
    target: Cell | None = None  # None: drawn from the world seed
    world_seed: int = 0
    agent_seed: int = 0
    index: int = 0
    radio_range: float | None = None
    strategy: str = "silent"  # adversaries.registry name for Byzantine agents' consensus replicas
    lies: tuple[str, ...] = DEFAULT_LIES
    lie_rate: float = 0.1
    rules: str = "hotstuff"
    exploration: str = "random"  # c-marking's fallback when every neighbour is marked: "random" or "frontier"
    vouched_by: int = 1  # >1: before that fallback, prefer cells fewer than this many distinct agents stood on
    max_rounds: int | None = None  # default: the world's worst-case traversal bound
    schedule_dir: str | None = None  # where a violation's schedule is saved

    @property
    def byzantine_in_b(self) -> int:
        """The Byzantine agents of situations B and C (--byzantine, default (n-1)//3)."""
        return (self.n - 1) // 3 if self.byzantine is None else self.byzantine

    @property
    def k(self) -> int:
        """The Byzantine agents of this trial: none in A and A-f."""
        return 0 if self.situation in CONTROLS else self.byzantine_in_b

    @property
    def agents(self) -> int:
        """The agents that fly: n, except in A-f, where B's Byzantine agents are removed (n - k honest agents)."""
        return self.n - self.byzantine_in_b if self.situation == "A-f" else self.n

    @property
    def f(self) -> int:
        """The faults the consensus of this trial's agents tolerates."""
        return (self.agents - 1) // 3

    def validate(self) -> TrialSpec:
        if self.situation not in SITUATIONS:
            raise TrialError(f"unknown situation {self.situation!r}; known: {', '.join(SITUATIONS)}")
        if self.environment not in ENVIRONMENTS:
            raise TrialError(f"unknown environment {self.environment!r}; known: {', '.join(ENVIRONMENTS)}")
        k = (self.n - 1) // 3 if self.byzantine is None else self.byzantine
        if self.n < 1:
            raise TrialError(f"n must be at least 1, got {self.n}")
        if k < 0:
            raise TrialError(f"the number of Byzantine agents must be non-negative, got {k}")
        if self.n < 3 * k + 1:
            raise TrialError(f"n = {self.n} < 3k+1 = {3 * k + 1}: {k} Byzantine agents need at least {3 * k + 1} agents")
        if self.vouched_by < 1:
            raise TrialError(f"vouched_by must be at least 1, got {self.vouched_by}")
        if self.radio_range is not None and self.radio_range <= 0:
            raise TrialError(f"radio range must be positive, got {self.radio_range}")
        if self.exploration not in EXPLORATIONS:
            raise TrialError(f"unknown exploration {self.exploration!r}; known: {', '.join(EXPLORATIONS)}")
        if not 0.0 <= self.lie_rate <= 1.0:
            raise TrialError(f"lie rate must be in [0, 1], got {self.lie_rate}")
        unknown = sorted(set(self.lies) - set(LIES))
        if unknown:
            raise TrialError(f"unknown lies {unknown}; known: {', '.join(LIES)}")
        return self

    def world(self) -> World:
        """The trial's world. Trial i of an environment flies the same one in every situation and
        under every protocol, so a process builds it once (worlds are immutable)."""
        density = self.obstacle_density if self.environment == "obstacles" else 0.0
        key = (self.map_text, self.environment == "open", self.width, self.height, density, self.world_seed, self.start,
               self.target)
        world = _WORLDS.get(key)
        if world is None:
            world = _build_world(*key)
            cells = world.width * world.height
            if _WORLDS and sum(w.width * w.height for w in _WORLDS.values()) + cells > WORLD_CELLS_KEPT:
                _WORLDS.clear()
            _WORLDS[key] = world
        return world


WORLD_CELLS_KEPT = 1 << 20  # cells of the worlds a process keeps for the trials to come (20x20 is 400)
_WORLDS: dict[tuple, World] = {}


def _build_world(map_text: str | None, open_map: bool, width: int, height: int, density: float, seed: int, start: Cell,
                 target: Cell | None) -> World:
    if map_text is not None:
        layout = parse_map(map_text)
        if open_map:  # the map's size, start and target, without its obstacles
            layout = replace(layout, free=(True,) * (layout.width * layout.height))
        return build_world(seed=seed, start=start, target=target, map_file=layout)
    return build_world(width, height, density, seed, start, target)


FLIGHT_FIELDS = ("tracks", "events", "final_marks")  # a result's flight, not its row


def _copied(value: object) -> object:
    return list(value) if isinstance(value, list) else value


@dataclass
class TrialResult:
    """What one trial measured; `row()` is its line in the results table, `to_flight()` its flight."""

    situation: str
    environment: str
    index: int
    world_seed: int
    agent_seed: int
    n: int
    k: int
    width: int
    height: int
    byzantine_agents: list[int]
    rounds: int
    success: bool
    failed_at_bound: bool
    bound: int
    lower_bound: int
    false_completions: int
    messages_per_agent: list[int]
    bytes_per_agent: list[int]
    consensus_latency: float | None  # mean rounds from a regular agent's sighting to its commit
    consensus_steps: int
    rejected_reports: int
    disconnected_rounds: int = 0  # rounds in which the radio graph had more than one component
    violation: str | None = None
    schedule: str | None = None
    start: Cell = (0, 0)
    target: Cell = (0, 0)
    rules: str = "hotstuff"  # the consensus rules of the regular agents' replicas (unused in C)
    tracks: list[list[Cell]] = field(default_factory=list, repr=False)
    events: list[tuple[int, int | None, str, str]] = field(default_factory=list, repr=False)
    final_marks: list[int] = field(default_factory=list, repr=False)

    @property
    def ratio(self) -> float:
        return self.rounds / self.lower_bound if self.lower_bound else float("nan")

    def row(self) -> dict:
        """The trial's line of results.json / results.csv (no tracks: they go to flights)."""
        # Field by field, not dataclasses.asdict: that deep-copies the tracks and events first, most of
        # the cost of writing a campaign's results. The lists are copied so a row shares nothing.
        data = {f.name: _copied(getattr(self, f.name)) for f in fields(self) if f.name not in FLIGHT_FIELDS}
        data["ratio_to_lower_bound"] = round(self.ratio, 6)
        data["mean_messages_per_agent"] = round(sum(self.messages_per_agent) / self.n, 3)
        data["mean_bytes_per_agent"] = round(sum(self.bytes_per_agent) / self.n, 3)
        data["consensus_latency"] = None if self.consensus_latency is None else round(self.consensus_latency, 6)
        data["start"], data["target"] = list(self.start), list(self.target)
        return data

    def to_flight(self) -> Flight:
        """This trial for swarm.mavlink: each vehicle's cell at the end of every round, and events."""
        byzantine = set(self.byzantine_agents)
        tracks = tuple(VehicleTrack(i, tuple(tuple(c) for c in cells), i in byzantine) for i, cells in enumerate(self.tracks))
        events = tuple(SwarmEvent(r, v, kind, text) for r, v, kind, text in self.events)
        return Flight(tracks, events, tuple(self.start))


@cyclic_gc_paused  # a trial allocates some 10^5 containers a second and no reference cycle: the collector only rescans
def run_trial(spec: TrialSpec) -> TrialResult:
    """Run one trial to completion, failure at the bound, or a property violation."""
    spec.validate()
    world = spec.world()
    return Trial(spec, world).run()


class Trial:
    """A trial in progress; `live_properties` overrides the engine's per-step monitors (tests)."""

    def __init__(self, spec: TrialSpec, world: World, live_properties=None):
        self.spec = spec
        self.world = world
        n, k, f = spec.agents, spec.k, spec.f
        roles = random.Random(f"roles:{spec.agent_seed}")
        streams = list(range(n))  # whose random stream each agent draws its moves from
        if spec.situation == "A-f":  # B's regular agents, each with its own stream in B: paired with B's trial
            removed = set(roles.sample(range(spec.n), spec.byzantine_in_b)) if spec.byzantine_in_b else set()
            streams = [i for i in range(spec.n) if i not in removed]
        self.byzantine = sorted(roles.sample(range(n), k)) if k else []
        self.regular = [i for i in range(n) if i not in self.byzantine]
        self.consensus = spec.situation in ("A", "A-f", "B")
        self.radio = RadioModel(spec.radio_range)
        geometry = tuple(world.grid_neighbours(i) for i in range(world.width * world.height))
        self.home = world.index(world.start)
        self.target = world.index(world.target)
        self.replicas = {}
        # Without consensus on a fully connected radio every agent hears every broadcast, in the same
        # order, so all their replicas are equal at every round: one replica serves them all.
        self.shared_replica = None
        if not self.consensus and spec.radio_range is None:
            self.shared_replica = MapReplica(geometry, world.width, self.home, n, f, validating=False)
        for agent in range(n):
            # With consensus a Byzantine agent reads a regular agent's replica (it hears everything).
            if agent in self.byzantine and self.consensus:
                continue
            self.replicas[agent] = self.shared_replica or MapReplica(geometry, world.width, self.home, n, f, validating=self.consensus)
        reader = self.replicas[self.regular[0]] if self.regular else None
        self.minds = [
            AgentMind(self.replicas.get(agent, reader), random.Random(f"agent:{spec.agent_seed}:{streams[agent]}"))
            for agent in range(n)
        ]
        self.liars = {
            b: ByzantineAgent(b, world, tuple(spec.lies), spec.lie_rate, random.Random(f"lies:{spec.agent_seed}:{b}"))
            for b in self.byzantine
        }
        self.engine = None
        if self.consensus:
            scenario = swarm_scenario(n, f, {b: spec.strategy for b in self.byzantine}, spec.rules)
            extra = {} if live_properties is None else {"live_properties": live_properties}
            self.engine = ConsensusEngine(scenario, spec.agent_seed, **extra)
        self.positions = [self.home] * n
        self.tracks = [[world.start] for _ in range(n)]
        self.events: list[tuple[int, int | None, str, str]] = []
        self.radio_messages = [0] * n
        self.radio_bytes = [0] * n
        self.sighted_in: dict[str, int] = {}  # a regular agent's sighting command -> its round
        self.observations: dict[str, Observation] = {}  # every command broadcast -> its observation (no re-parsing)
        self.latencies: list[int] = []
        self.found_by: set[int] = set()
        self.false_reported: set[int] = set()
        self.rejections_seen = 0
        self.disconnected_rounds = 0

    def run(self, on_round: Callable[[int, int], None] | None = None) -> TrialResult:
        """Run to the goal or the failure bound; `on_round(round, bound)` is told of each round (progress)."""
        spec, world = self.spec, self.world
        bound = spec.max_rounds if spec.max_rounds is not None else world.worst_case_rounds()
        done_round = None
        false_completions = 0
        round_ = 0
        connected = [0] * spec.agents if self.radio.range_cells is None else None  # a fully connected radio: one component
        for round_ in range(1, bound + 1):
            if on_round is not None:
                on_round(round_, bound)
            component = connected or self.radio.components([world.cell(p) for p in self.positions])
            if connected is None and len(set(component)) > 1:
                self.disconnected_rounds += 1
            commands = self.sense_and_broadcast(round_)
            if self.consensus:
                confirmed = self.agree(round_, commands, component)
                if self.engine.violation is not None:
                    break
                if confirmed is not None:
                    done_round = round_
                    if confirmed != self.target:
                        false_completions += 1
                    text = f"target confirmed at {world.cell(confirmed)} by {self.spec.f + 1} distinct committed sightings"
                    self.events.append((round_, None, "target_confirmed", text))
                    break
            else:
                self.merge(round_, commands, component)
                false_completions = len(self.false_reported)
                if set(self.regular) <= self.found_by:
                    done_round = round_
                    break
            self.move()
        for track in self.tracks:  # the last round ends without a move: the swarm hovers and reports
            while len(track) < round_ + 1:
                track.append(track[-1])
        if self.engine is not None:
            self.engine.finish()
        violation = schedule_path = None
        if self.engine is not None and self.engine.violation is not None:
            violation = self.engine.violation[0]
            schedule_path = self.save_schedule()
            done_round = None
        # A false completion is a failure with consensus; without it (C) the paper's criterion rules.
        success = done_round is not None and (false_completions == 0 or not self.consensus)
        rounds = done_round if done_round is not None else (round_ if violation else bound)
        if done_round is not None:
            self.events.append((done_round, None, "task_complete", f"task complete in round {done_round} (situation {spec.situation})"))
        engine = self.engine
        messages = [a + (engine.messages[i] if engine else 0) for i, a in enumerate(self.radio_messages)]
        sent_bytes = [a + (engine.bytes[i] if engine else 0) for i, a in enumerate(self.radio_bytes)]
        marks_source = self.replicas[self.regular[0]] if self.regular else None
        return TrialResult(
            situation=spec.situation, environment=spec.environment, index=spec.index, world_seed=spec.world_seed,
            agent_seed=spec.agent_seed, n=spec.agents, k=spec.k, width=world.width, height=world.height,
            byzantine_agents=list(self.byzantine), rounds=rounds, success=success,
            failed_at_bound=done_round is None and violation is None, bound=bound, lower_bound=world.lower_bound(),
            false_completions=false_completions, messages_per_agent=messages, bytes_per_agent=sent_bytes,
            consensus_latency=(sum(self.latencies) / len(self.latencies)) if self.latencies else None,
            consensus_steps=engine.steps if engine else 0,
            rejected_reports=len(marks_source.rejected) if marks_source and self.consensus else 0,
            disconnected_rounds=self.disconnected_rounds,
            violation=violation, schedule=schedule_path, start=world.start, target=world.target, rules=spec.rules,
            tracks=[list(t) for t in self.tracks], events=sorted(self.events, key=lambda e: e[0]),
            final_marks=list(marks_source.marks) if marks_source else [],
        )

    # -- (1) sense and broadcast

    def sense_and_broadcast(self, round_: int) -> list[str]:
        world = self.world
        commands = []
        for agent in range(self.spec.agents):
            here = self.positions[agent]
            mind = self.minds[agent]
            blocked = mind.sense(here, world.neighbours[here])
            if agent in self.liars:
                observation = self.liars[agent].observe(round_, here, blocked, mind)
            else:
                seen = here == self.target
                mark = mind.write_mark(here)
                observation = Observation(round_, agent, world.cell(here), seen, blocked, (world.cell(here) + (mark,),))
                if seen:
                    self.events.append((round_, agent, "target_sighted", f"agent {agent} sees the target at {world.cell(here)}"))
                    self.found_by.add(agent)
            command = observation.encode()
            self.observations[command] = observation
            if observation.seen and agent not in self.liars:
                self.sighted_in[command] = round_
            commands.append(command)
            copies = self.spec.agents - 1  # one radio broadcast heard by every other agent
            self.radio_messages[agent] += copies
            self.radio_bytes[agent] += copies * (len(command) + SIGNATURE)
        return commands

    # -- (2) agree (A, B) or merge (C)

    def agree(self, round_: int, commands: list[str], component: list[int]) -> int | None:
        engine = self.engine
        for command in commands:
            engine.submit(command)
        engine.run_round(component)
        confirmed = None
        for agent in self.regular:
            replica = self.replicas[agent]
            for command in engine.new_commands(agent):
                observation = self.observations.get(command) if isinstance(command, str) else None
                replica.apply(command, observation)
                sighted = self.sighted_in.get(command)
                if sighted is not None and observation.agent == agent:
                    self.latencies.append(round_ - sighted)
            if confirmed is None and replica.confirmed is not None:
                confirmed = replica.confirmed
        reference = self.replicas[self.regular[0]]
        for agent, reason in reference.rejected[self.rejections_seen:]:
            self.events.append((round_, agent if agent >= 0 else None, "byzantine_claim_rejected", reason))
        self.rejections_seen = len(reference.rejected)
        return confirmed

    def merge(self, round_: int, commands: list[str], component: list[int]) -> None:
        if self.shared_replica is not None:
            for command in commands:
                self.shared_replica.apply(command, self.observations[command])
        else:
            for listener, replica in self.replicas.items():
                for sender, command in enumerate(commands):
                    if component[sender] == component[listener]:
                        replica.apply(command, self.observations[command])
        listeners = [self.shared_replica] if self.shared_replica is not None else [self.replicas[a] for a in self.regular]
        for replica in listeners:
            for cell in replica.sightings:
                if cell != self.target and cell not in self.false_reported:
                    # Without consensus a claim is reported as heard: a false completion.
                    self.false_reported.add(cell)
                    self.events.append((round_, None, "target_sighted", f"false target report at {self.world.cell(cell)} believed"))

    # -- (3) move

    def move(self) -> None:
        world = self.world
        for agent in range(self.spec.agents):
            here = self.positions[agent]
            free = world.neighbours[here]
            if not free:
                nxt = here
            else:
                mind = self.minds[agent]
                nxt = None
                if self.consensus and agent not in self.liars:
                    nxt = self.chase_claim(agent, here, free)
                if nxt is None:
                    nxt = mind.explore(free, here, self.spec.exploration == "frontier", self.spec.vouched_by)
            self.positions[agent] = nxt
            self.tracks[agent].append(world.cell(nxt))

    def chase_claim(self, agent: int, here: int, free: tuple[int, ...]) -> int | None:
        """Head for the nearest open target claim this agent has not checked itself."""
        mind = self.minds[agent]
        replica = mind.replica
        claims = [
            cell for cell in replica.open_claims()
            if cell not in mind.own_visited and agent not in replica.sightings.get(cell, ()) and agent not in replica.refutations.get(cell, ())
        ]
        if not claims:
            return None
        (hr, hc) = self.world.cell(here)
        claims.sort(key=lambda c: (abs(self.world.cell(c)[0] - hr) + abs(self.world.cell(c)[1] - hc), c))
        for claim in claims:
            step = mind.step_towards(here, claim, free)
            if step is not None:
                return step
        return None

    def save_schedule(self) -> str | None:
        if self.spec.schedule_dir is None:
            return None
        spec = self.spec
        name = f"violation-{spec.environment}-{spec.situation}-{spec.index:03d}.json"
        origin = {"tool": "hotswarm swarm trial", "world_seed": spec.world_seed, "agent_seed": spec.agent_seed}
        path = self.engine.schedule(origin).save(Path(spec.schedule_dir) / name)
        return path.name
