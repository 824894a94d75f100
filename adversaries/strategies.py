"""Byzantine replica strategies: values with the `Behaviour` interface that plug into SystemModel.

Every strategy here keeps an honest *core* (a `ReplicaState` driven by `replica.step` with the
model's Rules): it tracks views, QCs and the mempool exactly as an honest replica would, and the
strategy then rewrites the core's effects (equivocate, double vote, fork on a stale QC, forget,
jump, mutate). The core is what makes a Byzantine replica plausible: it only ever sends QCs and
blocks it holds, and it signs only as its own identity, so `system.check_unforged` never fires.

Conventions (what the model checker, the fuzzers and the swarm rely on):
- a strategy is a frozen dataclass; its parameters are JSON values (tuples arrive from JSON as
  lists and are normalised), so a scenario file names it as {"strategy": NAME, "params": {...}};
- its per-node state is a small hashable value (`ByzState`), deterministic in the events;
- `choices(state)` lists the spontaneous actions it may take now (at most one or two, to keep the
  model checker's branching small); deterministic strategies have none.
- randomness (the ByzzFuzz-style mutator) comes from `random.Random` seeded with a string built
  from the strategy's seed and the view, never from Python's salted `hash`.
"""

from __future__ import annotations

import random
from collections.abc import Hashable
from dataclasses import dataclass, field, replace

from hotstuff_spec import GENESIS, QC, Block, Broadcast, Config, NewView, Proposal, ReplicaState, Rules, Send, SetTimer, Vote
from hotstuff_spec.replica import initial_state, leader, step, vote_collector
from hotstuff_spec.types import extends


@dataclass(frozen=True, slots=True)
class ByzState:
    """A Byzantine node's state: its honest core plus a small strategy-specific memo."""

    core: ReplicaState
    memo: tuple = ()


def _tuple(value) -> tuple | None:
    if value is None:
        return None
    return tuple(int(v) for v in value)


def _chain_commands(block: Block) -> set:
    return {c for b in block.ancestors() for c in b.commands}


def _stale_qc(qc: QC, depth: int) -> QC:
    """Walk `depth` QCs back along the justify chain of `qc` (stopping at genesis)."""
    for _ in range(depth):
        justify = qc.block.justify
        if justify is None:
            break
        qc = justify
    return qc


def _alternative(core: ReplicaState, block: Block, depth: int) -> Block | None:
    """A block of the same view and proposer that conflicts with `block`, built only from what the
    core holds: on a QC `depth` steps older (a fork), else with other commands (never a command
    already in the chain, which would make Validity fail for a reason no protocol can prevent)."""
    stale = _stale_qc(block.justify, depth)
    if stale != block.justify:
        taken = _chain_commands(stale.block)
        commands = tuple(c for c in block.commands if c not in taken)
        return Block(parent=stale.block, view=block.view, commands=commands, justify=stale, proposer=block.proposer)
    if block.commands:
        return Block(parent=block.parent, view=block.view, commands=(), justify=block.justify, proposer=block.proposer)
    taken = _chain_commands(block.parent)
    for command in core.mempool:
        if command not in taken:
            return Block(parent=block.parent, view=block.view, commands=(command,), justify=block.justify, proposer=block.proposer)
    return None


class _Byzantine:
    """Shared plumbing: run the honest core, then let the strategy rewrite its effects."""

    honest = False
    name = "byzantine"

    # -- Behaviour interface

    def init(self, config: Config, rules: Rules, identity: int):
        core, effects = initial_state(config, rules, identity)
        return self.rewrite(config, rules, ByzState(core), ByzState(core), tuple(effects), None)

    def receive(self, config: Config, rules: Rules, state: ByzState, event: object):
        core, effects = step(config, rules, state.core, event)  # InvalidMessage: state untouched
        return self.rewrite(config, rules, state, replace(state, core=core), tuple(effects), event)

    def choices(self, config: Config, rules: Rules, state: ByzState) -> tuple[Hashable, ...]:
        return ()

    def act(self, config: Config, rules: Rules, state: ByzState, choice: Hashable):
        raise ValueError(f"strategy {self.name} has no action {choice!r}")

    def timer_view(self, state: ByzState):
        return state.core.view

    # -- for subclasses

    def rewrite(self, config, rules, before: ByzState, after: ByzState, effects: tuple, event):
        return after, effects


def _own_proposal(effect, identity: int) -> Block | None:
    if isinstance(effect, Broadcast) and isinstance(effect.message, Proposal) and effect.message.block.proposer == identity:
        return effect.message.block
    return None


@dataclass(frozen=True)
class EquivocatingLeader(_Byzantine):
    """In every view it leads, sends conflicting proposals to different replicas.

    Replicas in `split` (default: the lowest-numbered other replica) get the honest proposal; all
    others get a conflicting block of the same view: one built on a QC `depth` steps older than the
    honest one (a fork below recent locks), or, when there is no older QC, one with different
    commands. With `vote_both`, it signs both blocks and sends both votes to the next leader.
    With `withhold`, the others get nothing: the proposal is shown to the `split` replicas only.
    With `abstain` it never votes; with `stale_new_view` its NEW-VIEW messages report the QC one
    step below its highest (and re-send no vote): together with `withhold`, the QC it formed stays
    hidden from everyone but `split` (the "hidden lock" attack on two-phase HotStuff).
    """

    split: tuple[int, ...] | None = None
    depth: int = 3
    vote_both: bool = True
    withhold: bool = False
    abstain: bool = False
    stale_new_view: bool = False
    name: str = field(default="equivocating-leader", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "split", _tuple(self.split))

    def rewrite(self, config, rules, before, after, effects, event):
        me = after.core.identity
        out = []
        for effect in effects:
            message = getattr(effect, "message", None)
            if self.abstain and isinstance(message, Vote):
                continue
            if self.stale_new_view and isinstance(message, NewView):
                older = _stale_qc(message.qc, 1)
                if older.view < message.view:
                    out.append(replace(effect, message=NewView(message.view, older, message.sender, None)))
                continue
            block = _own_proposal(effect, me)
            others = [r for r in config.replicas if r != me]
            first = set(self.split) if self.split is not None else set(others[:1])
            if block is not None and self.withhold:
                out.extend(Send(r, message) for r in config.replicas if r in first or r == me)
                continue
            other = _alternative(after.core, block, self.depth) if block is not None else None
            if other is None:
                out.append(effect)
                continue
            for replica in config.replicas:
                chosen = block if (replica in first or replica == me) else other
                out.append(Send(replica, replace(message, block=chosen)))  # the fork keeps the proposal's TC, if any
            if self.vote_both and not self.abstain:
                nxt = vote_collector(config, rules, block)
                out.append(Send(nxt, Vote(block, me)))
                out.append(Send(nxt, Vote(other, me)))
        return after, tuple(out)


@dataclass(frozen=True)
class DoubleVoter(_Byzantine):
    """Votes for every well-formed proposal it receives, in any view, whatever its lock or its
    earlier votes (it signs two blocks of one view whenever it sees two), and keeps the honest
    core's view and QC tracking otherwise."""

    name: str = field(default="double-voter", init=False)

    def rewrite(self, config, rules, before, after, effects, event):
        message = getattr(event, "message", None)
        if not isinstance(message, Proposal):
            return after, effects
        block = message.block
        vote = Send(vote_collector(config, rules, block), Vote(block, after.core.identity))
        if any(isinstance(e, Send) and e.message == vote.message for e in effects):
            return after, effects
        return after, effects + (vote,)


@dataclass(frozen=True)
class StaleQCForker(_Byzantine):
    """When it leads, proposes on an older QC than its highest: a fork that only replicas ignoring
    their lock, or not yet locked, will vote for.

    pick="chain": at once, on the QC `depth` steps back along the justify chain of its highest QC.
    pick="choice": it remembers the `keep` highest QCs it has seen (in proposals, NEW-VIEWs and its
    own quorums) and, while it is in a view it leads and has not proposed, offers the spontaneous
    actions ("propose", k) = propose on the k-th highest of them (the model checker branches on
    at most `keep` choices; the random walk picks one).
    pick="conflict": at once, on the highest remembered QC whose block is not on the chain of its
    highest QC (a fork off the current chain; its highest QC when there is none).
    With `vote_fork` it also signs its fork and sends that vote to the next leader."""

    depth: int = 2
    pick: str = "chain"
    keep: int = 4
    vote_fork: bool = True
    name: str = field(default="stale-qc-forker", init=False)

    def __post_init__(self) -> None:
        if self.pick not in ("chain", "choice", "conflict"):
            raise ValueError(f"pick must be 'chain', 'choice' or 'conflict', got {self.pick!r}")

    def _fork(self, config, core: ReplicaState, view: int, qc: QC) -> Block:
        taken = _chain_commands(qc.block)
        commands = tuple(c for c in core.mempool if c not in taken)[: config.batch_size]
        return Block(parent=qc.block, view=view, commands=commands, justify=qc, proposer=core.identity)

    def _send_fork(self, config, rules, core: ReplicaState, view: int, qc: QC) -> tuple:
        fork = self._fork(config, core, view, qc)
        vote = (Send(vote_collector(config, rules, fork), Vote(fork, core.identity)),) if self.vote_fork else ()
        return (Broadcast(Proposal(fork)),) + vote

    def rewrite(self, config, rules, before, after, effects, event):
        me = after.core.identity
        if self.pick == "chain":
            out = []
            for effect in effects:
                block = _own_proposal(effect, me)
                if block is None:
                    out.append(effect)
                    continue
                out.extend(self._send_fork(config, rules, after.core, block.view, _stale_qc(block.justify, self.depth)))
            return after, tuple(out)
        pending, known = (after.memo or (0, ()))
        seen = [after.core.qc_high]
        message = getattr(event, "message", None)
        if isinstance(message, Proposal) and isinstance(message.block.justify, QC):
            seen.append(message.block.justify)
        if isinstance(message, NewView) and isinstance(message.qc, QC):
            seen.append(message.qc)
        out = []
        for effect in effects:
            block = _own_proposal(effect, me)
            if block is None:
                out.append(effect)
            else:
                pending = block.view  # hold the proposal: the choice comes as an action
        by_view = {qc.view: qc for qc in known}
        for qc in seen:
            by_view.setdefault(qc.view, qc)
        known = tuple(by_view[v] for v in sorted(by_view, reverse=True)[: self.keep])
        if self.pick == "conflict" and pending == after.core.view:
            top = after.core.qc_high.block
            fork = next((qc for qc in known if not extends(top, qc.block)), after.core.qc_high)
            out.extend(self._send_fork(config, rules, after.core, pending, fork))
            pending = 0
        return replace(after, memo=(pending, known)), tuple(out)

    def choices(self, config, rules, state):
        if self.pick != "choice" or not state.memo:
            return ()
        pending, known = state.memo
        if pending != state.core.view:
            return ()
        return tuple(("propose", k) for k in range(len(known)))

    def act(self, config, rules, state, choice):
        pending, known = state.memo
        if not (isinstance(choice, tuple) and choice[0] == "propose" and pending == state.core.view and 0 <= choice[1] < len(known)):
            raise ValueError(f"stale-qc-forker has no action {choice!r} now")
        return replace(state, memo=(0, known)), self._send_fork(config, rules, state.core, pending, known[choice[1]])


@dataclass(frozen=True)
class Amnesia(_Byzantine):
    """Forgets its lock and its last vote ("lost state" in Twins): after every vote when `auto`,
    and as a spontaneous action ("forget",) whenever it has something to forget."""

    auto: bool = True
    name: str = field(default="amnesia", init=False)

    @staticmethod
    def _forget(core: ReplicaState) -> ReplicaState:
        return replace(core, locked=GENESIS, last_voted_view=0, last_vote=None)

    def rewrite(self, config, rules, before, after, effects, event):
        if self.auto and any(isinstance(e, Send) and isinstance(e.message, Vote) for e in effects):
            return replace(after, core=self._forget(after.core)), effects
        return after, effects

    def choices(self, config, rules, state):
        core = state.core
        if core.locked != GENESIS or core.last_voted_view != 0:
            return (("forget",),)
        return ()

    def act(self, config, rules, state, choice):
        if choice != ("forget",):
            raise ValueError(f"amnesia has no action {choice!r}")
        return replace(state, core=self._forget(state.core)), ()


@dataclass(frozen=True)
class ViewJumper(_Byzantine):
    """Jumps ahead: as a spontaneous action ("jump",) (once per view) it leaves its view for the next
    one it leads at least `distance` views ahead (within the view window), proposes there on its
    highest QC, and sends NEW-VIEW for that view to everyone, dragging honest replicas forward."""

    distance: int = 2
    name: str = field(default="view-jumper", init=False)

    def _target(self, config: Config, rules: Rules, core: ReplicaState) -> int | None:
        start = core.view + max(1, self.distance)
        for view in range(start, min(start + 4 * config.n, core.view + config.view_window)):
            if leader(config, rules, view) == core.identity:
                return view
        return None

    def choices(self, config, rules, state):
        core = state.core
        if state.memo == (core.view,):
            return ()
        return (("jump",),) if self._target(config, rules, core) is not None else ()

    def act(self, config, rules, state, choice):
        if choice != ("jump",):
            raise ValueError(f"view-jumper has no action {choice!r}")
        core = state.core
        target = self._target(config, rules, core)
        if target is None:
            return state, ()
        qc = core.qc_high
        taken = _chain_commands(qc.block)
        commands = tuple(c for c in core.mempool if c not in taken)[: config.batch_size]
        block = Block(parent=qc.block, view=target, commands=commands, justify=qc, proposer=core.identity)
        core = replace(core, view=target, proposed_view=target)
        effects = (SetTimer(target), Broadcast(Proposal(block)), Broadcast(NewView(target, qc, core.identity)))
        return ByzState(core, (target,)), effects


@dataclass(frozen=True)
class SmallScopeMutator(_Byzantine):
    """ByzzFuzz-style process faults: in the views listed in `views` (all views when empty), each
    message the honest core sends is mutated with probability `rate` by one small-scope mutation:
    "view" (NEW-VIEW view ±1; a vote moved to the voted block's parent), "payload" (a proposal with
    other commands or on an older QC) or "omit" (a broadcast or send reaching only some recipients).
    Decisions come from random.Random(f"{seed}:{view}:{index}"): deterministic, process-stable."""

    seed: int = 0
    views: tuple[int, ...] = ()
    rate: float = 1.0
    mutations: tuple[str, ...] = ("view", "payload", "omit")
    name: str = field(default="mutator", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "views", _tuple(self.views) or ())
        object.__setattr__(self, "mutations", tuple(str(m) for m in self.mutations))
        unknown = [m for m in self.mutations if m not in ("view", "payload", "omit")]
        if unknown:
            raise ValueError(f"unknown mutations {unknown}; known: view, payload, omit")

    def rewrite(self, config, rules, before, after, effects, event):
        core = after.core
        if self.views and core.view not in self.views:
            return after, effects
        out = []
        for index, effect in enumerate(effects):
            if not isinstance(effect, (Send, Broadcast)) or not self.mutations:
                out.append(effect)
                continue
            rng = random.Random(f"{self.seed}:{core.view}:{before.core.view}:{index}:{len(core.votes)}:{len(core.committed)}")
            if rng.random() >= self.rate:
                out.append(effect)
                continue
            out.extend(self._mutate(config, core, effect, rng.choice(self.mutations), rng))
        return after, tuple(out)

    @staticmethod
    def _mutate(config: Config, core: ReplicaState, effect, mutation: str, rng: random.Random) -> list:
        message = effect.message
        if mutation == "omit":
            targets = list(config.replicas) if isinstance(effect, Broadcast) else [effect.to]
            keep = [r for r in targets if rng.random() < 0.5]
            return [Send(r, message) for r in keep]
        if mutation == "view":
            if isinstance(message, NewView):
                view = message.view + rng.choice((-1, 1))
                return [replace(effect, message=NewView(view, message.qc, message.sender, message.vote))]
            if isinstance(message, Vote) and message.block.parent is not None and message.block.parent != GENESIS:
                return [replace(effect, message=Vote(message.block.parent, message.voter))]
            return [effect]
        if isinstance(message, Proposal):  # payload
            other = _alternative(core, message.block, 1)
            return [replace(effect, message=replace(effect.message, block=other))] if other is not None else [effect]
        return [effect]


STRATEGIES = {
    "equivocating-leader": EquivocatingLeader,
    "double-voter": DoubleVoter,
    "stale-qc-forker": StaleQCForker,
    "amnesia": Amnesia,
    "view-jumper": ViewJumper,
    "mutator": SmallScopeMutator,
}
