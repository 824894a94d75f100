"""The whole system as one pure transition system: nodes, in-flight messages, signatures, adversary.

The model checker, the fuzzers and the swarm all drive this one model through
`SystemModel.enabled_events(state)` and `SystemModel.apply(state, event)`. What varies between
them is a value given to the model: the `Rules` of honest nodes, each node's `Behaviour` (honest,
silent, or a Byzantine strategy from `adversaries`), node identities (two nodes sharing one
identity are Twins), the `NetworkSemantics` and an optional `NetworkAdversary`.

Whether a transition changed anything is said explicitly, in the `Outcome` that `apply` returns
(`changed`, `changed_nodes`), and means value equality: `outcome.changed` is `after != before`.
This explicit channel sits at the system level, not in `replica.step`, so that the spec keeps its
`step(config, rules, state, event) -> (state, effects)` shape, and so that the answer is the same
for every `Behaviour`, including Byzantine strategies that build a new but equal state. The model
may hand back the very object it was given when nothing changed, but that is a speed detail no
driver relies on.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, replace
from typing import Protocol

from .config import Config
from .errors import InvalidMessage
from .replica import Broadcast, Effect, Receive, ReplicaState, Send, Submit, Timeout, initial_state, states_differ, step
from .safety_rules import HOTSTUFF, Rules
from .types import QC, TC, Block, Command, NewView, Proposal, ReplicaId, View, Vote, is_genesis_qc

NodeId = int
Signature = tuple[ReplicaId, View, str]  # (voter, view, block id): a vote that was signed
# Under timeout certificates a NEW-VIEW is a signed timeout too, kept in the same ledger as
# (sender, -view, "timeout@<its qc_high view>"): the negative view keeps it apart from every vote
# (vote properties skip views below 0), the tag says what was signed.
TIMEOUT_TAG = "timeout@"


def timeout_signature(sender: ReplicaId, view: View, high_qc_view: View) -> Signature:
    """The ledger entry of `sender`'s signed timeout for `view` reporting a QC of `high_qc_view`."""
    return (sender, -view, f"{TIMEOUT_TAG}{high_qc_view}")

# ----------------------------------------------------------------------------- node behaviours


class Behaviour(Protocol):
    """How one node acts. Honest nodes run `replica.step`; Byzantine strategies are other values
    with the same interface (`adversaries` supplies them). `choices` lists the spontaneous
    actions a node may take in a state (none for honest nodes)."""

    honest: bool
    name: str

    def init(self, config: Config, rules: Rules, identity: ReplicaId) -> tuple[Hashable, tuple[Effect, ...]]: ...

    def receive(self, config: Config, rules: Rules, state: Hashable, event: object) -> tuple[Hashable, tuple[Effect, ...]]: ...

    def choices(self, config: Config, rules: Rules, state: Hashable) -> tuple[Hashable, ...]: ...

    def act(self, config: Config, rules: Rules, state: Hashable, choice: Hashable) -> tuple[Hashable, tuple[Effect, ...]]: ...

    def timer_view(self, state: Hashable) -> View | None: ...


@dataclass(frozen=True, slots=True)
class HonestReplica:
    """The specification itself: `replica.initial_state` and `replica.step` with the model's Rules."""

    honest: bool = True
    name: str = "honest"

    def init(self, config, rules, identity):
        return initial_state(config, rules, identity)

    def receive(self, config, rules, state, event):
        return step(config, rules, state, event)

    def choices(self, config, rules, state):
        return ()

    def act(self, config, rules, state, choice):
        raise ValueError("an honest replica takes no spontaneous actions")

    def timer_view(self, state: ReplicaState) -> View | None:
        return state.view


@dataclass(frozen=True, slots=True)
class Silent:
    """A crashed (or mute) replica: it never sends anything."""

    honest: bool = False
    name: str = "silent"

    def init(self, config, rules, identity):
        return None, ()

    def receive(self, config, rules, state, event):
        return state, ()

    def choices(self, config, rules, state):
        return ()

    def act(self, config, rules, state, choice):
        raise ValueError("a silent replica takes no actions")

    def timer_view(self, state) -> View | None:
        return None


HONEST = HonestReplica()

# ----------------------------------------------------------------------------- network


@dataclass(frozen=True, slots=True)
class Envelope:
    """A message in flight from node `src` to node `dst`; `seq` orders a channel when FIFO."""

    src: NodeId
    dst: NodeId
    seq: int
    message: object


@dataclass(frozen=True, slots=True)
class NetworkSemantics:
    """What the network may do, as configuration rather than protocol code.

    lossy: any message may be dropped.  duplicating: a delivered message stays deliverable.
    ordered: FIFO per (src, dst) channel; otherwise any in-flight message may be delivered next.
    timeouts: "always" (asynchrony: a timer may fire at any moment), "when_idle" (a node's timer
    fires only when nothing is deliverable to it, which models timely delivery after GST), or
    "never".
    """

    lossy: bool = False
    duplicating: bool = False
    ordered: bool = False
    timeouts: str = "when_idle"

    def __post_init__(self) -> None:
        if self.timeouts not in ("always", "when_idle", "never"):
            raise ValueError(f"timeouts must be 'always', 'when_idle' or 'never', got {self.timeouts!r}")


class NetworkAdversary(Protocol):
    """Optional network adversary (partitions, delays, drops): it filters which events are enabled
    and keeps its own state in `SystemState.adversary`."""

    def initial(self, model: SystemModel) -> Hashable: ...

    def admits(self, model: SystemModel, state: SystemState, event: object) -> bool: ...

    def advance(self, model: SystemModel, state: SystemState, event: object, after: SystemState) -> Hashable: ...


# ----------------------------------------------------------------------------- system events


@dataclass(frozen=True, slots=True)
class Deliver:
    envelope: Envelope


@dataclass(frozen=True, slots=True)
class Drop:
    envelope: Envelope


@dataclass(frozen=True, slots=True)
class FireTimeout:
    """The node's timer for its current view expires."""

    node: NodeId


@dataclass(frozen=True, slots=True)
class ClientSubmit:
    """A client broadcasts `command` to every node."""

    command: Command


@dataclass(frozen=True, slots=True)
class Act:
    """A spontaneous action `choice` of a (Byzantine) node."""

    node: NodeId
    choice: Hashable


SystemEvent = Deliver | Drop | FireTimeout | ClientSubmit | Act


class InvalidEvent(ValueError):
    """The event is not applicable to this state (e.g. delivering a message not in flight)."""


class Forgery(RuntimeError):
    """A Byzantine behaviour tried to send a signature it does not own and never saw: a bug in
    the strategy, since the model grants unforgeable signatures."""


# ----------------------------------------------------------------------------- state


@dataclass(frozen=True, slots=True)
class SystemState:
    """nodes[i] is node i's state; `signatures` is every vote ever signed (the unforgeability
    ledger, also what the vote/QC properties read); `submitted` the client commands so far."""

    nodes: tuple[Hashable, ...]
    in_flight: frozenset[Envelope]
    signatures: frozenset[Signature] = frozenset()
    submitted: frozenset[Command] = frozenset()
    sent: int = 0
    adversary: Hashable = None


@dataclass(frozen=True, slots=True)
class Outcome:
    """What one `apply` did: the acting node (if any), whether the successor differs from the
    state (by value), the nodes whose state differs (in node order), the node's effects, and a
    rejection if the delivered message was invalid (the node's state is then unchanged)."""

    node: NodeId | None
    changed: bool
    changed_nodes: tuple[NodeId, ...]
    effects: tuple[Effect, ...] = ()
    rejected: InvalidMessage | None = None


def message_key(message: object) -> tuple:
    """A deterministic sort key for messages (Python's set order is not stable across processes)."""
    if isinstance(message, Proposal):
        tc = message.tc
        if isinstance(tc, TC):  # proposals of one block with different TCs (a Byzantine leader's) stay apart
            return (0, message.block.view, message.block.id, repr(tc))
        return (0, message.block.view, message.block.id)
    if isinstance(message, Vote):
        return (1, message.block.view, message.block.id, message.voter)
    if isinstance(message, NewView):
        return (2, message.view, message.qc.view, message.qc.block.id, message.sender)
    return (3, type(message).__name__, repr(message))


def event_key(event: SystemEvent) -> tuple:
    if isinstance(event, Deliver):
        e = event.envelope
        return (0, e.dst, e.src, e.seq, message_key(e.message))
    if isinstance(event, Drop):
        e = event.envelope
        return (1, e.dst, e.src, e.seq, message_key(e.message))
    if isinstance(event, FireTimeout):
        return (2, event.node)
    if isinstance(event, ClientSubmit):
        return (3,)
    return (4, event.node, repr(event.choice))


# ----------------------------------------------------------------------------- the model


@dataclass(frozen=True)
class SystemModel:
    """A complete, closed system: what `initial_state`, `enabled_events` and `apply` operate on.

    behaviours[i] and identities[i] describe node i (defaults: one honest node per replica).
    workload: client commands submitted, in order, by ClientSubmit events.
    """

    config: Config
    rules: Rules = HOTSTUFF
    behaviours: tuple[Behaviour, ...] = ()
    identities: tuple[ReplicaId, ...] = ()
    network: NetworkSemantics = NetworkSemantics()
    adversary: NetworkAdversary | None = None
    workload: tuple[Command, ...] = ()

    def __post_init__(self) -> None:
        identities = self.identities or self.config.replicas
        behaviours = self.behaviours or (HONEST,) * len(identities)
        if len(behaviours) != len(identities):
            raise ValueError(f"{len(behaviours)} behaviours for {len(identities)} nodes")
        missing = [r for r in self.config.replicas if r not in identities]
        unknown = [r for r in identities if not self.config.is_replica(r)]
        if missing or unknown:
            raise ValueError(f"every node needs a replica identity and every replica a node: missing {missing}, unknown {unknown}")
        object.__setattr__(self, "identities", tuple(identities))
        object.__setattr__(self, "behaviours", tuple(behaviours))
        nodes_of: dict[ReplicaId, tuple[NodeId, ...]] = {}
        for node, identity in enumerate(identities):
            nodes_of[identity] = nodes_of.get(identity, ()) + (node,)
        object.__setattr__(self, "_nodes_of", nodes_of)
        twinned = {r for r, nodes in nodes_of.items() if len(nodes) > 1}
        faulty = {identities[i] for i, b in enumerate(behaviours) if not b.honest} | twinned
        object.__setattr__(self, "faulty_identities", frozenset(faulty))
        honest = tuple(i for i, r in enumerate(identities) if r not in faulty)
        object.__setattr__(self, "honest_nodes", honest)

    # -- structure

    def nodes_of(self, identity: ReplicaId) -> tuple[NodeId, ...]:
        return self._nodes_of.get(identity, ())

    @property
    def node_count(self) -> int:
        return len(self.identities)

    # -- initial state

    def initial_state(self) -> SystemState:
        nodes = []
        state = SystemState(nodes=(), in_flight=frozenset())
        pending: list[tuple[NodeId, tuple[Effect, ...]]] = []
        for node, (behaviour, identity) in enumerate(zip(self.behaviours, self.identities)):
            node_state, effects = behaviour.init(self.config, self.rules, identity)
            nodes.append(node_state)
            pending.append((node, effects))
        state = replace(state, nodes=tuple(nodes))
        for node, effects in pending:
            state = self._stepped(state, node, state.nodes[node], effects, state.in_flight, None)[0]
        if self.adversary is not None:
            state = replace(state, adversary=self.adversary.initial(self))
        return state

    # -- events

    def enabled_events(self, state: SystemState) -> tuple[SystemEvent, ...]:
        """Every event that may happen next, in a deterministic order."""
        envelopes = self._deliverable(state)
        events: list[SystemEvent] = [Deliver(e) for e in envelopes]
        if self.network.lossy:
            events.extend(Drop(e) for e in envelopes)
        if self.network.timeouts != "never":
            busy = {e.dst for e in envelopes} if self.network.timeouts == "when_idle" else set()
            for node, behaviour in enumerate(self.behaviours):
                if node not in busy and behaviour.timer_view(state.nodes[node]) is not None:
                    events.append(FireTimeout(node))
        next_command = self.next_command(state)
        if next_command is not None:
            events.append(ClientSubmit(next_command))
        for node, behaviour in enumerate(self.behaviours):
            events.extend(Act(node, c) for c in behaviour.choices(self.config, self.rules, state.nodes[node]))
        if self.adversary is not None:
            events = [e for e in events if self.adversary.admits(self, state, e)]
        return tuple(sorted(events, key=event_key))

    def next_command(self, state: SystemState) -> Command | None:
        for command in self.workload:
            if command not in state.submitted:
                return command
        return None

    def _deliverable(self, state: SystemState) -> list[Envelope]:
        if not self.network.ordered:
            return list(state.in_flight)
        heads: dict[tuple[NodeId, NodeId], Envelope] = {}
        for envelope in state.in_flight:
            channel = (envelope.src, envelope.dst)
            if channel not in heads or envelope.seq < heads[channel].seq:
                heads[channel] = envelope
        return list(heads.values())

    def apply(self, state: SystemState, event: SystemEvent) -> tuple[SystemState, Outcome]:
        """The successor of `state` under `event`, and what happened (`Outcome.changed` says
        whether the successor differs from `state`)."""
        if isinstance(event, Deliver):
            new_state, outcome = self._deliver(state, event.envelope)
        elif isinstance(event, Drop):
            if event.envelope not in state.in_flight:
                raise InvalidEvent(f"cannot drop {event.envelope}: not in flight")
            new_state = replace(state, in_flight=state.in_flight - {event.envelope})
            outcome = Outcome(None, changed=True, changed_nodes=())
        elif isinstance(event, FireTimeout):
            new_state, outcome = self._timeout(state, event.node)
        elif isinstance(event, ClientSubmit):
            new_state, outcome = self._submit(state, event.command)
        elif isinstance(event, Act):
            new_state, outcome = self._act(state, event.node, event.choice)
        else:
            raise InvalidEvent(f"unknown system event {type(event).__name__}")
        if self.adversary is not None:
            adversary = self.adversary.advance(self, state, event, new_state)
            new_state = replace(new_state, adversary=adversary)
            if not outcome.changed and adversary != state.adversary:
                outcome = replace(outcome, changed=True)
        return new_state, outcome

    def _deliver(self, state: SystemState, envelope: Envelope):
        if envelope not in state.in_flight:
            raise InvalidEvent(f"cannot deliver {envelope}: not in flight")
        removed = None if self.network.duplicating else envelope
        in_flight = state.in_flight if removed is None else state.in_flight - {envelope}
        node = envelope.dst
        receive = Receive(sender=self.identities[envelope.src], message=envelope.message, via=envelope.src)
        try:
            node_state, effects = self.behaviours[node].receive(self.config, self.rules, state.nodes[node], receive)
        except InvalidMessage as error:
            after = SystemState(state.nodes, in_flight, state.signatures, state.submitted, state.sent, state.adversary)
            return after, Outcome(node, removed is not None, (), (), error)
        after, changed, changed_nodes = self._stepped(state, node, node_state, effects, in_flight, removed)
        return after, Outcome(node, changed, changed_nodes, effects)

    def _timeout(self, state: SystemState, node: NodeId):
        view = self.behaviours[node].timer_view(state.nodes[node])
        if view is None:
            raise InvalidEvent(f"node {node} has no running timer")
        node_state, effects = self.behaviours[node].receive(self.config, self.rules, state.nodes[node], Timeout(view))
        after, changed, changed_nodes = self._stepped(state, node, node_state, effects, state.in_flight, None)
        return after, Outcome(node, changed, changed_nodes, effects)

    def _submit(self, state: SystemState, command: Command):
        nodes = list(state.nodes)
        changed_nodes = []
        for node, behaviour in enumerate(self.behaviours):
            node_state, effects = behaviour.receive(self.config, self.rules, nodes[node], Submit(command))
            if effects:
                raise InvalidEvent(f"node {node} reacted to a submission with effects {effects}")
            if _differs(node_state, nodes[node]):
                nodes[node] = node_state
                changed_nodes.append(node)
        fresh = command not in state.submitted
        after = SystemState(tuple(nodes), state.in_flight, state.signatures, state.submitted | {command}, state.sent,
                            state.adversary)  # as dataclasses.replace would, without its per-field overhead
        return after, Outcome(None, changed=fresh or bool(changed_nodes), changed_nodes=tuple(changed_nodes))

    def _act(self, state: SystemState, node: NodeId, choice: Hashable):
        behaviour = self.behaviours[node]
        node_state, effects = behaviour.act(self.config, self.rules, state.nodes[node], choice)
        after, changed, changed_nodes = self._stepped(state, node, node_state, effects, state.in_flight, None)
        return after, Outcome(node, changed, changed_nodes, effects)

    # -- effects to messages

    def _stepped(self, state: SystemState, node: NodeId, node_state: Hashable, effects: tuple[Effect, ...],
                 in_flight: frozenset[Envelope], removed: Envelope | None) -> tuple[SystemState, bool, tuple[NodeId, ...]]:
        """`state` with node's new state, `in_flight` (`state.in_flight` less the delivered envelope
        `removed`, if any) and the messages of its effects, built in one go; whether that differs from
        `state`, and the nodes whose state differs ((node,) or ())."""
        nodes = state.nodes
        old = nodes[node]  # by value; identity only saves the comparison when handed back the state itself
        if node_state is old:
            node_changed = False
        elif node_state.__class__ is ReplicaState and old.__class__ is ReplicaState:
            node_changed = states_differ(node_state, old)
        else:
            node_changed = node_state != old
        if node_changed:
            nodes = nodes[:node] + (node_state,) + nodes[node + 1 :]
        envelopes, signatures, sent = self._messages(node, effects, state.signatures, state.sent)
        flight_changed = removed is not None
        if envelopes:
            in_flight = in_flight | envelopes
            if removed is None:
                flight_changed = len(in_flight) != len(state.in_flight)  # it only grew
            elif removed.src == node:  # what a node sends comes from it: only a delivery to itself can come back
                flight_changed = removed not in envelopes or not envelopes <= state.in_flight
        if not (node_changed or flight_changed or sent != state.sent or len(signatures) != len(state.signatures)):
            return state, False, ()  # signatures only grow: an equal count is an equal ledger
        return SystemState(nodes, in_flight, signatures, state.submitted, sent, state.adversary), True, \
            ((node,) if node_changed else ())

    def _messages(self, node: NodeId, effects: tuple[Effect, ...], signatures: frozenset[Signature], sent: int):
        """Turn Send/Broadcast effects into envelopes, recording (and, for non-honest nodes,
        checking) every signature they carry: (envelopes, signatures, sent)."""
        envelopes = []
        honest = self.behaviours[node].honest
        identity = self.identities[node]
        for effect in effects:
            if isinstance(effect, Send):
                targets = self.nodes_of(effect.to)
            elif isinstance(effect, Broadcast):
                targets = range(self.node_count)
            else:
                continue
            message = effect.message
            if not honest:
                check_unforged(message, identity, signatures, self.faulty_identities)
            for vote in _votes_in(message):
                signatures = signatures | {(vote.voter, vote.block.view, vote.block.id)}
            if self.rules.timeout_certificates and isinstance(message, NewView) and message.sender == identity \
                    and isinstance(message.qc, QC):
                signatures = signatures | {timeout_signature(identity, message.view, message.qc.view)}
            for target in targets:
                envelopes.append(Envelope(node, target, sent if self.network.ordered else 0, message))
                if self.network.ordered:
                    sent += 1
        return frozenset(envelopes), signatures, sent


def _differs(new: Hashable, old: Hashable) -> bool:
    """Whether a node's state changed, by value. The identity test only saves the comparison when
    a handler hands back the state it was given; replica states compare field by field."""
    if new is old:
        return False
    if new.__class__ is ReplicaState and old.__class__ is ReplicaState:
        return states_differ(new, old)
    return new != old


def _votes_in(message: object) -> list[Vote]:
    if isinstance(message, Vote):
        return [message]
    if isinstance(message, NewView) and isinstance(message.vote, Vote):
        return [message.vote]
    return []


def _qcs_in(message: object) -> list[QC]:
    blocks = [v.block for v in _votes_in(message)]
    if isinstance(message, Proposal):
        blocks.append(message.block)
    qcs = [b.justify for b in blocks if isinstance(b, Block) and isinstance(b.justify, QC)]
    if isinstance(message, NewView) and isinstance(message.qc, QC):
        qcs.append(message.qc)
    return qcs


def check_unforged(message: object, sender: ReplicaId, signatures: frozenset[Signature], faulty: frozenset[ReplicaId]) -> None:
    """A Byzantine sender signs only as itself (or as another faulty identity it controls); any
    other signature it sends must already exist: votes, the timeouts a TC names, and QCs. QCs are checked down their justify chain until a
    QC with an honest voter, whose block an honest replica has therefore already validated."""
    for vote in _votes_in(message):
        if vote.voter not in faulty and (vote.voter, vote.block.view, vote.block.id) not in signatures:
            raise Forgery(f"replica {sender} sent a vote of replica {vote.voter} for v{vote.block.view} that was never signed")
    tc = getattr(message, "tc", None) if isinstance(message, Proposal) else None
    if isinstance(tc, TC) and isinstance(tc.signers, tuple) and isinstance(tc.high_qc_views, tuple):
        for signer, high in zip(tc.signers, tc.high_qc_views):
            if signer not in faulty and timeout_signature(signer, tc.view, high) not in signatures:
                raise Forgery(f"replica {sender} sent a TC for v{tc.view} naming replica {signer} with a QC of v{high}, "
                              "a timeout it never signed")
    pending = _qcs_in(message)
    while pending:
        qc = pending.pop()
        if is_genesis_qc(qc) or not isinstance(qc.block, Block):
            continue
        honest_voters = [v for v in qc.voters if v not in faulty]
        for voter in honest_voters:
            if (voter, qc.view, qc.block.id) not in signatures:
                raise Forgery(f"replica {sender} sent a QC for v{qc.view} naming replica {voter}, who never signed it")
        if not honest_voters and isinstance(qc.block.justify, QC):
            pending.append(qc.block.justify)
