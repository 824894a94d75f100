"""Leader election as a value of the Rules: the config's schedule, or leader reputation read off the chain a block extends.

An election answers two questions, each a function of values every replica involved holds:
- `leader(config, view)`: the view-change leader of a view, to whom NEW-VIEWs go and who may
  propose on them: the config's schedule (round-robin, or a scenario's explicit leaders);
- `collector(config, block)`: the leader of the view after `block` that extends it directly, to
  whom the votes for `block` go;
and a replica may propose in a view as its view-change leader (on any QC) or as the collector of
the votes for the block of the view before (on that block's QC: replica.leads). The default,
CONFIG_SCHEDULE, answers `Config.leader(view)` to both, exactly as before elections were values.

LeaderReputation follows the LeaderElection module of DiemBFT v4 (Diem Team, "DiemBFT v4: State
Machine Replication in the Diem Blockchain", 2021: elect_reputation_leader's active validators =
signers of the last `window` QCs less the last `exclude` authors, pick_one seeded by the round),
with two departures explained in docs/leader-reputation.md: the election is a function of the
chain a proposal extends, not of a per-replica map of leaders elected from observed QCs
(update_leaders), so replicas that voted for the same block agree on the next leader whatever
else a Byzantine replica showed them; and it prefers recent authors and leaves out the replicas
most often suspected of the views the chain skips (after Aptos' ProposerAndVoter reputation,
which weighs failed proposers out).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from functools import lru_cache

from .encoding import digest
from .errors import ConfigError
from .types import QC, Block, ReplicaId, View


@dataclass(frozen=True, slots=True)
class ConfigSchedule:
    """Every question answered by Config.leader(view): the static schedule."""

    static = True  # leaders never depend on a replica's history (reductions may rely on it)

    def leader(self, config, view: View) -> ReplicaId:
        return config.leader(view)

    def collector(self, config, block: Block) -> ReplicaId:
        return config.leader(block.view + 1)


CONFIG_SCHEDULE = ConfigSchedule()


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True, slots=True)
class LeaderReputation:
    """Leader reputation over the chain a block extends: the leader of view w on a direct extension
    of block p (p.view = w - 1) is `elect(p, w)`; a view change (NEW-VIEWs, any QC) stays the
    schedule's, so replicas that saw different QCs still agree where to send them.

    window: how many blocks of p's chain (p first) the election reads;
    exclude: the authors of the newest `exclude` of them are left out (DiemBFT v4's last_authors:
    a leader does not keep the role);
    exclude_failed: the replicas suspected most often of the views the chain skips in the window
    are left out (see `suspected`);
    prefer_authors: the candidates are the window's authors first, its QCs' signers only when no
    author is left (DiemBFT v4 takes the signers: a replica that votes but hides its proposals
    stays active there).
    """

    window: int = 10
    exclude: int = 2
    exclude_failed: bool = True
    prefer_authors: bool = True
    static = False

    def __post_init__(self) -> None:
        if not _is_int(self.window) or self.window < 1:
            raise ConfigError(f"leader reputation window must be a positive integer, got {self.window!r}")
        if not _is_int(self.exclude) or self.exclude < 0:
            raise ConfigError(f"leader reputation exclude must be a non-negative integer, got {self.exclude!r}")

    def leader(self, config, view: View) -> ReplicaId:
        return config.leader(view)

    def collector(self, config, block: Block) -> ReplicaId:
        return elect(self, config, block, block.view + 1)


def _chain(block: Block, length: int) -> list[Block]:
    """`block` and its ancestors, newest first, at most `length`, stopping before genesis."""
    chain = []
    while len(chain) < length and block.justify is not None:
        chain.append(block)
        block = block.parent
    return chain


@lru_cache(maxsize=1 << 14)
def elect(election: LeaderReputation, config, parent: Block, view: View) -> ReplicaId:
    """The leader of `view` on a direct extension of `parent`, from parent's chain alone: the
    window's authors (or, with none left, the signers of the window's QCs below parent's own) less
    the suspects of its skipped views and less the newest `exclude` authors. When that leaves
    nobody, the last authors are let back in oldest first, but not parent's own proposer: the
    schedule's leader comes first, unless it is a suspect; then parent's proposer; nobody at all:
    the schedule's leader. The pick is deterministic, seeded by the view (DiemBFT v4
    pick_one(seed = round))."""
    chain = _chain(parent, election.window)
    authors = {block.proposer for block in chain}
    # below parent's own justify: a hypothetical child's election (suspected) reads only known QCs
    signers = {voter for block in chain[1:] for voter in block.justify.voters}
    failed = suspected(election, config, chain) if election.exclude_failed else set()
    pools = ((authors, signers | authors) if election.prefer_authors else (signers,))
    scheduled = config.leader(view)
    # the last authors come back oldest first; the parent's own proposer only after the schedule's leader
    left_out = [failed | {block.proposer for block in chain[:last]} for last in range(election.exclude, 0, -1)]
    for active in (*(pool - out for out in left_out for pool in pools), {scheduled} - failed,
                   *(pool - failed for pool in pools)):
        if active:
            ordered = sorted(active)
            return ordered[int(digest(("leader-reputation", view), 8), 16) % len(ordered)]
    return scheduled


def gap_suspects(election: LeaderReputation, config, parent: Block) -> tuple[ReplicaId, ReplicaId]:
    """Who can have failed the view after `parent` when the chain skips it: the leader elected to
    extend parent (it proposed nothing, or too few saw it), or the leader that chain elects next
    (it collected the votes for that proposal and hid their QC). The second is elected as if the
    first had proposed, which the chain allows: an election reads no QC above parent's."""
    first = elect(election, config, parent, parent.view + 1)
    # the QC's voters are unknown and unread (elect reads signers below its parent's justify)
    hypothetical = Block(parent=parent, view=parent.view + 1, commands=(), justify=QC(parent.view, parent, ()), proposer=first)
    return first, elect(election, config, hypothetical, parent.view + 2)


def suspected(election: LeaderReputation, config, chain: list[Block]) -> set[ReplicaId]:
    """Suspicion counted over the window: a block of the chain whose parent is older than the view
    before it names the two suspects of the view it skips after the parent (gap_suspects); a block
    that directly extends its parent but was proposed by the view-change leader names the leader
    elected to extend that parent, which did not (its failure is otherwise invisible: the
    view-change leader gathered the QC from the NEW-VIEWs' re-sent votes). The replicas named most
    often are left out: with one faulty replica causing every failure, it is named every time."""
    counts = Counter()
    for block in chain:
        if block.justify.view + 1 < block.view:
            counts.update(set(gap_suspects(election, config, block.parent)))
        elif block.proposer != (elected := elect(election, config, block.parent, block.view)):
            counts[elected] += 1  # the view-change leader extended parent: the elected one did not
    if not counts:
        return set()
    most = max(counts.values())
    return {replica for replica, count in counts.items() if count == most}
