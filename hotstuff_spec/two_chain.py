"""The two-chain protocol with timeout certificates as a `Rules` value: TWO_CHAIN, and its rule functions.

Jolteon (Gelashvili, Kokoris-Kogias, Sonnino, Spiegelman, Xiang: "Jolteon and Ditto: Network-Adaptive
Efficient Consensus with Asynchronous Fallback", FC 2022, Section 4 and its Figure 2 pseudocode) in
the form of DiemBFT v4's Safety module (safe_to_vote, safe_to_extend, commit_state_id_candidate,
update_highest_qc_round). The replica code is HotStuff's (replica.py); only these values differ
(docs/protocol-variants.md). Kept apart from safety_rules.py so that a mutation run of that module,
killed by the HotStuff audit, does not count mutants of rules only a two-chain audit runs.
"""

from __future__ import annotations

from .safety_rules import Rules
from .types import QC, TC, Block


def no_lock_comparison(block: Block, qc: QC, locked: Block) -> bool:
    """DiemBFT v4 safe_to_vote compares no lock with the block: the lock (the highest QC view) enters
    a vote only through a timeout certificate, in consecutive_or_certified_extension."""
    return True


def lock_on_one_chain(locked: Block, qc: QC) -> Block:
    """DiemBFT v4 update_highest_qc_round (Jolteon's "locked round" is the highest QC's round):
    the lock is the block of the highest QC observed, b''."""
    return qc.block if qc.block.view > locked.view else locked


def commit_on_consecutive_two_chain(qc: QC) -> Block | None:
    """DiemBFT v4 commit_state_id_candidate (Jolteon Fig. 2, commit rule): a QC for b'' whose justify
    certifies its direct parent b' with b''.view == b'.view + 1 commits b'."""
    b2 = qc.block
    b1 = b2.justify.block if b2.justify is not None else None
    if b1 is None or b1.justify is None:
        return None
    if b2.parent == b1 and b2.view == b1.view + 1:
        return b1
    return None


def consecutive_or_certified_extension(block: Block, tc: TC | None) -> bool:
    """DiemBFT v4 safe_to_vote without its freshness test (that is Rules.is_fresh_vote; Jolteon Fig. 2,
    voting rule): the block's QC is of the previous view (consecutive(block_round, qc_round)), or
    the proposal carries a TC for the block's view and the QC is at least as high as every QC its
    signers reported (safe_to_extend: qc_round >= max(tc.tmo_high_qc_rounds)). DiemBFT's TC is for
    the round the leader times out of; ours counts the NEW-VIEWs of the view being entered, so
    "tc.round + 1 == block_round" reads "tc.view == block.view" here."""
    if block.justify.view + 1 == block.view:
        return True
    return tc is not None and tc.view == block.view and block.justify.view >= tc.highest_qc_view


TWO_CHAIN = Rules(
    name="two-chain",
    safe_node=no_lock_comparison,
    lock_update=lock_on_one_chain,
    commit_rule=commit_on_consecutive_two_chain,
    safe_to_vote=consecutive_or_certified_extension,
    timeout_certificates=True,
)
