"""Equivalent rewrites of every HotStuff rule function: consensus changes an audit must pass unchanged.

Each rewrite computes what the protocol's function computes on every input a run can present to
it, written differently (reordered conditions, a negated comparison, an explicit loop, `>=` where
the equal case cannot arise). Audited as `--rules examples.equivalent_rules:NAME` against the
unmutated baseline, each must give an empty behavioural diff: same verdicts, same reachable
outcomes, same state counts. The comment on each says why it is equivalent.
"""

from __future__ import annotations

from dataclasses import replace

from hotstuff_spec import HOTSTUFF, QC, Block
from hotstuff_spec.types import extends

# ----------------------------------------------------------------------------- safe_node


def safe_node_liveness_first(block: Block, qc: QC, locked: Block) -> bool:
    """The two clauses of a disjunction swapped (both are pure)."""
    return qc.view > locked.view or extends(block, locked)


def safe_node_de_morgan(block: Block, qc: QC, locked: Block) -> bool:
    """not (not A and not B) == A or B."""
    return not (not extends(block, locked) and qc.view <= locked.view)


def safe_node_explicit_walk(block: Block, qc: QC, locked: Block) -> bool:
    """`extends` written out: walk the ancestry from the block down; views strictly decrease along
    it, so the lock cannot appear below a view lower than its own."""
    if qc.view > locked.view:
        return True
    ancestor = block
    while isinstance(ancestor, Block) and ancestor.view >= locked.view:
        if ancestor == locked:
            return True
        ancestor = ancestor.parent
    return False


# ----------------------------------------------------------------------------- lock_update


def lock_on_two_chain_or_equal(locked: Block, qc: QC) -> Block:
    """`>=` instead of `>`: b' and the lock are both certified, and at most one block per view can
    be certified (UniqueQCPerView), so equal views mean the same block."""
    one_chain = qc.block
    two_chain = one_chain.justify.block if one_chain.justify is not None else None
    if two_chain is not None and two_chain.view >= locked.view:
        return two_chain
    return locked


def lock_on_two_chain_early_return(locked: Block, qc: QC) -> Block:
    """Guard clauses instead of one condition."""
    justify = qc.block.justify
    if justify is None:
        return locked
    if justify.block.view <= locked.view:
        return locked
    return justify.block


def lock_on_two_chain_by_max(locked: Block, qc: QC) -> Block:
    """The higher of the lock and b' by view; `max` keeps the first on a tie, the lock."""
    justify = qc.block.justify
    if justify is None:
        return locked
    return max((locked, justify.block), key=lambda block: block.view)


# ----------------------------------------------------------------------------- commit_rule


def _chain(qc: QC) -> tuple[Block, Block | None, Block | None]:
    b2 = qc.block
    b1 = b2.justify.block if b2.justify is not None else None
    b0 = b1.justify.block if b1 is not None and b1.justify is not None else None
    return b2, b1, b0


def commit_views_first(qc: QC) -> Block | None:
    """The consecutive-view test before the parent test (a conjunction of pure tests)."""
    b2, b1, b0 = _chain(qc)
    if b1 is None or b0 is None:
        return None
    if b2.view - b1.view == 1 and b1.view - b0.view == 1 and b2.parent == b1 and b1.parent == b0:
        return b0
    return None


def commit_by_view_list(qc: QC) -> Block | None:
    """Consecutive views as a list comparison: [v0, v0+1, v0+2]."""
    b2, b1, b0 = _chain(qc)
    if b0 is None:  # b0 is None whenever b1 is
        return None
    direct = b2.parent == b1 and b1.parent == b0
    return b0 if direct and [b0.view, b1.view, b2.view] == list(range(b0.view, b0.view + 3)) else None


def commit_nested(qc: QC) -> Block | None:
    """The same tests as nested conditions, one link at a time."""
    b2 = qc.block
    if b2.justify is None:
        return None
    b1 = b2.justify.block
    if b2.parent != b1 or b2.view != b1.view + 1:
        return None
    if b1.justify is None:
        return None
    b0 = b1.justify.block
    if b1.parent != b0 or b1.view != b0.view + 1:
        return None
    return b0


# ----------------------------------------------------------------------------- is_fresh_vote


def fresh_view_negated(view: int, last_voted_view: int) -> bool:
    return not view <= last_voted_view


def fresh_view_difference(view: int, last_voted_view: int) -> bool:
    return view - last_voted_view > 0


def fresh_view_successor(view: int, last_voted_view: int) -> bool:
    """Views are integers: v > w exactly when v >= w + 1."""
    return view >= last_voted_view + 1


# ----------------------------------------------------------------------------- quorum_size


def quorum_by_range(n: int, f: int) -> int:
    return len(range(f, n))


def quorum_negated(n: int, f: int) -> int:
    return -(f - n)


def quorum_counted(n: int, f: int) -> int:
    return sum(1 for _ in range(n - f))


# ----------------------------------------------------------------------------- update_qc_high


def keep_higher_qc_by_max(current: QC, candidate: QC) -> QC:
    """`max` keeps the first on a tie: the current QC, as the protocol does."""
    return max((current, candidate), key=lambda qc: qc.view)


def keep_higher_qc_flipped(current: QC, candidate: QC) -> QC:
    return current if current.view >= candidate.view else candidate


def keep_higher_qc_guard(current: QC, candidate: QC) -> QC:
    if candidate.view <= current.view:
        return current
    return candidate


# ----------------------------------------------------------------------------- vote_key


def count_by_voter_in_tuple(voter: int, via_node: int | None) -> object:
    """A one-to-one image of the voter: distinct voters stay distinct keys."""
    return (voter,)


def count_by_voter_string(voter: int, via_node: int | None) -> object:
    return f"replica-{voter}"


def count_by_voter_negated(voter: int, via_node: int | None) -> object:
    return -voter - 1


REWRITES = {
    "safe_node": (safe_node_liveness_first, safe_node_de_morgan, safe_node_explicit_walk),
    "lock_update": (lock_on_two_chain_or_equal, lock_on_two_chain_early_return, lock_on_two_chain_by_max),
    "commit_rule": (commit_views_first, commit_by_view_list, commit_nested),
    "is_fresh_vote": (fresh_view_negated, fresh_view_difference, fresh_view_successor),
    "quorum_size": (quorum_by_range, quorum_negated, quorum_counted),
    "update_qc_high": (keep_higher_qc_by_max, keep_higher_qc_flipped, keep_higher_qc_guard),
    "vote_key": (count_by_voter_in_tuple, count_by_voter_string, count_by_voter_negated),
}

# One Rules value per rewrite, named after its function: `--rules examples.equivalent_rules:SAFE_NODE_DE_MORGAN`.
for _field, _functions in REWRITES.items():
    for _function in _functions:
        globals()[_function.__name__.upper()] = replace(HOTSTUFF, name=_function.__name__.replace("_", "-"), **{_field: _function})
