"""Leader election as a value of the Rules: the config's schedule, or leader reputation over certified history.

A replica asks its `Rules.leader_election` who leads a view, passing the per-replica map of
elected leaders it keeps (`ReplicaState.reputation_leaders`, DiemBFT v4's `reputation_leaders`),
and hands it every QC it observes so the election can extend that map (`updated`). The default,
CONFIG_SCHEDULE, ignores the map and answers `Config.leader(view)`: round-robin, or a scenario's
explicit leaders, exactly as before elections were values.

LeaderReputation is the LeaderElection module of DiemBFT v4 (Diem Team, "DiemBFT v4: State
Machine Replication in the Diem Blockchain", 2021, Section "LeaderElection":
elect_reputation_leader, update_leaders, get_leader), adapted to Chained HotStuff's three-chain
and with the failed-proposer rule of Aptos' ProposerAndVoter reputation (see
docs/leader-reputation.md for why the latter is needed).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from .encoding import digest
from .errors import ConfigError
from .types import QC, Block, ReplicaId, View

Leaders = tuple[tuple[View, ReplicaId], ...]  # (view, elected leader), views increasing


@dataclass(frozen=True, slots=True)
class ConfigSchedule:
    """get_leader = Config.leader: the static schedule; the map of elected leaders stays empty."""

    static = True  # leaders never depend on a replica's history (reductions may rely on it)

    def leader(self, config, leaders: Leaders, view: View) -> ReplicaId:
        return config.leader(view)

    def updated(self, config, leaders: Leaders, qc: QC, current_view: View) -> Leaders:
        return leaders


CONFIG_SCHEDULE = ConfigSchedule()


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True, slots=True)
class LeaderReputation:
    """DiemBFT v4 leader reputation: the leader of view r+2 is elected from the QC of view r when
    that QC's block directly extends a block of view r-1; other views fall back to the config's
    schedule.

    window: the elected leader is drawn from the signers of the last `window` QCs along the
    certified chain (the "active validators"), less
    exclude: the authors of the last `exclude` certified blocks (so a leader does not keep the
    role), and, with
    exclude_failed: the leaders of views in that window that left no certified block on the chain
    (Aptos' ProposerAndVoter: a proposer whose proposals failed is weighted out; a Byzantine leader
    that hides its proposals but still votes stays "active" under DiemBFT's rule as written).
    keep: how many elected leaders a replica remembers (the newest views), so states stay bounded.
    """

    window: int = 10
    exclude: int = 2
    exclude_failed: bool = True
    keep: int = 4
    static = False

    def __post_init__(self) -> None:
        if not _is_int(self.window) or self.window < 1:
            raise ConfigError(f"leader reputation window must be a positive integer, got {self.window!r}")
        if not _is_int(self.exclude) or self.exclude < 0:
            raise ConfigError(f"leader reputation exclude must be a non-negative integer, got {self.exclude!r}")
        if not _is_int(self.keep) or self.keep < 1:
            raise ConfigError(f"leader reputation keep must be a positive integer, got {self.keep!r}")

    def leader(self, config, leaders: Leaders, view: View) -> ReplicaId:
        """DiemBFT v4 LeaderElection.get_leader(round): the elected leader if any, else the schedule."""
        for elected_view, elected in leaders:
            if elected_view == view:
                return elected
        return config.leader(view)

    def updated(self, config, leaders: Leaders, qc: QC, current_view: View) -> Leaders:
        """DiemBFT v4 LeaderElection.update_leaders(qc): when qc's block directly extends a block of
        the previous view (extended_round + 1 = qc_round) and the replica is in the view after the
        QC (qc_round + 1 = current_round), elect the leader of current_round + 1."""
        block = qc.block
        parent = block.parent
        if parent is None or parent.view + 1 != qc.view or qc.view + 1 != current_view:
            return leaders
        view = current_view + 1
        if any(elected_view == view for elected_view, _ in leaders):
            return leaders  # one QC per view (safety), so the same election
        elected = elect_reputation_leader(self, config, qc)
        return (tuple(entry for entry in leaders if entry[0] < view) + ((view, elected),))[-self.keep:]


def _certified_chain(qc: QC, length: int) -> list[tuple[Block, QC]]:
    """(block, the QC certifying it) along the justify chain from `qc`, newest first, at most
    `length` pairs, stopping before genesis."""
    chain = []
    while len(chain) < length and qc.block.justify is not None:
        chain.append((qc.block, qc))
        qc = qc.block.justify
    return chain


@lru_cache(maxsize=1 << 14)
def elect_reputation_leader(election: LeaderReputation, config, qc: QC) -> ReplicaId:
    """DiemBFT v4 LeaderElection.elect_reputation_leader(qc), over certified blocks: the active
    validators are the signers of the last `window` QCs along qc's chain, less the authors of its
    last `exclude` blocks and (with `exclude_failed`) the leaders of views the chain skips within
    the window; the pick is deterministic, seeded by qc's view. Only verified values are read:
    the QC and the justify QCs of its ancestry, which every replica validated before observing qc.
    When the exclusions leave nobody, the last authors are let back in first (excluding them is for
    fairness, excluding failed proposers for liveness); nobody still: the config's leader of the view."""
    view = qc.view + 2
    chain = _certified_chain(qc, max(election.window, election.exclude))
    signers = {voter for _, certificate in chain[: election.window] for voter in certificate.voters}
    if election.exclude_failed:
        signers -= failed_proposers(election, config, chain[: election.window])
    active = signers - {block.proposer for block, _ in chain[: election.exclude]} or signers
    if not active:
        return config.leader(view)
    ordered = sorted(active)
    return ordered[int(digest(("leader-reputation", qc.view), 8), 16) % len(ordered)]  # pick_one(seed = round)


def failed_proposers(election: LeaderReputation, config, chain: list[tuple[Block, QC]]) -> set[ReplicaId]:
    """The leaders of views the chain skips: between a block and its parent on the chain, every view
    left no certified block there, so its leader's proposal failed. A skipped view's leader is the
    one this election gives it from the same chain: elected from the QC two views before, when the
    chain holds that QC on a block directly extending the view before it; else the config's."""
    certified = {certificate.view: certificate for _, certificate in chain}
    failed = set()
    for block, _ in chain:
        parent_view = block.justify.view
        for skipped in range(parent_view + 1, block.view):
            earlier = certified.get(skipped - 2)
            if earlier is not None and earlier.block.parent is not None and earlier.block.parent.view + 1 == earlier.view:
                failed.add(elect_reputation_leader(election, config, earlier))
            else:
                failed.add(config.leader(skipped))
    return failed
