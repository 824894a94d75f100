"""Checks a replica applies to delivered values before they may touch its state.

The message's own block and QC are checked in full (types, voters, quorum, leader). Their ancestry
is checked for structure only (every ancestor a block whose justify certifies its parent, views
strictly decreasing down to genesis), because the rules walk it: quorums deeper down were checked
by the honest voters of each QC, and signatures cannot be forged in the system model (see
system.check_unforged). Structural validity of a block is a fact about its content, so blocks
found well-formed are remembered by id: each ancestry is walked once, not once per message.
A block or QC object found valid is remembered (by identity, with the replicas and quorum it was
checked against): one broadcast proposal reaches every replica, and the votes and NEW-VIEWs after
it carry the same block and QC objects, so each is checked in full once.
"""

from __future__ import annotations

from .config import Config
from .errors import InvalidQC, MalformedMessage, ViewOutOfRange
from .safety_rules import Rules
from .types import GENESIS, QC, Block, View, is_genesis_qc


def is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


_WELL_FORMED: dict[str, None] = {}  # ids of blocks whose ancestry is well-formed (a memo only)
_MEMO_LIMIT = 1 << 16
# id(value) -> (value, replicas, quorum) for blocks (quorum None) and QCs found valid (a memo
# only); holding the value keeps its id from being reused while the entry exists.
_VALID: dict[int, tuple[object, tuple, int | None]] = {}


def _known_valid(value: object, replicas: tuple, quorum: int | None) -> bool:
    entry = _VALID.get(id(value))
    return entry is not None and entry[0] is value and entry[2] == quorum and (entry[1] is replicas or entry[1] == replicas)


def _remember_valid(value: object, replicas: tuple, quorum: int | None) -> None:
    if len(_VALID) > _MEMO_LIMIT:
        _VALID.clear()
    _VALID[id(value)] = (value, replicas, quorum)


def check_ancestry(block: Block) -> None:
    """Every block from `block` down to genesis: int view, a QC justify for exactly its parent,
    with the parent's view, and a lower view than the child."""
    visited = []
    current: object = block
    while current != GENESIS:
        if not isinstance(current, Block):
            raise MalformedMessage(f"ancestry contains {type(current).__name__} where a Block belongs")
        if current.id in _WELL_FORMED:
            break
        justify, parent = current.justify, current.parent
        if not is_int(current.view) or not isinstance(justify, QC) or not isinstance(parent, Block):
            raise MalformedMessage(f"ancestor {current.id[:8]} is malformed (view, justify or parent)")
        if justify.block != parent or not is_int(parent.view) or justify.view != parent.view or parent.view >= current.view:
            raise MalformedMessage(f"ancestor v{current.view} {current.id[:8]} is not justified by a QC for its parent")
        visited.append(current.id)
        current = parent
    if len(_WELL_FORMED) > _MEMO_LIMIT:
        _WELL_FORMED.clear()
    _WELL_FORMED.update(dict.fromkeys(visited))


def check_block_shape(config: Config, block: object) -> None:
    """A non-genesis block: int view >= 1, a tuple of commands, a known proposer, and a justify QC
    for a lower view whose block is exactly the parent."""
    if _known_valid(block, config.replicas, None):
        return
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
    check_ancestry(block.parent)
    _remember_valid(block, config.replicas, None)


def check_qc(config: Config, rules: Rules, qc: object) -> None:
    """A QC: the genesis QC, or n-f (rules.quorum_size) distinct, known, sorted voters for a
    well-formed block of the same view."""
    quorum = rules.quorum_size(config.n, config.f)
    if _known_valid(qc, config.replicas, quorum):
        return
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
    if len(voters) < quorum:
        raise InvalidQC(
            f"QC of view {qc.view} has {len(voters)} voters, fewer than the quorum of {quorum}",
            view=qc.view, voters=voters, quorum=quorum,
        )
    check_block_shape(config, qc.block)
    _remember_valid(qc, config.replicas, quorum)


def check_view_in_range(config: Config, view: object, current: View) -> None:
    """Reject views below 1 or beyond `current + config.view_window` (bounds the work and the
    view jumps a Byzantine sender can force; QCs carried by the message count toward `current`)."""
    if not is_int(view) or view < 1 or view > current + config.view_window:
        raise ViewOutOfRange(view, current, config.view_window)
