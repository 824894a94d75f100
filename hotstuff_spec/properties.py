"""Named properties of the system model, each with an expectation: always, sometimes, eventually.

A check returns None when the property holds and a sentence naming the culprits when it does not.
State properties read one SystemState; transition properties read (before, after). Quorum figures
here are the true n-f, never `rules.quorum_size`: a mutated quorum must not redefine its own check.

Each property is the one source of truth about itself: besides its full check it may declare what
it reads (`reads`, one of the READS vocabulary) and an incremental check (`incremental`, see
`IncrementalCheck`). The model checker remembers verdicts per the part read, and the fuzz/Twins
judge and the swarm's monitor run the incremental check; a property that declares neither is
checked in full on every state and step by all of them, so a new property is never skipped.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

from .replica import ReplicaState
from .safety_rules import byzantine_quorum
from .system import SystemModel, SystemState
from .types import Block

# What a property's verdict is a function of (`Property.reads`). None: unknown, the whole state.
HONEST_NODES = "honest"  # the honest nodes' states
HONEST_NODES_AND_SUBMITTED = "honest+submitted"  # the honest nodes' states and the submitted commands
SIGNATURES = "signatures"  # the signature ledger
# A transition property that is a conjunction, over honest nodes, of one test of a node's state
# before and after that holds when the node's state is unchanged: a step that changed one node is
# judged on that node's (before, after) pair alone, a step that changed no honest node holds.
EACH_HONEST_NODE = "honest-each"
HONEST_NODES_AND_ADVERSARY = "honest+adversary"  # the honest nodes' states and the network adversary's state
READS = (HONEST_NODES, HONEST_NODES_AND_SUBMITTED, SIGNATURES, EACH_HONEST_NODE, HONEST_NODES_AND_ADVERSARY)


class IncrementalCheck:
    """The incremental form of one `always` property, for a run judged step by step.

    Contract. Made by `Property.incremental(model)` for a run from the initial state, it is told,
    for every step of the run in order, what the step changed: `node_changed(node, old, new,
    after)` for each honest node whose state changed (`Outcome.changed_nodes`; `after` is the whole
    successor), then `signatures_added(added, after)` when the step added signatures. A call
    returns True ("suspect") when the property may be false in `after` (or on the step); the judge
    then runs the full check for the verdict. False promises that the property, true before the
    step, holds after it. So a property may have an incremental check only if nothing else a step
    changes (in-flight messages, the adversary's state, submitted commands, which only grow) can
    make it false. A check keeps whatever it needs from earlier steps (e.g. a ledger), updates it
    on every call (suspect or not), and `copy()` returns an independent check in the same position
    (Twins resumes remembered runs). The hooks a check does not override are never called.
    """

    def __init__(self, model: SystemModel) -> None:
        self.model = model

    def node_changed(self, node: int, old: ReplicaState, new: ReplicaState, after: SystemState) -> bool:
        return False

    def signatures_added(self, added: frozenset, after: SystemState) -> bool:
        return False

    def copy(self) -> IncrementalCheck:
        return self  # stateless; a check with a memory of earlier steps copies it


@dataclass(frozen=True)
class Property:
    name: str
    expectation: str  # "always" | "sometimes" | "eventually"
    check: Callable[..., str | None]
    description: str
    over: str = "state"  # "state": check(model, state); "transition": check(model, before, after)
    reads: str | None = None  # one of READS; None: the whole state (verdicts are never remembered by part)
    incremental: Callable[[SystemModel], IncrementalCheck] | None = None  # None: the full check every step

    def holds(self, model: SystemModel, *states: SystemState) -> bool:
        return self.check(model, *states) is None


def _honest(model: SystemModel, state: SystemState) -> list[tuple[int, ReplicaState]]:
    return [(node, state.nodes[node]) for node in model.honest_nodes]


def _is_prefix(shorter: tuple[Block, ...], longer: tuple[Block, ...]) -> bool:
    return len(shorter) <= len(longer) and longer[: len(shorter)] == shorter


def agreement(model: SystemModel, state: SystemState) -> str | None:
    for (a, sa), (b, sb) in combinations(_honest(model, state), 2):
        short, long_ = sorted((sa.committed, sb.committed), key=len)
        if not _is_prefix(short, long_):
            i = next(i for i, (x, y) in enumerate(zip(short, long_)) if x != y)
            return (
                f"nodes {a} and {b} committed conflicting blocks at position {i}: "
                f"{sa.committed[i]!r} vs {sb.committed[i]!r}"
            )
    return None


def validity(model: SystemModel, state: SystemState) -> str | None:
    for node, replica in _honest(model, state):
        seen = set()
        for block in replica.committed:
            for command in block.commands:
                if command not in state.submitted:
                    return f"node {node} committed command {command!r} that no client submitted"
                if command in seen:
                    return f"node {node} committed command {command!r} twice"
                seen.add(command)
    return None


def _signers_by_view(state: SystemState) -> dict[int, dict[str, frozenset[int]]]:
    return _index_signatures(state.signatures)


@lru_cache(maxsize=1024)  # a memo: UniqueQCPerView and VoteOncePerView read the same ledger
def _index_signatures(signatures: frozenset) -> dict[int, dict[str, frozenset[int]]]:
    by_view: dict[int, dict[str, set[int]]] = {}
    for voter, view, block_id in signatures:
        if view >= 0:  # below 0: signed timeouts (system.timeout_signature), not votes
            by_view.setdefault(view, {}).setdefault(block_id, set()).add(voter)
    return {view: {block: frozenset(voters) for block, voters in blocks.items()} for view, blocks in by_view.items()}


def unique_qc_per_view(model: SystemModel, state: SystemState) -> str | None:
    """At most one block per view can be certified, granting that faulty identities sign anything."""
    quorum = byzantine_quorum(model.config.n, model.config.f)
    faulty = model.faulty_identities
    for view, blocks in _signers_by_view(state).items():
        certifiable = [b for b, signers in blocks.items() if len(signers - faulty) + len(faulty) >= quorum]
        if len(certifiable) > 1:
            return f"view {view} has {len(certifiable)} certifiable blocks: {sorted(b[:8] for b in certifiable)}"
    return None


def vote_once_per_view(model: SystemModel, state: SystemState) -> str | None:
    faulty = model.faulty_identities
    for view, blocks in _signers_by_view(state).items():
        voters_seen: dict[int, str] = {}
        for block_id, signers in blocks.items():
            for voter in signers - faulty:
                if voter in voters_seen:
                    return f"honest replica {voter} voted for two blocks in view {view}: {voters_seen[voter][:8]} and {block_id[:8]}"
                voters_seen[voter] = block_id
    return None


def quorum_integrity(model: SystemModel, state: SystemState) -> str | None:
    """Every QC an honest replica holds as qc_high has n-f distinct voters (or is genesis)."""
    quorum = byzantine_quorum(model.config.n, model.config.f)
    for node, replica in _honest(model, state):
        qc = replica.qc_high
        if qc.view > 0 and len(set(qc.voters)) < quorum:
            return f"node {node} holds a QC for view {qc.view} with {len(set(qc.voters))} distinct voters, quorum is {quorum}"
    return None


def lock_monotone(model: SystemModel, before: SystemState, after: SystemState) -> str | None:
    for node in model.honest_nodes:
        old, new = before.nodes[node].locked, after.nodes[node].locked
        if new.view < old.view:
            return f"node {node} moved its lock back from v{old.view} to v{new.view}"
    return None


def commit_monotone(model: SystemModel, before: SystemState, after: SystemState) -> str | None:
    """Committed logs only grow, and each newly committed block extends the previous one."""
    for node in model.honest_nodes:
        old, new = before.nodes[node].committed, after.nodes[node].committed
        if not _is_prefix(old, new):
            return f"node {node} rewrote its committed log"
        for i in range(max(len(old), 1), len(new)):
            if new[i].parent != new[i - 1]:
                return f"node {node} committed {new[i]!r}, which does not extend {new[i - 1]!r}"
    return None


def some_block_committed(model: SystemModel, state: SystemState) -> str | None:
    if any(replica.committed for _, replica in _honest(model, state)):
        return None
    return "no honest replica has committed a block"


def some_view_change(model: SystemModel, state: SystemState) -> str | None:
    if any(replica.view > 1 for _, replica in _honest(model, state)):
        return None
    return "every honest replica is still in view 1"


def some_qc_formed(model: SystemModel, state: SystemState) -> str | None:
    if any(replica.qc_high.view > 0 for _, replica in _honest(model, state)):
        return None
    return "no honest replica holds a QC other than genesis"


def every_honest_committed(model: SystemModel, state: SystemState) -> str | None:
    lagging = [node for node, replica in _honest(model, state) if not replica.committed]
    return None if not lagging else f"honest nodes {lagging} have committed nothing"


class _LockSteps(IncrementalCheck):
    def node_changed(self, node, old, new, after) -> bool:
        return new.locked.view < old.locked.view


class _QuorumSteps(IncrementalCheck):
    def __init__(self, model: SystemModel) -> None:
        super().__init__(model)
        self.quorum = byzantine_quorum(model.config.n, model.config.f)

    def node_changed(self, node, old, new, after) -> bool:
        qc = new.qc_high
        # Identity only skips the count for the QC the node already held; an equal copy is counted.
        return qc is not old.qc_high and qc.view > 0 and len(set(qc.voters)) < self.quorum


class _LogSteps(IncrementalCheck):
    """A check of honest committed logs: only a step that changed one can break it; a rewritten log
    is always suspect, an extended one is judged by `extended`."""

    def node_changed(self, node, old, new, after) -> bool:
        old, new = old.committed, new.committed
        if new is old:  # a shortcut only: an equal copy is a prefix extended by nothing
            return False
        if not _is_prefix(old, new):
            return self.rewritten(after)
        return self.extended(old, new, after)

    def rewritten(self, after: SystemState) -> bool:
        return True

    def extended(self, old: tuple[Block, ...], new: tuple[Block, ...], after: SystemState) -> bool:
        raise NotImplementedError


class _CommitSteps(_LogSteps):
    def extended(self, old, new, after) -> bool:
        return any(new[i].parent != new[i - 1] for i in range(max(len(old), 1), len(new)))


class _AgreementSteps(_LogSteps):
    """Keeps the one chain all honest logs are prefixes of: the committed block at each position."""

    def __init__(self, model: SystemModel) -> None:
        super().__init__(model)
        self.ledger: list[Block] = []

    def copy(self) -> _AgreementSteps:
        twin = _AgreementSteps.__new__(_AgreementSteps)
        twin.model, twin.ledger = self.model, list(self.ledger)
        return twin

    def extended(self, old, new, after) -> bool:
        ledger = self.ledger
        for i in range(len(old), len(new)):
            if i == len(ledger):
                ledger.append(new[i])
            elif ledger[i] != new[i]:
                return self.rewritten(after)
        return False

    def rewritten(self, after) -> bool:
        """A conflict or a rewritten log: the full check decides; if the run goes on, the ledger
        is the longest honest log again (all are prefixes of it once Agreement is confirmed)."""
        self.ledger = list(max((after.nodes[i].committed for i in self.model.honest_nodes), key=len, default=()))
        return True


class _ValiditySteps(_LogSteps):
    def extended(self, old, new, after) -> bool:
        commands = {c for block in old for c in block.commands}
        submitted = after.submitted
        for block in new[len(old):]:
            for command in block.commands:
                if command in commands or command not in submitted:
                    return True
                commands.add(command)
        return False


class _VoteOnceSteps(IncrementalCheck):
    """Remembers the block each honest voter signed in each view."""

    def __init__(self, model: SystemModel) -> None:
        super().__init__(model)
        self.faulty = model.faulty_identities
        self.voted: dict[tuple[int, int], str] = {}  # (voter, view) -> block id

    def copy(self) -> _VoteOnceSteps:
        twin = _VoteOnceSteps.__new__(_VoteOnceSteps)
        twin.model, twin.faulty, twin.voted = self.model, self.faulty, dict(self.voted)
        return twin

    def signatures_added(self, added, after) -> bool:
        suspect = False
        voted, faulty = self.voted, self.faulty
        for voter, view, block_id in added:
            if view >= 0 and voter not in faulty and voted.setdefault((voter, view), block_id) != block_id:
                suspect = True
        return suspect


class _UniqueQCSteps(IncrementalCheck):
    """Remembers each (view, block)'s honest signers and how many blocks of a view are certifiable."""

    def __init__(self, model: SystemModel) -> None:
        super().__init__(model)
        self.faulty = model.faulty_identities
        self.needed = byzantine_quorum(model.config.n, model.config.f) - len(self.faulty)  # honest signers a QC needs
        self.signers: dict[tuple[int, str], set[int]] = {}
        self.certifiable: dict[int, int] = {}  # view -> number of certifiable blocks

    def copy(self) -> _UniqueQCSteps:
        twin = _UniqueQCSteps.__new__(_UniqueQCSteps)
        twin.model, twin.faulty, twin.needed = self.model, self.faulty, self.needed
        twin.signers = {key: set(voters) for key, voters in self.signers.items()}
        twin.certifiable = dict(self.certifiable)
        return twin

    def signatures_added(self, added, after) -> bool:
        suspect = False
        for voter, view, block_id in added:
            if view < 0:
                continue  # a signed timeout, not a vote
            signers = self.signers.get((view, block_id))
            if signers is None:
                signers = self.signers[(view, block_id)] = set()
            elif len(signers) >= self.needed:
                continue  # certifiable already, and counted
            if voter not in self.faulty:
                signers.add(voter)
            if len(signers) >= self.needed:
                count = self.certifiable[view] = self.certifiable.get(view, 0) + 1
                suspect = suspect or count > 1
        return suspect


AGREEMENT = Property("Agreement", "always", agreement, "committed logs of honest replicas are prefixes of one another",
                     reads=HONEST_NODES, incremental=_AgreementSteps)
VALIDITY = Property("Validity", "always", validity, "honest replicas commit only submitted commands, each once",
                    reads=HONEST_NODES_AND_SUBMITTED, incremental=_ValiditySteps)
UNIQUE_QC_PER_VIEW = Property("UniqueQCPerView", "always", unique_qc_per_view, "no two blocks of one view can both gather a quorum",
                              reads=SIGNATURES, incremental=_UniqueQCSteps)
VOTE_ONCE_PER_VIEW = Property("VoteOncePerView", "always", vote_once_per_view, "an honest replica signs at most one block per view",
                              reads=SIGNATURES, incremental=_VoteOnceSteps)
QUORUM_INTEGRITY = Property("QuorumIntegrity", "always", quorum_integrity, "honest replicas hold only QCs with n-f distinct voters",
                            reads=HONEST_NODES, incremental=_QuorumSteps)
LOCK_MONOTONE = Property("LockMonotone", "always", lock_monotone, "an honest replica's lock view never decreases", over="transition",
                         reads=EACH_HONEST_NODE, incremental=_LockSteps)
COMMIT_MONOTONE = Property("CommitMonotone", "always", commit_monotone, "committed logs only grow, along one chain", over="transition",
                           reads=EACH_HONEST_NODE, incremental=_CommitSteps)
SOME_BLOCK_COMMITTED = Property("SomeBlockCommitted", "sometimes", some_block_committed, "witness: some honest replica commits a block",
                                reads=HONEST_NODES)
SOME_VIEW_CHANGE = Property("SomeViewChange", "sometimes", some_view_change, "witness: some honest replica leaves view 1",
                            reads=HONEST_NODES)
SOME_QC_FORMED = Property("SomeQCFormed", "sometimes", some_qc_formed, "witness: some honest replica holds a QC past genesis",
                          reads=HONEST_NODES)
EVERY_HONEST_COMMITS = Property("EveryHonestCommits", "eventually", every_honest_committed, "liveness: every honest replica commits a block",
                                reads=HONEST_NODES)

SAFETY = (AGREEMENT, VALIDITY, UNIQUE_QC_PER_VIEW, VOTE_ONCE_PER_VIEW, QUORUM_INTEGRITY, LOCK_MONOTONE, COMMIT_MONOTONE)
# What an exhaustive check may have to reach to count as a check at all (not vacuous; see the audit).
WITNESSES = (SOME_BLOCK_COMMITTED, SOME_VIEW_CHANGE, SOME_QC_FORMED)
ALL_PROPERTIES = SAFETY + WITNESSES + (EVERY_HONEST_COMMITS,)


def violations(model: SystemModel, state: SystemState, before: SystemState | None = None, properties=SAFETY) -> list[tuple[Property, str]]:
    """The `always` properties that fail in `state` (and on the step from `before`, if given)."""
    found = []
    for prop in properties:
        if prop.expectation != "always":
            continue
        if prop.over == "state":
            reason = prop.check(model, state)
        elif before is not None:
            reason = prop.check(model, before, state)
        else:
            continue
        if reason is not None:
            found.append((prop, reason))
    return found
