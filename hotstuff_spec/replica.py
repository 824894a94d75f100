"""One honest Chained HotStuff replica as a pure state machine: step(config, rules, state, event).

Line numbers cite arXiv:1803.05069v6 (Yin et al., PODC 2019): Alg. 4 "Event-driven HotStuff"
(update, onCommit, onReceiveProposal, onReceiveVote, onPropose) and Alg. 5 "Code skeleton for a
Pacemaker" (updateQCHigh, onBeat, onNextSyncView, onReceiveNewView). Heights are views here.
Under rules with timeout certificates (two_chain.TWO_CHAIN) the same handlers also run Jolteon's
view change (FC 2022, Fig. 2; DiemBFT v4 names): a leader proposing on NEW-VIEWs attaches their TC,
and a vote is guarded by it (Rules.safe_to_vote).

A handler either returns (new state, effects) or raises an InvalidMessage subclass, in which case
the caller keeps the state it had: handlers validate everything before they build a new state.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import filterfalse

from .config import Config
from .encoding import UnencodableError, encode_canonical
from .errors import MalformedMessage, WrongSender
from .safety_rules import Rules
from .types import GENESIS, GENESIS_QC, QC, TC, Block, Command, NewView, Proposal, ReplicaId, View, Vote
from .validation import check_tc, check_view_in_range, is_int

# ----------------------------------------------------------------------------- events (inputs)


@dataclass(frozen=True, slots=True)
class Receive:
    """`message` delivered from authenticated `sender` (via node `via`, when identities are shared)."""

    sender: ReplicaId
    message: object
    via: int | None = None


@dataclass(frozen=True, slots=True)
class Timeout:
    """The local view timer of `view` expired (the pacemaker's onNextSyncView trigger)."""

    view: View


@dataclass(frozen=True, slots=True)
class Submit:
    """A client command for the mempool; it is proposed when this replica leads."""

    command: Command


Event = Receive | Timeout | Submit

# ----------------------------------------------------------------------------- effects (outputs)


@dataclass(frozen=True, slots=True)
class Send:
    to: ReplicaId
    message: object


@dataclass(frozen=True, slots=True)
class Broadcast:
    """To every replica, the sender included."""

    message: object


@dataclass(frozen=True, slots=True)
class Commit:
    """`block` is final here; its commands execute in order, after every earlier Commit."""

    block: Block

    @property
    def commands(self) -> tuple[Command, ...]:
        return self.block.commands


@dataclass(frozen=True, slots=True)
class SetTimer:
    """(Re)start the local timer for `view`; its expiry is delivered as Timeout(view)."""

    view: View


Effect = Send | Broadcast | Commit | SetTimer

# ----------------------------------------------------------------------------- state


@dataclass(frozen=True, slots=True)
class ReplicaState:
    """Variables of Alg. 4/5: vheight = last_voted_view, b_lock = locked, qc_high, b_exec = the last
    committed block, plus the pacemaker's view and the leader's vote and NEW-VIEW collections."""

    identity: ReplicaId
    view: View = 1
    last_voted_view: View = 0
    last_vote: Block | None = None
    locked: Block = GENESIS
    qc_high: QC = GENESIS_QC
    committed: tuple[Block, ...] = ()
    votes: frozenset[tuple[Block, object, ReplicaId]] = frozenset()  # (block, vote key, voter)
    new_views: frozenset[tuple] = frozenset()  # (view, sender), or (view, sender, its qc_high view) under TCs
    proposed_view: View = 0
    mempool: tuple[Command, ...] = ()

    @property
    def last_committed(self) -> Block:
        """b_exec."""
        return self.committed[-1] if self.committed else GENESIS


def states_differ(a: ReplicaState, b: ReplicaState) -> bool:
    """`a != b`, faster: field by field, each by identity first (a handler's new state shares every
    field it kept), the fields a step most often changes first, stopping at the first difference."""
    return (
        a.view != b.view or a.last_voted_view != b.last_voted_view or a.proposed_view != b.proposed_view
        or (a.votes is not b.votes and a.votes != b.votes)
        or (a.new_views is not b.new_views and a.new_views != b.new_views)
        or (a.qc_high is not b.qc_high and a.qc_high != b.qc_high)
        or (a.locked is not b.locked and a.locked != b.locked)
        or (a.committed is not b.committed and a.committed != b.committed)
        or (a.last_vote is not b.last_vote and a.last_vote != b.last_vote)
        or (a.mempool is not b.mempool and a.mempool != b.mempool)
        or a.identity != b.identity
    )


def initial_state(config: Config, rules: Rules, identity: ReplicaId) -> tuple[ReplicaState, tuple[Effect, ...]]:
    """Every replica starts in view 1; its leader proposes at once on the genesis QC (the n-f
    NEW-VIEW messages for view 1 would all carry the genesis QC, so they are implied)."""
    if not config.is_replica(identity):
        raise MalformedMessage(f"{identity!r} is not a replica of this configuration")
    state = ReplicaState(identity=identity)
    state, effects = _propose(config, rules, state, 1, GENESIS_QC)
    return state, (SetTimer(1), *effects)


def leader(config: Config, rules: Rules, view: View) -> ReplicaId:
    """getLeader() of Alg. 5 for a view change into `view`: who gets the NEW-VIEWs and may propose
    on them (the config's schedule under every election, leader_election.py)."""
    return rules.leader_election.leader(config, view)


def vote_collector(config: Config, rules: Rules, block: Block) -> ReplicaId:
    """getLeader() of Alg. 4 line 18 for a vote on `block`: the leader of the next view that
    extends it (the schedule's, or the one `block`'s chain elects: leader_election.py)."""
    return rules.leader_election.collector(config, block)


def leads(config: Config, rules: Rules, replica: ReplicaId, view: View, qc: QC) -> bool:
    """May `replica` propose in `view` on `qc`? The view-change leader may, on any QC (Alg. 5
    onReceiveNewView); so may the collector of the votes for qc's block, on the QC of the view
    before (Alg. 5 onBeat after line 25). Under the schedule both are Config.leader(view)."""
    return (rules.leader_election.leader(config, view) == replica
            or (qc.view + 1 == view and vote_collector(config, rules, qc.block) == replica))


# ----------------------------------------------------------------------------- dispatch


def step(config: Config, rules: Rules, state: ReplicaState, event: object) -> tuple[ReplicaState, tuple[Effect, ...]]:
    """Apply one event; raise InvalidMessage (state untouched) for input the protocol rejects."""
    if isinstance(event, Receive):
        if not config.is_replica(event.sender):
            raise WrongSender(f"sender {event.sender!r} is not a replica", sender=event.sender)
        message = event.message
        if isinstance(message, Proposal):
            return on_proposal(config, rules, state, event.sender, message)
        if isinstance(message, Vote):
            return on_vote(config, rules, state, event.sender, event.via, message)
        if isinstance(message, NewView):
            return on_new_view(config, rules, state, event.sender, message)
        raise MalformedMessage(f"unknown message kind {type(message).__name__}")
    if isinstance(event, Timeout):
        return on_timeout(config, rules, state, event.view)
    if isinstance(event, Submit):
        return on_submit(config, rules, state, event.command)
    raise MalformedMessage(f"unknown event kind {type(event).__name__}")


# ----------------------------------------------------------------------------- handlers


def on_proposal(config: Config, rules: Rules, state: ReplicaState, sender: ReplicaId, proposal: Proposal):
    """Alg. 4 lines 15-19, onReceiveProposal(b_new): vote if fresh and safe, then update(b_new).
    Under TCs the vote also needs DiemBFT v4 safe_to_vote (Jolteon Fig. 2, voting rule)."""
    block = proposal.block
    validation = config.validation
    validation.block_shape(config, block)
    validation.qc(config, rules, block.justify)
    if proposal.tc is not None:
        check_tc(config, rules, proposal.tc, block.view)
    if block.proposer != sender:
        raise WrongSender(f"replica {sender} sent a block proposed by {block.proposer}", sender=sender, claimed=block.proposer)
    if not leads(config, rules, sender, block.view, block.justify):
        raise WrongSender(f"replica {sender} does not lead view {block.view} on that chain", sender=sender,
                          claimed=leader(config, rules, block.view))
    check_view_in_range(config, block.view, max(state.view, block.justify.view + 1))

    # Line 16: the vote decision uses the lock held before update(b_new).
    votes_now = (
        block.view >= state.view
        and rules.is_fresh_vote(block.view, state.last_voted_view)
        and rules.safe_node(block, block.justify, state.locked)
        and rules.safe_to_vote(block, proposal.tc)
    )
    state, effects = _observe_qc(config, rules, state, block.justify)  # line 19: update(b_new)
    view, entered = _enter_view(state.view, block.view)  # the pacemaker follows the view's leader
    effects += entered
    if votes_now:
        state = _evolve(state, view=view, last_voted_view=block.view, last_vote=block)  # line 17
        effects += (Send(vote_collector(config, rules, block), Vote(block, state.identity)),)  # line 18
    elif entered:
        state = _evolve(state, view=view)
    return state, effects


def on_vote(config: Config, rules: Rules, state: ReplicaState, sender: ReplicaId, via: int | None, vote: Vote):
    """Alg. 4 lines 20-25, onReceiveVote: the next view's leader collects n-f votes into a QC,
    then (Alg. 5, onBeat) proposes on it."""
    _check_vote(config, rules, state, sender, vote)
    if vote_collector(config, rules, vote.block) != state.identity:
        return state, ()  # votes go to the next view's leader; not ours to count
    state, effects, formed = _collect_vote(config, rules, state, via, vote)
    if not formed:
        return state, effects
    state, proposed = _propose(config, rules, state, vote.block.view + 1, state.qc_high)
    return state, effects + proposed


def _check_vote(config: Config, rules: Rules, state: ReplicaState, sender: ReplicaId, vote: object) -> None:
    if not isinstance(vote, Vote):
        raise MalformedMessage(f"expected a Vote, got {type(vote).__name__}")
    validation = config.validation
    validation.block_shape(config, vote.block)
    validation.qc(config, rules, vote.block.justify)
    if not config.is_replica(vote.voter):
        raise MalformedMessage(f"vote from unknown voter {vote.voter!r}")
    if vote.voter != sender:
        raise WrongSender(f"replica {sender} sent a vote signed by {vote.voter}", sender=sender, claimed=vote.voter)
    check_view_in_range(config, vote.block.view, max(state.view, vote.block.justify.view + 1))


def _collect_vote(config: Config, rules: Rules, state: ReplicaState, via: int | None, vote: Vote):
    """Lines 21-25: count a (validated) vote; on a quorum, form the QC and observe it.
    Returns (state, effects, whether a QC was formed)."""
    block = vote.block
    if block.view <= state.qc_high.view:
        return state, (), False  # stale: a QC at least this high is known already
    entry = (block, rules.vote_key(vote.voter, via), vote.voter)
    if entry in state.votes:
        return state, (), False  # line 21: avoid duplicates
    votes = frozenset(e for e in state.votes if e[0].view > state.qc_high.view) | {entry}  # line 22
    for_block = [e for e in votes if e[0] == block]
    if len({e[1] for e in for_block}) < rules.quorum_size(config.n, config.f):  # line 23
        return _evolve(state, votes=votes), (), False
    qc = QC(view=block.view, block=block, voters=tuple(sorted({e[2] for e in for_block})))  # line 24
    state = _evolve(state, votes=frozenset(e for e in votes if e[0].view > block.view))
    state, effects = _observe_qc(config, rules, state, qc)  # line 25: updateQCHigh(qc)
    return state, effects, True


def on_new_view(config: Config, rules: Rules, state: ReplicaState, sender: ReplicaId, new_view: NewView):
    """Alg. 5 lines 11-12, onReceiveNewView: learn qc_high (and count a re-sent vote); the leader
    of the view proposes on the highest QC it holds once n-f replicas have entered the view. Under
    TCs each NEW-VIEW is a signed timeout (Jolteon Fig. 2, "upon receiving 2f+1 timeouts"; DiemBFT
    v4 process_remote_timeout) and the n-f of them form the TC the proposal carries."""
    if not is_int(new_view.view):
        raise MalformedMessage(f"NEW-VIEW view must be an integer, got {new_view.view!r}")
    config.validation.qc(config, rules, new_view.qc)
    if new_view.sender != sender:
        raise WrongSender(f"replica {sender} sent a NEW-VIEW signed by {new_view.sender!r}", sender=sender, claimed=new_view.sender)
    if new_view.qc.view >= new_view.view:
        raise MalformedMessage(f"NEW-VIEW for view {new_view.view} carries a QC of view {new_view.qc.view}, not an earlier one")
    check_view_in_range(config, new_view.view, max(state.view, new_view.qc.view + 1))
    vote = new_view.vote
    if vote is not None:
        _check_vote(config, rules, state, sender, vote)
        if vote.block.view >= new_view.view:
            raise MalformedMessage(f"NEW-VIEW for view {new_view.view} re-sends a vote of view {vote.block.view}")

    state, effects = _observe_qc(config, rules, state, new_view.qc)  # line 12: updateQCHigh
    view = new_view.view
    if leader(config, rules, view) != state.identity or view < state.view or state.proposed_view >= view:
        return state, effects
    if vote is not None and rules.new_view_carries_vote:
        state, collected, _ = _collect_vote(config, rules, state, None, vote)
        effects += collected
    if rules.timeout_certificates:
        entry = (view, sender, new_view.qc.view)  # the TC entry: a sender counts once, with its first report
        if any(e[0] == view and e[1] == sender for e in state.new_views):
            return state, effects
    else:
        entry = (view, sender)
        if entry in state.new_views:
            return state, effects
    new_views = frozenset(e for e in state.new_views if e[0] >= state.view) | {entry}
    state = _evolve(state, new_views=new_views)
    arrived = sorted(e for e in new_views if e[0] == view)
    if len(arrived) < rules.quorum_size(config.n, config.f):
        return state, effects
    tc = None
    if rules.timeout_certificates and state.qc_high.view + 1 != view:  # a QC of view - 1 needs no TC
        tc = TC(view, tuple(e[1] for e in arrived), tuple(e[2] for e in arrived))
    state = _evolve(state, new_views=frozenset(e for e in new_views if e[0] > view))
    state, proposed = _propose(config, rules, state, view, state.qc_high, tc)
    return state, effects + proposed


def on_timeout(config: Config, rules: Rules, state: ReplicaState, view: object):
    """Alg. 5 lines 9-10, onNextSyncView: give up on the view, enter the next one and send
    NEW-VIEW(qc_high) to its leader. A timer of a view already left is stale and ignored."""
    if not is_int(view):
        raise MalformedMessage(f"timeout view must be an integer, got {view!r}")
    if view != state.view or not rules.advance_on_timeout:
        return state, ()
    state, effects = _evolve(state, view=view + 1), (SetTimer(view + 1),)
    vote = None
    if rules.new_view_carries_vote and state.last_vote is not None and state.last_voted_view > state.qc_high.view:
        vote = Vote(state.last_vote, state.identity)
    message = NewView(view + 1, state.qc_high, state.identity, vote)
    return state, effects + (Send(leader(config, rules, view + 1), message),)


def on_submit(config: Config, rules: Rules, state: ReplicaState, command: object):
    """Queue a client command (once); it must have a canonical encoding, since it becomes part of
    a block's content hash."""
    try:
        encode_canonical(command)
    except UnencodableError as error:
        raise MalformedMessage(str(error)) from None
    if command in state.mempool:
        return state, ()
    return _evolve(state, mempool=state.mempool + (command,)), ()


# ----------------------------------------------------------------------------- internals


def _evolve(state: ReplicaState, *, view: View | None = None, last_voted_view: View | None = None,
            last_vote: Block | None = None, locked: Block | None = None, qc_high: QC | None = None,
            committed: tuple[Block, ...] | None = None, votes: frozenset | None = None,
            new_views: frozenset | None = None, proposed_view: View | None = None,
            mempool: tuple[Command, ...] | None = None) -> ReplicaState:
    """`dataclasses.replace(state, ...)` for the fields given (handlers never set one to None),
    without replace's generic per-field overhead; handlers gather a step's changes into as few
    of these as they can."""
    return ReplicaState(
        state.identity,
        state.view if view is None else view,
        state.last_voted_view if last_voted_view is None else last_voted_view,
        state.last_vote if last_vote is None else last_vote,
        state.locked if locked is None else locked,
        state.qc_high if qc_high is None else qc_high,
        state.committed if committed is None else committed,
        state.votes if votes is None else votes,
        state.new_views if new_views is None else new_views,
        state.proposed_view if proposed_view is None else proposed_view,
        state.mempool if mempool is None else mempool,
    )


def _observe_qc(config: Config, rules: Rules, state: ReplicaState, qc: QC):
    """Alg. 4 lines 1-10, update: updateQCHigh (one-chain), lock b' (two-chain), commit b
    (three-chain); then sync the pacemaker to the view after the QC (a QC proves the view ended)."""
    locked = rules.lock_update(state.locked, qc)
    qc_high = rules.update_qc_high(state.qc_high, qc)
    committed, mempool, effects = state.committed, state.mempool, ()
    target = rules.commit_rule(qc)
    if target is not None:
        committed, mempool, effects = _commit(state, target)
    view, entered = _enter_view(state.view, qc.view + 1)
    # A speed detail: the rules hand back the value they were given when it stays, so identity
    # spots a QC that changes nothing and the state is not rebuilt; an equal new object would do.
    if locked is state.locked and qc_high is state.qc_high and committed is state.committed and not entered:
        return state, effects
    state = _evolve(state, view=view, locked=locked, qc_high=qc_high, committed=committed, mempool=mempool)
    return state, effects + entered


def _commit(state: ReplicaState, target: Block):
    """Alg. 4 lines 11-14, onCommit: commit `target` and its uncommitted ancestors, oldest first.
    Returns the new (committed, mempool) and the Commit effects."""
    last = state.last_committed
    if target.view <= last.view:
        return state.committed, state.mempool, ()
    newly = []
    for block in target.ancestors():
        if block.view <= last.view:
            break
        newly.append(block)
    newly.reverse()
    done = {command for block in newly for command in block.commands}
    mempool = tuple(filterfalse(done.__contains__, state.mempool)) if done else state.mempool
    return state.committed + tuple(newly), mempool, tuple(Commit(block) for block in newly)


def _enter_view(current: View, view: View) -> tuple[View, tuple[Effect, ...]]:
    """The pacemaker's view after entering `view` from `current` (it only moves forward), and the
    timer that starts when it moves."""
    if view <= current:
        return current, ()
    return view, (SetTimer(view),)


def _pending_commands(state: ReplicaState, parent: Block) -> tuple[Command, ...]:
    """Mempool commands not already in the uncommitted chain that a new block would extend."""
    in_chain = set()
    floor = state.last_committed.view
    for block in parent.ancestors():
        if block.view <= floor:
            break
        in_chain.update(block.commands)
    return tuple(filterfalse(in_chain.__contains__, state.mempool))


def _propose(config: Config, rules: Rules, state: ReplicaState, view: View, qc: QC, tc: TC | None = None):
    """Alg. 4 lines 26-29, onPropose (via Alg. 5 onBeat): as leader of `view`, once, extend the
    block of `qc` with pending commands and broadcast it, with the TC `tc` for `view` if given
    (Jolteon Fig. 2, "propose with the TC"; DiemBFT v4 process_new_round_event)."""
    if not leads(config, rules, state.identity, view, qc) or state.proposed_view >= view or state.view > view:
        return state, ()
    commands = _pending_commands(state, qc.block)[: config.batch_size]
    block = Block(parent=qc.block, view=view, commands=commands, justify=qc, proposer=state.identity)
    view_now, effects = _enter_view(state.view, view)
    state = _evolve(state, view=view_now, proposed_view=view)
    return state, effects + (Broadcast(Proposal(block, tc)),)
