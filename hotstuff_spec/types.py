"""Immutable protocol values: blocks, quorum and timeout certificates, and the three message kinds."""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field

from .encoding import digest

ReplicaId = int
BlockId = str
View = int
Command = Hashable


@dataclass(frozen=True, slots=True, eq=False)
class Block:
    """A node of the block tree: (parent, view, commands, justify QC), named by its content hash.

    The parent is held by reference, so a block carries its whole ancestry (the model assumes
    block synchronisation: a replica never lacks an ancestor). Equality and hashing go by `id`,
    which is stable across processes (unlike Python's salted `hash` of strings).
    """

    parent: Block | None
    view: View
    commands: tuple[Command, ...]
    justify: QC | None
    proposer: ReplicaId | None
    id: BlockId = field(init=False, repr=False)
    _hash: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        parent_id = self.parent.id if isinstance(self.parent, Block) else self.parent
        block_id = digest(("block", parent_id, self.view, self.commands, self.justify, self.proposer))
        object.__setattr__(self, "id", block_id)
        object.__setattr__(self, "_hash", int(block_id[:16], 16))

    def content_digest(self) -> BlockId:
        return self.id

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Block) and other.id == self.id

    def __hash__(self) -> int:
        return self._hash

    def __repr__(self) -> str:
        return f"Block(v{self.view}, {self.id[:8]}, by={self.proposer}, cmds={self.commands!r})"

    def __reduce__(self):  # pickle by fields; the id is recomputed (and so re-checked) on load
        return (Block, (self.parent, self.view, self.commands, self.justify, self.proposer))

    def ancestors(self):
        """This block, then its parent, grandparent, ..., down to genesis."""
        block: Block | None = self
        while isinstance(block, Block):
            yield block
            block = block.parent


@dataclass(frozen=True, slots=True)
class QC:
    """Quorum certificate: `voters` (sorted replica ids) signed a vote for `block` in `view`."""

    view: View
    block: Block
    voters: tuple[ReplicaId, ...]

    def __repr__(self) -> str:
        block_id = self.block.id[:8] if isinstance(self.block, Block) else repr(self.block)
        return f"QC(v{self.view}, {block_id}, voters={self.voters})"


@dataclass(frozen=True, slots=True)
class TC:
    """Timeout certificate for `view` (Jolteon; DiemBFT v4 TimeoutCertificate): `signers` (sorted
    replica ids) each signed a NEW-VIEW for `view` reporting its highest QC of view
    `high_qc_views[i]` (DiemBFT v4's tmo_high_qc_rounds). Only rules with timeout certificates
    (Rules.timeout_certificates) make or read one."""

    view: View
    signers: tuple[ReplicaId, ...]
    high_qc_views: tuple[View, ...]

    @property
    def highest_qc_view(self) -> View:
        """max(tc.tmo_high_qc_rounds) of DiemBFT v4's safe_to_extend."""
        return max(self.high_qc_views)


@dataclass(frozen=True, slots=True)
class Proposal:
    """MSG(generic, b_new, ⊥) from the leader of `block.view` (Alg. 4, onPropose); under timeout
    certificates, `tc` is the TC for `block.view` when the leader proposes on NEW-VIEWs rather than
    on a QC of the previous view (Jolteon's proposal with last_round_tc)."""

    block: Block
    tc: TC | None = None

    def __hash__(self) -> int:
        # Not the generated hash of (block, tc): before Python 3.12 hash(None) is the address of
        # None, which differs from process to process, and the order of a set of envelopes (and so
        # a reduced search's state count) must not. Without a TC it is the hash of (block,), as
        # before TCs existed.
        return hash((self.block,)) if self.tc is None else hash((self.block, self.tc))


@dataclass(frozen=True, slots=True)
class Vote:
    """voteMsg(generic, b, ⊥): `voter` votes for `block` in `block.view`."""

    block: Block
    voter: ReplicaId

    @property
    def view(self) -> View:
        return self.block.view


@dataclass(frozen=True, slots=True)
class NewView:
    """Msg(new-view, ⊥, qc_high): `sender` entered `view` and reports its highest QC (Alg. 5).

    `vote` re-sends the sender's latest vote when it is newer than `qc`: that vote went to a
    leader who may have crashed, and without it round-robin with one crashed replica in n=4
    never gathers three consecutive QCs (see Rules.new_view_carries_vote).
    """

    view: View
    qc: QC
    sender: ReplicaId
    vote: Vote | None = None

    def __hash__(self) -> int:
        # As Proposal's: without a vote, leave hash(None), an address before Python 3.12, out.
        fields = (self.view, self.qc, self.sender)
        return hash(fields) if self.vote is None else hash((*fields, self.vote))


Message = Proposal | Vote | NewView

GENESIS = Block(parent=None, view=0, commands=(), justify=None, proposer=None)
GENESIS_QC = QC(view=0, block=GENESIS, voters=())


def message_view(message: object) -> View | None:
    """The view a message belongs to (a NEW-VIEW's view, a proposal's or vote's block view), or
    None for anything that is not a well-typed message."""
    view = getattr(message, "view", None)
    if not isinstance(view, int):
        view = getattr(getattr(message, "block", None), "view", None)
    return view if isinstance(view, int) and not isinstance(view, bool) else None


def is_genesis_qc(qc: QC) -> bool:
    return qc.view == 0 and qc.block == GENESIS and qc.voters == ()


def extends(block: Block, ancestor: Block) -> bool:
    """True when `ancestor` is `block` or one of its ancestors (views strictly decrease upwards)."""
    for candidate in block.ancestors():
        if candidate.view < ancestor.view:
            return False
        if candidate == ancestor:
            return True
    return False
