"""Checks a replica applies to delivered values before they may touch its state.

The message's own block and QC are checked in full (types, voters, quorum, leader). Their ancestry
is checked for structure only (every ancestor a block whose justify certifies its parent, views
strictly decreasing down to genesis), because the rules walk it: quorums deeper down were checked
by the honest voters of each QC, and signatures cannot be forged in the system model (see
system.check_unforged).

These are the plain checks: every call checks its value in full and remembers nothing. A replica
runs them through its `Config.validation`, `PLAIN` (a `Validation`) unless a driver opts into
`memo.MEMOISED`, the one layer that remembers what it found valid; its answers and errors are
exactly these (tests/hotstuff_spec/test_memo.py). `config` arguments are `Config` values (not
annotated: config.py imports this module for its default, PLAIN).
"""

from __future__ import annotations

from collections.abc import Container

from .errors import InvalidQC, InvalidTC, MalformedMessage, ViewOutOfRange
from .safety_rules import Rules
from .types import GENESIS, QC, TC, Block, View, is_genesis_qc


def is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


class Validation:
    """How a replica runs the checks of a delivered value: straight, in full, every time. The
    nested checks (a QC's block, a block's ancestry) go through the same value, so that a
    subclass that remembers results (memo.MemoisedValidation) is consulted at every level."""

    __slots__ = ()

    def ancestry(self, block: Block) -> None:
        check_ancestry(block)

    def block_shape(self, config, block: object) -> None:
        check_block_shape(config, block, self)

    def qc(self, config, rules: Rules, qc: object) -> None:
        check_qc(config, rules, qc, self)


PLAIN = Validation()


def check_ancestry(block: Block, known: Container[str] = ()) -> list[str]:
    """Every block from `block` down to genesis, or down to a block whose id is in `known`: int
    view, a QC justify for exactly its parent, with the parent's view, and a lower view than the
    child. Returns the ids of the blocks it checked."""
    visited = []
    current: object = block
    while current != GENESIS:
        if not isinstance(current, Block):
            raise MalformedMessage(f"ancestry contains {type(current).__name__} where a Block belongs")
        if current.id in known:
            break
        justify, parent = current.justify, current.parent
        if not is_int(current.view) or not isinstance(justify, QC) or not isinstance(parent, Block):
            raise MalformedMessage(f"ancestor {current.id[:8]} is malformed (view, justify or parent)")
        if justify.block != parent or not is_int(parent.view) or justify.view != parent.view or parent.view >= current.view:
            raise MalformedMessage(f"ancestor v{current.view} {current.id[:8]} is not justified by a QC for its parent")
        visited.append(current.id)
        current = parent
    return visited


def check_block_shape(config, block: object, validation: Validation = PLAIN) -> None:
    """A non-genesis block: int view >= 1, a tuple of commands, a known proposer, and a justify QC
    for a lower view whose block is exactly the parent (its ancestry checked by `validation`)."""
    if not isinstance(block, Block):
        raise MalformedMessage(f"expected a Block, got {type(block).__name__}")
    if not is_int(block.view) or block.view < 1:
        raise MalformedMessage(f"block view must be an integer >= 1, got {block.view!r}")
    if not isinstance(block.commands, tuple):
        raise MalformedMessage(f"block commands must be a tuple, got {type(block.commands).__name__}")
    if not config.is_replica(block.proposer):
        raise MalformedMessage(f"block proposer {block.proposer!r} is not a replica")
    justify = block.justify
    if not isinstance(justify, QC):
        raise MalformedMessage(f"block justify must be a QC, got {type(justify).__name__}")
    if not isinstance(block.parent, Block):
        raise MalformedMessage(f"block parent must be a Block, got {type(block.parent).__name__}")
    if not isinstance(justify.block, Block) or block.parent != justify.block:
        raise MalformedMessage(
            f"block v{block.view} justify does not match its parent: parent {block.parent.id[:8]}, "
            f"justify QC for {getattr(justify.block, 'id', repr(justify.block))[:8]}"
        )
    if not is_int(justify.view) or justify.view >= block.view:
        raise MalformedMessage(f"block v{block.view} is justified by a QC of view {justify.view!r}, not an earlier one")
    validation.ancestry(block.parent)


def check_qc(config, rules: Rules, qc: object, validation: Validation = PLAIN) -> None:
    """A QC: the genesis QC, or n-f (rules.quorum_size) distinct, known, sorted voters for a
    well-formed block of the same view (its block checked by `validation`)."""
    if not isinstance(qc, QC):
        raise MalformedMessage(f"expected a QC, got {type(qc).__name__}")
    if not is_int(qc.view) or qc.view < 0:
        raise InvalidQC(f"QC view must be an integer >= 0, got {qc.view!r}", view=qc.view)
    if not isinstance(qc.voters, tuple):
        raise InvalidQC(f"QC voters must be a tuple, got {type(qc.voters).__name__}", view=qc.view)
    if qc.view == 0:
        if not is_genesis_qc(qc):
            raise InvalidQC("a view-0 QC must be the genesis QC (genesis block, no voters)", view=0, voters=qc.voters)
        return
    if not isinstance(qc.block, Block) or qc.block == GENESIS:
        raise InvalidQC(f"QC of view {qc.view} must certify a non-genesis block", view=qc.view)
    if qc.block.view != qc.view:
        raise InvalidQC(f"QC view {qc.view} does not match its block's view {qc.block.view!r}", view=qc.view)
    voters = qc.voters
    unknown = [v for v in voters if not config.is_replica(v)]
    if unknown:
        raise InvalidQC(f"QC of view {qc.view} has unknown voters {unknown}", view=qc.view, voters=voters)
    if len(set(voters)) != len(voters):
        duplicates = sorted({v for v in voters if voters.count(v) > 1})
        raise InvalidQC(f"QC of view {qc.view} has duplicate voters {duplicates}", view=qc.view, voters=voters)
    if list(voters) != sorted(voters):
        raise InvalidQC(f"QC of view {qc.view} voters are not in canonical (sorted) order", view=qc.view, voters=voters)
    quorum = rules.quorum_size(config.n, config.f)
    if len(voters) < quorum:
        raise InvalidQC(
            f"QC of view {qc.view} has {len(voters)} voters, fewer than the quorum of {quorum}",
            view=qc.view, voters=voters, quorum=quorum,
        )
    validation.block_shape(config, qc.block)


def check_tc(config, rules: Rules, tc: object, view: View) -> None:
    """A timeout certificate for `view` (the view of the block it comes with): n-f (rules.quorum_size)
    distinct, known, sorted signers, each with an integer high-QC view below `view` (a NEW-VIEW for
    a view carries a QC of an earlier one). That honest signers really signed their entries is the
    system model's unforgeability (system.check_unforged), as for a QC's voters."""
    if not isinstance(tc, TC):
        raise MalformedMessage(f"expected a TC, got {type(tc).__name__}")
    if not is_int(tc.view) or tc.view != view:
        raise InvalidTC(f"TC of view {tc.view!r} comes with a block of view {view}", view=tc.view)
    signers, high = tc.signers, tc.high_qc_views
    if not isinstance(signers, tuple) or not isinstance(high, tuple) or len(signers) != len(high):
        raise InvalidTC(f"TC of view {view} must give one high-QC view per signer, as two tuples", view=view, signers=signers)
    unknown = [s for s in signers if not config.is_replica(s)]
    if unknown:
        raise InvalidTC(f"TC of view {view} has unknown signers {unknown}", view=view, signers=signers)
    if len(set(signers)) != len(signers) or list(signers) != sorted(signers):
        raise InvalidTC(f"TC of view {view} signers are duplicated or not in canonical (sorted) order", view=view, signers=signers)
    quorum = rules.quorum_size(config.n, config.f)
    if len(signers) < quorum:
        raise InvalidTC(f"TC of view {view} has {len(signers)} signers, fewer than the quorum of {quorum}",
                        view=view, signers=signers, quorum=quorum)
    if not all(is_int(h) and 0 <= h < view for h in high):
        raise InvalidTC(f"TC of view {view} reports high-QC views {high!r}, not integers in 0..{view - 1}", view=view, signers=signers)


def check_view_in_range(config, view: object, current: View) -> None:
    """Reject views below 1 or beyond `current + config.view_window` (bounds the work and the
    view jumps a Byzantine sender can force; QCs carried by the message count toward `current`)."""
    if not is_int(view) or view < 1 or view > current + config.view_window:
        raise ViewOutOfRange(view, current, config.view_window)
