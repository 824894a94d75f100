"""The safety-critical decisions of Chained HotStuff, as named functions gathered in a `Rules` value.

Everything a mutant may change lives here; a mutant is another `Rules` value built with
`dataclasses.replace(HOTSTUFF, ...)`, never an edited copy of the replica code. Rule functions
must be module-level functions (picklable, nameable in reports).

For a QC on b'' (the "one-chain"), b' = b''.justify.block (two-chain) and b = b'.justify.block
(three-chain), as in Alg. 4, procedure update(b*), lines 2-4 of arXiv:1803.05069v6.

Variants of the protocol are other values of `Rules` too, each in a module of its own so that the
mutation score of this module stays the HotStuff audit's: two_chain.TWO_CHAIN.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .leader_election import CONFIG_SCHEDULE, ConfigSchedule, LeaderReputation
from .types import QC, TC, Block, ReplicaId, View, extends


def safe_node(block: Block, qc: QC, locked: Block) -> bool:
    """Alg. 4 line 16: vote only if b_new extends b_lock (safety) or its justify QC is for a block
    newer than b_lock (liveness: a QC proves n-f replicas moved past the lock)."""
    return extends(block, locked) or qc.view > locked.view


def lock_on_two_chain(locked: Block, qc: QC) -> Block:
    """Alg. 4 lines 6-7: lock b' when b'.view > b_lock.view (COMMIT phase on b')."""
    one_chain = qc.block
    two_chain = one_chain.justify.block if one_chain.justify is not None else None
    if two_chain is not None and two_chain.view > locked.view:
        return two_chain
    return locked


def commit_on_consecutive_three_chain(qc: QC) -> Block | None:
    """Alg. 4 lines 8-10: commit b when b'' -> b' -> b are direct parents in consecutive views.

    Without dummy blocks, "direct parent" alone does not imply consecutive views, so the views are
    checked explicitly (relab/hotstuff #249 was exactly this gap).
    """
    b2 = qc.block
    b1 = b2.justify.block if b2.justify is not None else None
    b0 = b1.justify.block if b1 is not None and b1.justify is not None else None
    if b1 is None or b0 is None:
        return None
    if b2.parent == b1 and b1.parent == b0 and b2.view == b1.view + 1 == b0.view + 2:
        return b0
    return None


def fresh_view(view: View, last_voted_view: View) -> bool:
    """Alg. 4 line 16: b_new.height > vheight, i.e. one vote per view, in increasing views."""
    return view > last_voted_view


def byzantine_quorum(n: int, f: int) -> int:
    """n - f votes: with n >= 3f+1 any two quorums share at least f+1 replicas, one of them honest."""
    return n - f


def keep_higher_qc(current: QC, candidate: QC) -> QC:
    """Alg. 5, updateQCHigh: keep the QC for the higher block."""
    return candidate if candidate.view > current.view else current


def count_by_voter(voter: ReplicaId, via_node: int | None) -> object:
    """Votes are counted per signing identity: two nodes sharing a key (twins) count once."""
    return voter


def no_certificate_needed(block: Block, tc: TC | None) -> bool:
    """HotStuff votes on safe_node alone: a view change needs no certificate (Alg. 5)."""
    return True


@dataclass(frozen=True, slots=True)
class Rules:
    """The decisions a replica delegates; HOTSTUFF is the protocol as specified.

    safe_node(block, qc, locked) -> bool           may I vote for `block` justified by `qc`?
    lock_update(locked, qc) -> Block                 the lock after observing `qc`
    commit_rule(qc) -> Block | None                  the block that `qc` commits, if any
    is_fresh_vote(view, last_voted_view) -> bool     may I vote in `view` at all?
    quorum_size(n, f) -> int                         votes (or NEW-VIEWs) that make a quorum
    update_qc_high(current, candidate) -> QC         qc_high after learning `candidate`
    vote_key(voter, via_node) -> key                 what distinct votes are counted by
    advance_on_timeout                               does a local timeout start the next view?
    new_view_carries_vote                            does NEW-VIEW re-send the latest vote?
    safe_to_vote(block, tc) -> bool                  does the view change the block follows allow a vote?
    timeout_certificates                             are NEW-VIEWs signed timeouts that a leader gathers
                                                     into the TC it attaches to a proposal on NEW-VIEWs?
    leader_election                                  who leads a view (leader_election.py): the
                                                     config's schedule, or leader reputation
    """

    name: str = "hotstuff"
    safe_node: Callable[[Block, QC, Block], bool] = safe_node
    lock_update: Callable[[Block, QC], Block] = lock_on_two_chain
    commit_rule: Callable[[QC], Block | None] = commit_on_consecutive_three_chain
    is_fresh_vote: Callable[[View, View], bool] = fresh_view
    quorum_size: Callable[[int, int], int] = byzantine_quorum
    update_qc_high: Callable[[QC, QC], QC] = keep_higher_qc
    vote_key: Callable[[ReplicaId, int | None], object] = count_by_voter
    advance_on_timeout: bool = True
    new_view_carries_vote: bool = True
    safe_to_vote: Callable[[Block, TC | None], bool] = no_certificate_needed
    timeout_certificates: bool = False
    leader_election: ConfigSchedule | LeaderReputation = CONFIG_SCHEDULE

    def describe(self) -> dict[str, str]:
        """Each rule by its qualified function name (what an audit digests and reports)."""
        out: dict[str, str] = {"name": self.name}
        for field_name in self.__dataclass_fields__:
            value = getattr(self, field_name)
            if callable(value):
                out[field_name] = f"{value.__module__}.{value.__qualname__}"
            elif field_name != "name":
                out[field_name] = repr(value)
        return out


HOTSTUFF = Rules()
