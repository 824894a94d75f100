"""The swarm's consensus engine: hotstuff_spec's SystemModel itself, driven one view per round.

Nothing of the protocol lives here. The model is built by `adversaries.scenario.Scenario.model()`
(so Byzantine replicas are registry strategies plugged into the same model), every step is
`SystemModel.apply`, and the spec's property monitors judge every step.

Round budget. The paper pipelines Chained HotStuff so that consensus advances "one round on
average" per move; here a round allows exactly one view of progress: the driver delivers the
in-flight messages that the radio can carry this round, lowest view first (the spec's
`lowest_view_first` policy, i.e. a synchronous network within the round), until a leader
broadcasts the proposal of a new view; when nothing is deliverable before that (a silent leader,
a partition), each node's view timer may fire once (the round is longer than the view timeout).
A hard cap of 10·n steps bounds a round that catches up on a backlog. With this budget a command
submitted in round r is proposed at the end of round r and committed three views later (the
three-chain), i.e. about 3-4 rounds after the observation, at one block per round.

Monitors. After every step: Agreement, QuorumIntegrity, LockMonotone, CommitMonotone, judged by
`adversaries.fastcheck.Judge` from the properties' own incremental checks (a property without one
is checked in full every step); at the end of the trial: every safety property of the spec
(Validity, UniqueQCPerView and VoteOncePerView are judged once, on the final state). A violation stops the
trial; `schedule()` turns the run into a replayable `adversaries.scenario.Schedule`.
"""

from __future__ import annotations

import random
from dataclasses import replace

from adversaries.fastcheck import Judge
from adversaries.scenario import Scenario, Schedule
from hotstuff_spec import Act, Broadcast, ClientSubmit, Deliver, FireTimeout, NewView, Proposal, Send, Vote
from hotstuff_spec.properties import AGREEMENT, COMMIT_MONOTONE, LOCK_MONOTONE, QUORUM_INTEGRITY, SAFETY, violations
from hotstuff_spec.replica import ReplicaState
from hotstuff_spec.runner import lowest_view_first, lowest_view_first_key

LIVE_PROPERTIES = (AGREEMENT, QUORUM_INTEGRITY, LOCK_MONOTONE, COMMIT_MONOTONE)
FINAL_PROPERTIES = SAFETY

# Wire-size model (bytes) for the messages-and-bytes figures: Ed25519-sized signatures, 32-byte
# digests, an 8-byte header (kind, view). A QC carries one signature per voter.
SIGNATURE, DIGEST, HEADER = 64, 32, 8


def qc_bytes(qc) -> int:
    return HEADER + DIGEST + SIGNATURE * len(qc.voters)


def wire_bytes(message: object) -> int:
    if isinstance(message, Proposal):
        block = message.block
        payload = sum(len(c.encode()) if isinstance(c, str) else len(repr(c)) for c in block.commands)
        return HEADER + DIGEST + 4 + payload + qc_bytes(block.justify) + SIGNATURE
    if isinstance(message, Vote):
        return HEADER + DIGEST + SIGNATURE
    if isinstance(message, NewView):
        return HEADER + qc_bytes(message.qc) + SIGNATURE + (wire_bytes(message.vote) if message.vote is not None else 0)
    return HEADER + SIGNATURE


def swarm_scenario(n: int, f: int, byzantine: dict[int, str], rules: str = "hotstuff", batch_size: int | None = None) -> Scenario:
    """The scenario of a swarm of n agents: node i is agent i; Byzantine agents run the named
    registry strategy; any timer may fire (the driver decides when); blocks take up to 4n commands
    so that a backlog after a view change is caught up quickly."""
    return Scenario.make(n=n, f=f, rules=rules, byzantine=dict(byzantine), network={"timeouts": "always"},
                         batch_size=4 * n if batch_size is None else batch_size)


class DeliveryOrder:
    """The spec's `lowest_view_first` choice among deliveries, with each envelope's key computed once.

    A delivery's key in that order depends on its envelope alone, and an envelope stays in flight
    for several steps of a round, so its key is remembered by identity (holding the envelope keeps
    its id from being reused while the entry lives); `first` then picks the least key in the
    in-flight set's own order, as `min` over the same events would. tests/swarm/test_consensus.py
    holds it to lowest_view_first at every step of whole trials."""

    LIMIT = 1 << 12  # entries remembered before the memo starts afresh (it only costs recomputing)

    def __init__(self, model):
        self.model = model
        self._keys: dict[int, tuple] = {}  # id(envelope) -> (envelope, key)

    def first(self, state, component: list[int], connected: bool = False):
        """The envelope lowest_view_first delivers next among those within a radio component
        (`connected`: every node is in one), or None when there is none."""
        keys = self._keys
        best = best_key = None
        for envelope in state.in_flight:
            if not connected and component[envelope.src] != component[envelope.dst]:
                continue
            entry = keys.get(id(envelope))
            if entry is None or entry[0] is not envelope:
                if len(keys) >= self.LIMIT:
                    keys.clear()
                entry = keys[id(envelope)] = (envelope, lowest_view_first_key(self.model, state, Deliver(envelope)))
            if best is None or entry[1] < best_key:
                best, best_key = envelope, entry[1]
        return best


class ConsensusEngine:
    """One hotstuff_spec node per agent, all inside one `SystemModel`."""

    def __init__(self, scenario: Scenario, seed: int = 0, live_properties=LIVE_PROPERTIES, final_properties=FINAL_PROPERTIES):
        self.scenario = scenario
        self.model = scenario.model()
        self.state = self.model.initial_state()
        self.rng = random.Random(f"consensus:{seed}")
        self.live_properties = tuple(live_properties)
        self.monitor = Judge(self.model, self.live_properties)
        self.final_properties = tuple(final_properties)
        self.node_count = self.model.node_count
        self.cap = 10 * self.node_count
        self.events: list = []
        self.workload: list = []
        self.messages = [0] * self.node_count
        self.bytes = [0] * self.node_count
        self.consumed = [0] * self.node_count
        self.violation: tuple[str, str, int] | None = None  # (property, reason, step index)
        self.highest_proposal = 0
        self.deliveries = DeliveryOrder(self.model)
        for envelope in self.state.in_flight:  # the first leader's proposal, sent by initial_state
            self._count(envelope.src, envelope.message, 1 if envelope.src != envelope.dst else 0)
            if isinstance(envelope.message, Proposal):
                self.highest_proposal = max(self.highest_proposal, envelope.message.block.view)

    @property
    def steps(self) -> int:
        return len(self.events)

    def submit(self, command: str) -> None:
        """A ClientSubmit: the command enters every node's mempool."""
        self.workload.append(command)
        self._apply(ClientSubmit(command))

    def run_round(self, component: list[int]) -> None:
        """One round of consensus (see the module docstring); component[i] is node i's radio
        component: only messages within a component are delivered this round."""
        if self.violation is not None:
            return
        model = self.model
        start_high = self.highest_proposal
        for node, behaviour in enumerate(model.behaviours):
            if not behaviour.honest:  # a Byzantine strategy's spontaneous action, at most one a round
                choices = behaviour.choices(model.config, model.rules, self.state.nodes[node])
                if choices:
                    self._apply(Act(node, choices[self.rng.randrange(len(choices))]))
                    if self.violation is not None:
                        return
        timed_out: set[int] = set()
        connected = len(set(component)) == 1
        for _ in range(self.cap):
            state = self.state
            envelope = self.deliveries.first(state, component, connected)
            if envelope is not None:
                event = Deliver(envelope)
            else:
                events = [
                    FireTimeout(node) for node, behaviour in enumerate(model.behaviours)
                    if node not in timed_out and behaviour.timer_view(state.nodes[node]) is not None
                ]
                if not events:
                    break
                event = lowest_view_first(model, state, events)
            if isinstance(event, FireTimeout):
                timed_out.add(event.node)
            self._apply(event)
            if self.violation is not None or self.highest_proposal > start_high:
                break

    def _apply(self, event) -> None:
        before = self.state
        after, outcome = self.model.apply(before, event)
        self.events.append(event)
        self.state = after
        if outcome.node is not None:
            for effect in outcome.effects:
                if isinstance(effect, Broadcast):
                    self._count(outcome.node, effect.message, self.node_count - 1)
                    if isinstance(effect.message, Proposal):
                        self.highest_proposal = max(self.highest_proposal, effect.message.block.view)
                elif isinstance(effect, Send):
                    targets = self.model.nodes_of(effect.to)
                    self._count(outcome.node, effect.message, sum(1 for t in targets if t != outcome.node))
        found = self.monitor.step(before, after, outcome)
        if found:
            self.violation = (found[0], found[1], len(self.events) - 1)

    def _count(self, node: int, message: object, copies: int) -> None:
        if copies:
            self.messages[node] += copies
            self.bytes[node] += copies * wire_bytes(message)

    def new_commands(self, node: int) -> list:
        """Commands committed at `node` since the last call, in commit order (honest nodes only)."""
        replica = self.state.nodes[node]
        if not isinstance(replica, ReplicaState):
            return []
        committed = replica.committed
        fresh = committed[self.consumed[node]:]
        self.consumed[node] = len(committed)
        return [command for block in fresh for command in block.commands]

    def finish(self) -> None:
        """The end-of-trial check of every safety property."""
        if self.violation is None and self.events:
            found = violations(self.model, self.state, None, self.final_properties)
            if found:
                prop, reason = found[0]
                self.violation = (prop.name, reason, len(self.events) - 1)

    def schedule(self, origin: dict | None = None) -> Schedule:
        """The run as a replayable schedule: the scenario (its workload = the commands submitted,
        in order) and every event applied."""
        scenario = replace(self.scenario, workload=tuple(self.workload))
        expect = None if self.violation is None else {"property": self.violation[0], "step": self.violation[2] + 1}  # 1-based
        return Schedule.from_trace(scenario, self.events, expect, origin=dict(origin or {}))
