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
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from math import factorial

from infrastructure.errors import InputError

from .network import semantics
from .scenario import Scenario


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

