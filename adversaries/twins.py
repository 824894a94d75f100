"""Twins (Bano et al., OPODIS 2021) over the scenario space of DESIGN.md §4, one scenario per class.

Space: n replicas, t of them twinned (replicas 0..t-1; node n+i is the twin of replica i, so there
are n+t nodes). A view is (leader, partition): a leader among the n replica ids (a twinned leader
means both of its nodes may lead) and a partition of the n+t nodes into at most P unlabeled
non-empty blocks. A scenario is V views. Two scenarios are equivalent when relabelling the
untwinned replicas, relabelling the twinned replicas together with their twins, and swapping the
two nodes of a twin pair maps one onto the other (applied to every view at once).

An element (one view) is an index into `TwinsSpace.elements`, sorted by (leader, partition as a
restricted-growth string); a scenario is a tuple of element indices. Its canonical form is the
lexicographically least image under the group; `enumerate_classes` yields exactly the canonical
scenarios, by orderly generation (depth first, pruning a prefix as soon as some group element maps
it to a smaller one), and `count_classes` counts them by Burnside's lemma without enumerating.
`sample` draws raw scenarios uniformly; `sample_forks` draws from the same space biased toward
views where a twinned leader's two nodes are split (what bugs needing two growing forks need).

Execution: views 1..V run with the scenario's leaders and partitions; then the network heals and
views V+1.. run synchronously for `sync_views` views, led in rotation by the untwinned replicas
(DESIGN.md's liveness premise: after GST, honest leaders for enough consecutive views). Judged: safety (every `always`
property of the spec; Agreement among honest = non-twinned replicas) and liveness (every honest
replica commits a block of a view after V). `execute` runs one scenario from scratch (the
reference); `TwinsExecutor.run` returns exactly the same result while sharing work between
scenarios (see "shared execution" below); `run_batch` uses it.
"""

from __future__ import annotations

import heapq
import itertools
import random
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from functools import cached_property
from math import factorial

from hotstuff_spec import HONEST, SAFETY, Deliver, ExplicitSchedule, FireTimeout, SystemModel, SystemState
from hotstuff_spec.system import message_key
from infrastructure.errors import InputError
from infrastructure.gc_pause import cyclic_gc_paused
from infrastructure.interning import Interner

from .fastcheck import Judge
from .network import FaultyNetwork, message_view, semantics
from .scenario import Scenario

# ----------------------------------------------------------------------------- the space


def set_partitions(nodes: int, blocks: int) -> list[tuple[int, ...]]:
    """Partitions of range(nodes) into at most `blocks` non-empty blocks, as restricted-growth
    strings (node 0 in block 0; each next node in an existing block or the next new one)."""
    out: list[tuple[int, ...]] = []

    def grow(prefix: list[int], top: int) -> None:
        if len(prefix) == nodes:
            out.append(tuple(prefix))
            return
        for label in range(min(top + 2, blocks)):
            prefix.append(label)
            grow(prefix, max(top, label))
            prefix.pop()

    if nodes:
        grow([0], 0)
    return sorted(out)


def _rgs(labels) -> tuple[int, ...]:
    """Relabel block labels by first occurrence (the canonical name of an unlabeled partition)."""
    names: dict[int, int] = {}
    return tuple(names.setdefault(label, len(names)) for label in labels)


RESTRICTIONS = ("all", "twin-leads", "forks")


@dataclass(frozen=True)
class TwinsSpace:
    """The space; `restrict` keeps only some views (elements) in every position, the way the
    Twins paper prunes its generator: "twin-leads", views led by a twinned replica; "forks", those
    whose partition moreover splits the leader's two nodes (see `fork_elements`). Both are closed
    under the symmetries, so classes, counts and canonical forms stay those of the whole space,
    and element indices stay the whole space's (scenarios of a restricted space run unchanged)."""

    n: int = 4
    twins: int = 1
    partitions: int = 2
    restrict: str = "all"

    def __post_init__(self) -> None:
        if self.n < 1 or not 0 <= self.twins <= self.n or self.partitions < 1:
            raise InputError(f"need n >= 1, 0 <= twins <= n, partitions >= 1; got n={self.n}, twins={self.twins}, partitions={self.partitions}")
        if self.restrict not in RESTRICTIONS:
            raise InputError(f"restrict must be one of {', '.join(RESTRICTIONS)}; got {self.restrict!r}")
        if self.restrict != "all" and not self.alphabet:
            raise InputError(f"restrict={self.restrict!r} leaves no views: it needs twins (and, for forks, partitions >= 2)")

    @property
    def node_count(self) -> int:
        return self.n + self.twins

    def identity(self, node: int) -> int:
        return node if node < self.n else node - self.n

    @cached_property
    def elements(self) -> tuple[tuple[int, tuple[int, ...]], ...]:
        parts = set_partitions(self.node_count, self.partitions)
        return tuple((leader, part) for leader in range(self.n) for part in parts)

    @cached_property
    def alphabet(self) -> tuple[int, ...]:
        """The element indices a scenario may use in any view, ascending."""
        if self.restrict == "all":
            return tuple(range(len(self.elements)))
        if self.restrict == "forks":
            return self.fork_elements
        return tuple(i for i, (leader, _) in enumerate(self.elements) if leader < self.twins)

    @cached_property
    def index(self) -> dict:
        return {element: i for i, element in enumerate(self.elements)}

    @cached_property
    def group(self) -> tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]:
        """Every symmetry as (replica map, node map), identity first."""
        n, t = self.n, self.twins
        out = []
        for twinned in itertools.permutations(range(t)):
            for untwinned in itertools.permutations(range(t, n)):
                replica = tuple(twinned) + tuple(untwinned)
                for swaps in itertools.product((False, True), repeat=t):
                    node = list(replica) + [0] * t
                    for i in range(t):
                        j = replica[i]
                        node[i], node[n + i] = (n + j, j) if swaps[i] else (j, n + j)
                    out.append((replica, tuple(node)))
        return tuple(out)

    @cached_property
    def action(self) -> tuple[tuple[int, ...], ...]:
        """action[g][x]: the element index that group element g maps element x to."""
        table = []
        for replica, node in self.group:
            row = []
            for leader, part in self.elements:
                moved = [0] * self.node_count
                for i, label in enumerate(part):
                    moved[node[i]] = label
                row.append(self.index[(replica[leader], _rgs(moved))])
            table.append(tuple(row))
        return tuple(table)

    @property
    def group_order(self) -> int:
        return factorial(self.n - self.twins) * factorial(self.twins) * 2**self.twins

    # -- counting and enumeration

    def count_raw(self, views: int) -> int:
        return len(self.alphabet) ** views

    def count_classes(self, views: int) -> int:
        """Burnside: the average, over the group, of the scenarios each element fixes."""
        total = 0
        alphabet = self.alphabet
        for row in self.action:
            fixed = sum(1 for x in alphabet if row[x] == x)
            total += fixed**views
        assert total % len(self.action) == 0
        return total // len(self.action)

    def canonical(self, scenario: tuple[int, ...]) -> tuple[int, ...]:
        return min(tuple(row[x] for x in scenario) for row in self.action)

    def enumerate_classes(self, views: int, prefix: tuple[int, ...] = ()) -> Iterator[tuple[int, ...]]:
        """Each canonical scenario once, in lexicographic order (orderly generation); with
        `prefix`, only those that start with it (none if the prefix is not canonical, or leaves
        the alphabet)."""
        alphabet = self.alphabet
        allowed = frozenset(alphabet)
        action = self.action
        undecided = tuple(range(1, len(action)))
        if len(prefix) > views:
            return
        for x in prefix:  # the symmetries that still fix the prefix, as `extend` keeps them
            if x not in allowed or any(action[g][x] < x for g in undecided):
                return
            undecided = tuple(g for g in undecided if action[g][x] == x)
        if len(prefix) == views:
            yield tuple(prefix)
            return
        prefix = list(prefix)

        def extend(undecided: tuple[int, ...]) -> Iterator[tuple[int, ...]]:
            last = len(prefix) + 1 == views
            for x in alphabet:
                still = []
                for g in undecided:
                    y = action[g][x]
                    if y < x:
                        break
                    if y == x:
                        still.append(g)
                else:
                    prefix.append(x)
                    if last:
                        yield tuple(prefix)
                    else:
                        yield from extend(tuple(still))
                    prefix.pop()

        yield from extend(undecided)

    def enumerate_raw(self, views: int) -> Iterator[tuple[int, ...]]:
        return itertools.product(self.alphabet, repeat=views)

    def shard_chunk(self, views: int, shards: int, symmetry: bool = True) -> int:
        """How many consecutive scenarios a shard takes at a time: long stretches of neighbours
        (which share most of their runs), yet at least 64 stretches per shard, for balance."""
        total = self.count_classes(views) if symmetry else self.count_raw(views)
        return max(1, min(4096, total // (64 * shards)))

    def shard_size(self, views: int, shard: tuple[int, int], symmetry: bool = True) -> int:
        """How many scenarios `scenarios(views, symmetry, shard)` yields, without enumerating."""
        i, k = shard
        total = self.count_classes(views) if symmetry else self.count_raw(views)
        chunk = self.shard_chunk(views, k, symmetry)
        cycles, rest = divmod(total, chunk * k)
        return cycles * chunk + min(max(rest - i * chunk, 0), chunk)

    def scenarios(self, views: int, symmetry: bool = True, shard: tuple[int, int] = (0, 1)) -> Iterator[tuple[int, ...]]:
        """The classes (or all raw scenarios), restricted to shard i of k: the enumeration is cut
        into chunks of `shard_chunk` consecutive scenarios, dealt to the shards in turn, so shards
        are disjoint and together complete, and each runs neighbours together."""
        i, k = shard
        source = self.enumerate_classes(views) if symmetry else self.enumerate_raw(views)
        if k == 1:
            return source
        chunk = self.shard_chunk(views, k, symmetry)
        return (scenario for x, scenario in enumerate(source) if (x // chunk) % k == i)

    def sample(self, views: int, count: int, seed: int, symmetry: bool = True) -> Iterator[tuple[int, ...]]:
        """`count` scenarios drawn uniformly from the raw space with random.Random(seed), each
        mapped to its canonical form (so a class is drawn in proportion to its orbit size)."""
        rng = random.Random(seed)
        alphabet = self.alphabet
        size = len(alphabet)
        for _ in range(count):
            raw = tuple(alphabet[rng.randrange(size)] for _ in range(views))
            yield self.canonical(raw) if symmetry else raw

    @cached_property
    def fork_elements(self) -> tuple[int, ...]:
        """Elements where a twinned replica leads and the partition puts its two nodes in
        different blocks: each node may gather its own quorum and extend its own fork."""
        return tuple(i for i, (leader, part) in enumerate(self.elements)
                     if leader < self.twins and part[leader] != part[self.n + leader])

    def sample_forks(self, views: int, count: int, seed: int, fork_rate: float = 0.7,
                     symmetry: bool = True) -> Iterator[tuple[int, ...]]:
        """`count` scenarios drawn with random.Random(seed), biased toward forking twins: each view
        independently is, with probability `fork_rate`, a uniform fork element (see
        `fork_elements`), else a uniform element; each scenario mapped to its canonical form.

        Why: Twins bugs that need two forks to grow in alternate views (relab/hotstuff #249: a
        three-chain over non-consecutive views) need the twin to lead, split, most views, which a
        uniform draw almost never gives (about 1 view in 8 is a fork element). The space and its
        counts are unchanged: every scenario can still be drawn when fork_rate < 1."""
        if not 0.0 <= fork_rate <= 1.0:
            raise ValueError(f"fork_rate must be in [0, 1], got {fork_rate}")
        forks = self.fork_elements
        if fork_rate > 0 and not forks:
            raise ValueError("no fork elements: the space has no twins (or a single block per partition)")
        rng = random.Random(seed)
        for _ in range(count):
            raw = self.draw_forks(rng, views, fork_rate)
            yield self.canonical(raw) if symmetry else raw

    def draw_forks(self, rng: random.Random, views: int, fork_rate: float = 0.7) -> tuple[int, ...]:
        """One raw scenario of `sample_forks`, drawn from `rng`."""
        forks, alphabet = self.fork_elements, self.alphabet
        return tuple(forks[rng.randrange(len(forks))] if rng.random() < fork_rate else alphabet[rng.randrange(len(alphabet))]
                     for _ in range(views))

    # -- scenarios as data

    def describe(self, scenario: tuple[int, ...]) -> list[dict]:
        out = []
        for x in scenario:
            leader, part = self.elements[x]
            blocks = [[node for node, label in enumerate(part) if label == b] for b in range(max(part) + 1)]
            out.append({"leader": leader, "partition": blocks})
        return out

    def scenario_leaders(self, scenario: tuple[int, ...], sync_views: int = 10) -> tuple[int, ...]:
        """Leaders of views 1..V (the scenario's), then of the synchronous views, in rotation among
        the untwinned replicas."""
        leaders = tuple(self.elements[x][0] for x in scenario)
        honest = list(range(self.twins, self.n)) or list(range(self.n))
        return leaders + tuple(honest[i % len(honest)] for i in range(sync_views + 2 * self.n))

    def scenario(self, scenario: tuple[int, ...], rules: str = "hotstuff", sync_views: int = 10) -> Scenario:
        leaders = self.scenario_leaders(scenario, sync_views)
        partitions = [list(self.elements[x][1]) for x in scenario]
        return Scenario.make(
            self.n, rules=rules, twins=tuple(range(self.twins)), leaders=leaders, network=semantics(),
            adversary={"name": "partitions", "params": {"partitions": partitions}},
        )


# ----------------------------------------------------------------------------- execution


def _delivery_key(envelope, view: int) -> tuple:
    """The Twins driver's order of deliveries: lowest view first, then the deterministic event
    order (unique among messages in flight: a node sends one message of a kind per view and block)."""
    return (view, envelope.dst, envelope.src, envelope.seq, message_key(envelope.message))


def _next_event(model: SystemModel, network: FaultyNetwork, state, memo: dict):
    """The Twins driver's choice, computed straight from the in-flight set (the same choice as
    filtering `enabled_events` through the partition adversary, minus the pointless drops): the
    admitted delivery of the lowest view, ties by the deterministic event order; when nothing is
    deliverable, the timeout of the node in the lowest view. Cut messages simply stay in flight.
    `memo` caches, per envelope, its sort key (or None when cut)."""
    best = None
    best_key = None
    for envelope in state.in_flight:
        entry = memo.get(id(envelope))  # by identity: hashing an envelope hashes its whole message
        if entry is not None and entry[0] is envelope:
            key = entry[1]
        else:
            view = message_view(envelope.message)
            key = None if network._cut(envelope, view) else _delivery_key(envelope, view)
            memo[id(envelope)] = (envelope, key)
        if key is not None and (best_key is None or key < best_key):
            best, best_key = envelope, key
    if best is not None:
        return Deliver(best)
    timer = None
    for node, behaviour in enumerate(model.behaviours):
        view = behaviour.timer_view(state.nodes[node])
        if view is not None and (timer is None or (view, node) < timer):
            timer = (view, node)
    return FireTimeout(timer[1]) if timer is not None else None


@dataclass
class TwinsResult:
    scenario: tuple[int, ...]
    safety: str | None  # violated property name
    reason: str | None
    live: bool
    steps: int
    events: list = field(default_factory=list, repr=False)

    def to_json(self) -> dict:
        return {"scenario": list(self.scenario), "safety": self.safety, "reason": self.reason, "live": self.live, "steps": self.steps}


@dataclass(frozen=True)
class TwinsBatch:
    """Scenarios of one space to execute together: the unit of work an executor ships."""

    space: TwinsSpace
    rules: str
    sync_views: int
    scenarios: tuple[tuple[int, ...], ...]
    # Remember node steps across scenarios: worth it when they share histories (enumeration in
    # order), a net cost for uniform samples (about one step in eight recurs). Speed only.
    remember_steps: bool = True


@cyclic_gc_paused
def run_batch(batch: TwinsBatch) -> list[TwinsResult]:
    """The batch's results in its order, computed by this process's shared executor in
    lexicographic order (neighbours share the longest prefixes); each result is exactly
    `execute`'s."""
    executor = shared_executor(batch.space, batch.rules, batch.sync_views, batch.remember_steps)
    order = sorted(range(len(batch.scenarios)), key=batch.scenarios.__getitem__)
    results: list = [None] * len(order)
    for i in order:
        results[i] = executor.run(batch.scenarios[i])
    return results


def batches(space: TwinsSpace, scenarios, rules: str, sync_views: int, size: int = 64,
            remember_steps: bool = True) -> Iterator[TwinsBatch]:
    chunk: list[tuple[int, ...]] = []
    for scenario in scenarios:
        chunk.append(scenario)
        if len(chunk) == size:
            yield TwinsBatch(space, rules, sync_views, tuple(chunk), remember_steps)
            chunk = []
    if chunk:
        yield TwinsBatch(space, rules, sync_views, tuple(chunk), remember_steps)


def _run_over(nodes, honest, views: int, sync_views: int, horizon: int | None) -> tuple[int | None, bool]:
    """(horizon, whether the run is over): the horizon is set, sync_views views after the first
    honest view past the scenario's; the run is over once every honest replica has passed it (not
    live) or has committed a block of a view after the scenario's (live)."""
    if horizon is None:
        top = max((nodes[i].view for i in honest), default=0)
        if top > views:
            horizon = top + sync_views
    if horizon is not None and min(nodes[i].view for i in honest) > horizon:
        return horizon, True
    for i in honest:
        committed = nodes[i].committed
        if not committed or committed[-1].view <= views:
            return horizon, False
    return horizon, True


@cyclic_gc_paused
def execute(space: TwinsSpace, scenario: tuple[int, ...], rules: str = "hotstuff", sync_views: int = 10,
            max_steps: int | None = None, keep_events: bool = False, properties=SAFETY) -> TwinsResult:
    """Run one Twins scenario on the spec and judge it. The run stops at a safety violation, once
    every honest replica has committed a block of a view after the scenario's views (live), or when
    every honest replica has passed view V + sync_views (not live)."""
    views = len(scenario)
    model = space.scenario(scenario, rules, sync_views).model()
    network = model.adversary
    engine = replace(model, adversary=None)  # the driver applies the partitions itself
    judge = Judge(engine, properties)
    state = engine.initial_state()
    horizon = None  # as in fuzz.execute_plan: sync_views views after GST (first honest view > V)
    honest = engine.honest_nodes
    budget = max_steps if max_steps is not None else 40 * (views + sync_views) * space.node_count + 200
    applied = []
    memo: dict = {}
    steps = 0
    violation = None
    while steps < budget:
        horizon, finished = _run_over(state.nodes, honest, views, sync_views, horizon)
        if finished:
            break
        event = _next_event(engine, network, state, memo)
        if event is None:
            break
        after, outcome = engine.apply(state, event)
        if after is state:
            break  # stuck: the driver would choose this no-op forever
        steps += 1
        if keep_events:
            applied.append(event)
        violation = judge.step(state, after, outcome)
        state = after
        if violation is not None:
            break
    live = all(state.nodes[i].committed and state.nodes[i].committed[-1].view > views for i in honest)
    return TwinsResult(scenario, violation and violation[0], violation and violation[1], live, steps, applied)


# ----------------------------------------------------------------------------- shared execution
#
# `execute` runs one scenario from scratch; `TwinsExecutor.run` gives exactly the same result
# (verdict, reason, liveness, step count) while sharing work between the scenarios of one space,
# rules and sync_views, in two exact ways:
#
# - A trie of the questions a run asks. A run is a deterministic function of the answers to the
#   questions it asks about its scenario: the leader of a scenario view (asked by the spec through
#   the config's schedule) and whether the partition of a scenario view cuts a link (asked by the
#   driver as each message is sent); views after V are the same for every scenario of V views.
#   Every run of V views follows, from one root, a path of the first-time questions it asks,
#   branching on their answers; the run's result is kept at the path's end, and resumable
#   positions (system state, judge, step count, admitted deliveries) at some points along it. A
#   new scenario walks the trie answering each question itself: if it reaches a result, that is
#   its result (it asked nothing any earlier run did not, and answered alike); otherwise it resumes
#   from the last position on its path and runs on, extending the trie. Positions are kept at the
#   start of the iteration that asks a question when a second answer to it turns up (a branch), or
#   that first asks about a higher view on a path walked before (a view boundary, as prefix
#   sharing would); a path no earlier run took gets none (for uniform samples, most paths).
#   This subsumes sharing by scenario prefix: scenarios that differ only in what no message ever
#   asked (a leader never consulted, a link never used) share the whole run.
# - Remembered transitions. A delivery to an honest node, or its timeout, changes only that node's
#   state and adds what it sent: a pure function of (config, rules, node state, message). Within
#   one space and rules the config differs between scenarios only in its leaders, so a transition
#   is remembered with the leaders it asked for and reused when the current scenario names the same
#   leaders for those views (model_check's packed states do the same for one model).


class _LeaderLog:
    """A scenario's leader schedule (ExplicitSchedule's semantics) that reports each question about
    a scenario view's leader to the current run, and, while `asked` is a list, notes every view
    asked (for remembered transitions)."""

    __slots__ = ("inner", "leaders", "views", "run", "asked", "questions")

    def __init__(self, leaders: tuple[int, ...], views: int) -> None:
        self.inner = ExplicitSchedule(leaders)
        self.leaders = leaders
        self.views = views  # views past the scenario's are led alike in every scenario of its length
        self.run: _Run | None = None
        self.asked: list | None = None
        self.questions = tuple((view, -1, -1) for view in range(views + 1))  # "who leads view v?"

    def leader(self, replicas, view):
        if self.asked is not None:
            self.asked.append(view)
        if 1 <= view <= len(self.leaders):  # ExplicitSchedule.leader, inlined (a test compares them)
            if view <= self.views and self.run is not None:
                question = self.questions[view]
                if question not in self.run.answered:
                    self.run.ask(question)
            return self.leaders[view - 1]
        return replicas[(view - 1) % len(replicas)]

    def named_leaders(self) -> tuple[int, ...]:
        return self.inner.named_leaders()


class _RememberedTransitions:
    """Transitions of honest nodes (a delivery to a node, a node's timeout), each computed once by
    the spec's own `SystemModel.apply` on a state holding only that message in flight and no
    signatures, and remembered by (node state, envelope) together with the leaders the step asked
    for; reused when the current scenario names the same leaders for those views. The system
    successor is then rebuilt from what the step did: the node's new state, the envelopes it sent
    (added to those in flight, less the one delivered) and the signatures they carry (added to the
    ledger). That is exactly `apply` on the whole state, because a node's step reads only its own
    state and the message, and (unordered, non-duplicating network, no adversary: the Twins
    driver's) the system adds only what the step sent. Rejections and no-op timeouts are
    remembered alike.

    Node states are numbered by an `Interner` (by value, identity first: sibling scenarios reach
    equal states along different paths, so identity alone would miss most repeats). Cleared
    wholesale when full, which only costs recomputation."""

    __slots__ = ("limit", "hits", "_steps", "_number")

    def __init__(self, limit: int = 300_000) -> None:
        self.limit = limit
        self.hits = 0
        self._steps: dict = {}
        self._number = Interner()

    def apply(self, engine: SystemModel, schedule: _LeaderLog, state, event):
        """`engine.apply(state, event)`, for a Deliver or FireTimeout of an honest node."""
        delivery = event.__class__ is Deliver
        node = event.envelope.dst if delivery else event.node
        key = (self._number(state.nodes[node]), event.envelope if delivery else node)  # twins' states may be equal
        hit = self._steps.get(key)
        if hit is not None:
            for view, leader in hit[0]:
                if engine.config.leader(view) != leader:  # also asks the trie, as the step did
                    hit = None
                    break
        if hit is None:
            if len(self._steps) > self.limit:
                self._steps.clear()
                self._number.clear()
                key = (self._number(state.nodes[node]), key[1])
            alone = SystemState(state.nodes, frozenset((event.envelope,)) if delivery else frozenset(), frozenset(),
                                state.submitted, state.sent, state.adversary)
            schedule.asked = asked = []
            try:
                after, outcome = engine.apply(alone, event)
            finally:
                schedule.asked = None
            read = tuple((view, schedule.inner.leader(engine.config.replicas, view)) for view in dict.fromkeys(asked))
            if outcome.rejected is not None:
                outcome.rejected.with_traceback(None)  # kept for good: let it not hold the frames alive
            if after is alone:
                hit = (read, None, None, None, outcome)  # a no-op timeout: the system state itself
            else:
                changed = after.nodes[node] is not state.nodes[node]
                hit = (read, after.nodes[node] if changed else None, after.in_flight, after.signatures, outcome)
            self._steps[key] = hit
        else:
            self.hits += 1
        read, node_state, sent, signed, outcome = hit
        if sent is None:
            return state, outcome
        nodes = state.nodes
        if node_state is not None:
            nodes = nodes[:node] + (node_state,) + nodes[node + 1 :]
        in_flight = state.in_flight - {event.envelope} if delivery else state.in_flight
        if sent:
            in_flight = in_flight | sent
        signatures = state.signatures | signed if signed else state.signatures
        return SystemState(nodes, in_flight, signatures, state.submitted, state.sent, state.adversary), outcome


class _Node:
    """A point of the question trie: the first-time question asked next (None until known, and
    at a run's end), the points after each answer, a position to resume from here (a run standing
    at the start of the iteration that asks `question` first), and the result of a run ending here."""

    __slots__ = ("question", "children", "position", "result")

    def __init__(self) -> None:
        self.question: tuple | None = None
        self.children: dict = {}
        self.position: _Position | None = None
        self.result: tuple | None = None


@dataclass(frozen=True)
class _Position:
    """Where a run stood at the start of a driver iteration: enough to resume it."""

    state: object
    judge: Judge
    steps: int
    horizon: int | None
    queue: tuple  # the admitted deliveries in flight, as a heap of (sort key, envelope)


class _Trie:
    """The question trie of scenarios of one length, with its size; `TwinsExecutor` starts a new
    one when it outgrows its limits (which costs only sharing)."""

    __slots__ = ("root", "nodes", "positions")

    def __init__(self) -> None:
        self.root = _Node()
        self.nodes = 1
        self.positions = 0


def _answer(scenario_parts: tuple, leaders: tuple, question: tuple):
    view, a, b = question
    if a < 0:
        return leaders[view - 1]
    labels = scenario_parts[view - 1]
    return labels[a] != labels[b]


class _Run:
    """One scenario's run on the trie: answers its questions, follows (and grows) the trie with
    them, and keeps a position where the trie asks for one. The driver notes the start of every
    iteration (`begin`) before anything in it may ask a question."""

    __slots__ = ("trie", "parts", "leaders", "answered", "cursor", "top", "judge",
                 "start_node", "start_state", "start_steps", "start_horizon", "start_heap")

    def __init__(self, trie: _Trie, parts: tuple, leaders: tuple, node: _Node, answered: dict) -> None:
        self.trie = trie
        self.parts = parts
        self.leaders = leaders
        self.answered = answered
        self.cursor = node
        self.top = max((q[0] for q in answered), default=0)  # the highest view asked about so far
        self.judge: Judge | None = None
        self.start_node: _Node | None = None  # None while initialising: the root resumes from scratch
        self.start_state = self.start_steps = self.start_horizon = self.start_heap = None

    def begin(self, state, steps: int, horizon, heap: list) -> None:
        self.start_node, self.start_state, self.start_steps = self.cursor, state, steps
        self.start_horizon, self.start_heap = horizon, heap

    def ask(self, question: tuple):
        answered = self.answered
        if question in answered:
            return answered[question]
        answer = answered[question] = _answer(self.parts, self.leaders, question)
        node = self.cursor
        if node.question is None:
            node.question = question
        elif node.question != question:
            raise RuntimeError(f"Twins trie: a run asked {question} where an earlier one asked {node.question} (a nondeterministic run)")
        children = node.children
        child = children.get(answer)
        if child is None:
            if children:  # a second answer: a branch, which later scenarios may take too
                self._keep_position()
            child = children[answer] = _Node()
            self.trie.nodes += 1
        elif question[0] > self.top >= 1:  # a new view's first question, on a path walked before
            self._keep_position()
        if question[0] > self.top:
            self.top = question[0]
        self.cursor = child
        return answer

    def _keep_position(self) -> None:
        # Questions are asked before the iteration touches the judge or the delivery heap, so both
        # still hold what they held at the iteration's start.
        node = self.start_node
        if node is not None and node.position is None:
            node.position = _Position(self.start_state, self.judge.copy(), self.start_steps, self.start_horizon,
                                      tuple(self.start_heap))
            self.trie.positions += 1


def _admitted(run: _Run, views: int, envelopes) -> list:
    """The heap entries (sort key, envelope) of the `envelopes` their view's partition does not
    cut (a cut message stays in flight and is never delivered). Every question about a cut is asked
    first, in a canonical order: a set's iteration order must not shape the trie."""
    answered = run.answered
    entries = []
    new = []
    for envelope in envelopes:
        view = message_view(envelope.message)
        src, dst = envelope.src, envelope.dst
        question = None
        if 1 <= view <= views and src != dst:
            question = (view, src, dst) if src < dst else (view, dst, src)
            if question not in answered:
                new.append(question)
        entries.append((question, _delivery_key(envelope, view), envelope))
    if new:
        for question in sorted(set(new)):
            run.ask(question)
    return [(key, envelope) for question, key, envelope in entries if question is None or not answered[question]]


class TwinsExecutor:
    """Runs scenarios of one (space, rules, sync_views), sharing work between them (see above).
    `run(scenario)` equals `execute(space, scenario, rules, sync_views)` in every field.

    A trie grown past `max_nodes` points or `max_positions` kept positions is dropped and regrown
    (memory is bounded; only sharing is lost)."""

    def __init__(self, space: TwinsSpace, rules: str = "hotstuff", sync_views: int = 10, max_nodes: int = 400_000,
                 max_positions: int = 20_000, remember_steps: bool = True) -> None:
        self.space = space
        self.rules = rules
        self.sync_views = sync_views
        self.max_nodes = max_nodes
        self.max_positions = max_positions
        self.transitions = _RememberedTransitions() if remember_steps else None
        self._bases: dict[int, SystemModel] = {}  # views -> model of a scenario with that many views
        self._tries: dict[int, _Trie] = {}  # views -> the question trie of scenarios of that length
        # Figures, not results: steps not re-executed thanks to the trie, steps executed, and
        # scenarios whose whole run was found in the trie.
        self.resumed_steps = 0
        self.executed_steps = 0
        self.reused_results = 0

    def _engine(self, scenario: tuple[int, ...]) -> tuple[SystemModel, _LeaderLog]:
        views = len(scenario)
        base = self._bases.get(views)
        if base is None:
            model = self.space.scenario(scenario, self.rules, self.sync_views).model()
            if model.network.ordered or model.network.duplicating or not all(b == HONEST for b in model.behaviours):
                raise ValueError("the Twins executor runs honest nodes on an unordered, non-duplicating network")
            base = self._bases[views] = replace(model, adversary=None)
        schedule = _LeaderLog(self.space.scenario_leaders(scenario, self.sync_views), views)
        return replace(base, config=replace(base.config, leader_schedule=schedule)), schedule

    def _trie(self, views: int) -> _Trie:
        trie = self._tries.get(views)
        if trie is None or trie.nodes > self.max_nodes or trie.positions > self.max_positions:
            trie = self._tries[views] = _Trie()
        return trie

    @cyclic_gc_paused
    def run(self, scenario: tuple[int, ...]) -> TwinsResult:
        views = len(scenario)
        trie = self._trie(views)
        engine, schedule = self._engine(scenario)
        leaders, parts = schedule.leaders, tuple(self.space.elements[x][1] for x in scenario)

        # Walk the trie as far as this scenario's answers lead; resume from the last position on
        # the way (the root resumes from scratch), or take the result of a run that ended there.
        node, resume, path, resume_at = trie.root, trie.root, [], 0
        while node is not None:
            if node.result is not None:
                safety, reason, live, steps = node.result
                self.reused_results += 1
                self.resumed_steps += steps
                return TwinsResult(scenario, safety, reason, live, steps)
            if node.position is not None:
                resume, resume_at = node, len(path)
            if node.question is None:
                break
            answer = _answer(parts, leaders, node.question)
            path.append((node.question, answer))
            node = node.children.get(answer)
        run = schedule.run = _Run(trie, parts, leaders, resume, dict(path[:resume_at]))

        honest = engine.honest_nodes
        behaviours = engine.behaviours
        transitions = self.transitions
        sync_views = self.sync_views
        budget = 40 * (views + sync_views) * self.space.node_count + 200
        if resume.position is None:
            run.judge = judge = Judge(engine, SAFETY)
            state = engine.initial_state()
            heap = _admitted(run, views, state.in_flight)
            heapq.heapify(heap)
            steps, horizon = 0, None
        else:
            position = resume.position
            state, steps, horizon, heap = position.state, position.steps, position.horizon, list(position.queue)
            run.judge = judge = position.judge.copy()
            self.resumed_steps += steps
        first = steps
        violation = None
        # The heap holds the admitted deliveries in flight by `_delivery_key`, updated from the
        # difference between consecutive in-flight sets, so its least entry is exactly
        # `_next_event`'s choice without rescanning every message.
        while steps < budget:
            nodes = state.nodes
            horizon, finished = _run_over(nodes, honest, views, sync_views, horizon)
            if finished:
                break
            run.begin(state, steps, horizon, heap)
            if heap:
                event = Deliver(heap[0][1])
            else:
                timer = None
                for node_id, behaviour in enumerate(behaviours):
                    view = behaviour.timer_view(nodes[node_id])
                    if view is not None and (timer is None or (view, node_id) < timer):
                        timer = (view, node_id)
                if timer is None:
                    break
                event = FireTimeout(timer[1])
            after, outcome = engine.apply(state, event) if transitions is None else transitions.apply(engine, schedule, state, event)
            if after is state:
                break
            before, now = state.in_flight, after.in_flight
            sent = now - before
            delivered = event.__class__ is Deliver
            if len(now) != len(before) + len(sent) - delivered:
                # Not "the chosen message delivered, some sent" (say, one re-sent equal to the
                # message just delivered): rebuild the heap from the in-flight set.
                heap = _admitted(run, views, now)
                heapq.heapify(heap)
            else:
                entries = _admitted(run, views, sent)  # asks before the heap changes (see _Run)
                if delivered:
                    heapq.heappop(heap)
                for entry in entries:
                    heapq.heappush(heap, entry)
            steps += 1
            violation = judge.step(state, after, outcome)
            state = after
            if violation is not None:
                break
        self.executed_steps += steps - first
        live = all(state.nodes[i].committed and state.nodes[i].committed[-1].view > views for i in honest)
        result = TwinsResult(scenario, violation and violation[0], violation and violation[1], live, steps)
        run.cursor.result = (result.safety, result.reason, result.live, result.steps)
        return result


_EXECUTORS: OrderedDict = OrderedDict()


def shared_executor(space: TwinsSpace, rules: str, sync_views: int, remember_steps: bool = True) -> TwinsExecutor:
    """This process's executor for (space, rules, sync_views), so that consecutive batches in a
    worker keep sharing work; a few are kept, least recently used dropped."""
    key = (space, rules, sync_views, remember_steps)
    executor = _EXECUTORS.get(key)
    if executor is None:
        executor = _EXECUTORS[key] = TwinsExecutor(space, rules, sync_views, remember_steps=remember_steps)
        while len(_EXECUTORS) > 4:
            _EXECUTORS.popitem(last=False)
    _EXECUTORS.move_to_end(key)
    return executor
