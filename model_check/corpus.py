"""Per mutant, the bounded check that catches it: scenario and bounds as data, found by search.

`caught_by` is the property the bounded BFS reports first (not always the one the mutant is
named for: a smaller property can fail earlier on the way, e.g. a quorum of 2f shows up as a
QC with too few voters long before two conflicting commits). Entries with `caught_by=None`
are mutants that bounded BFS does not catch within the CI budget; `note` says why. An entry with
`por` is checked (by its test, `hotswarm check --mutant` and the audit) with the partial-order
reduction of model_check/por.py, without which it does not fit in memory; its pinned length is the
shortest counterexample in the reduced graph.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from adversaries.gst import COMMITS_IN_WINDOW
from adversaries.scenario import Scenario
from hotstuff_spec.properties import EVERY_HONEST_COMMITS

from .checking import check_hotstuff
from .hotstuff import Bounds, liveness_scenario


@dataclass(frozen=True)
class CorpusEntry:
    scenario: Scenario
    bounds: Bounds
    liveness: bool
    caught_by: str | None
    trace_length: int | None  # pinned: the shortest counterexample's length (BFS)
    in_ci: bool = True
    note: str = ""
    spec_exhausted: bool = True  # the unmutated spec was exhaustively checked on the same bounds
    por: bool = False  # checked with the partial-order reduction (model_check/por.py; safety only)
    # Judged by EveryHonestCommits within the absolute horizon instead of CommitsInWindow: the
    # premise window needs a horizon whose state space does not fit in memory (`note` says so).
    within_horizon: bool = False
    base: str = "hotstuff"  # the protocol the mutant changes: what `spec_exhausted` was checked with

    @property
    def eventual(self):
        return EVERY_HONEST_COMMITS if self.within_horizon else COMMITS_IN_WINDOW

    def check(self, rules: str | None = None, **options):
        """check_hotstuff on this entry's scenario (or the same scenario under other `rules`) and bounds."""
        scenario = self.scenario if rules is None else replace(self.scenario, rules=rules)
        return check_hotstuff(scenario, self.bounds, liveness=self.liveness, por=self.por, eventual=self.eventual, **options)

    @property
    def summary(self) -> str:
        parts = [f"n={self.scenario.n}"]
        strategies = [f"{s.identity}:{s.strategy}" for s in self.scenario.nodes if s.strategy != "honest"]
        identities = [s.identity for s in self.scenario.nodes]
        twins = sorted({i for i in identities if identities.count(i) > 1})
        if strategies:
            parts.append("byzantine " + ",".join(strategies))
        if twins:
            parts.append("twins " + ",".join(map(str, twins)))
        if self.scenario.leaders:
            parts.append("leaders " + ",".join(map(str, self.scenario.leaders)))
        if self.scenario.network:
            parts.append(",".join(f"{k}={v}" for k, v in sorted(self.scenario.network.items())))
        adversary = self.scenario.adversary or {}
        if adversary and adversary.get("name") != "gst":
            parts.append(f"network adversary {adversary['name']} ({', '.join(sorted(adversary.get('params', {})))})")
        if self.liveness:
            params = (self.scenario.adversary or {}).get("params", {})
            parts.append(f"liveness after GST={params.get('gst', 0)}, horizon v{params.get('horizon')}"
                         + (" (EveryHonestCommits within it)" if self.within_horizon else ""))
        parts.append(f"views<={self.bounds.max_view}")
        if self.bounds.max_in_flight is not None:
            parts.append(f"in flight<={self.bounds.max_in_flight}")
        if self.liveness and (self.scenario.adversary or {}).get("params", {}).get("dead_first"):
            parts.append("dead deliveries first")
        if self.por:
            parts.append("partial-order reduction")
        return ", ".join(parts)


def _safety(rules: str, max_view: int, caught_by: str | None, length: int | None, in_ci: bool = True, note: str = "",
            spec_exhausted: bool = True, por: bool = False, base: str = "hotstuff", **scenario) -> CorpusEntry:
    return CorpusEntry(Scenario.make(rules=rules, **scenario), Bounds(max_view=max_view), False, caught_by, length, in_ci, note,
                       spec_exhausted, por, base=base)


def _liveness(rules: str, horizon: int, caught_by: str | None, length: int | None, in_ci: bool = True, note: str = "",
              max_in_flight: int | None = None, dead_first: bool = False, within_horizon: bool = False,
              spec_exhausted: bool = True, **scenario) -> CorpusEntry:
    base = Scenario.make(rules=rules, **scenario)
    return CorpusEntry(liveness_scenario(base, horizon, dead_first=dead_first),
                       Bounds(max_view=horizon + 1, max_in_flight=max_in_flight), True, caught_by, length, in_ci, note,
                       spec_exhausted=spec_exhausted, within_horizon=within_horizon)


CORPUS: dict[str, CorpusEntry] = {
    "quorum-2f": _safety("quorum-2f", 1, "QuorumIntegrity", 4),
    "twin-votes-per-node": _safety("twin-votes-per-node", 1, "QuorumIntegrity", 6, twins=(3,)),
    "vote-twice": _safety(
        "vote-twice", 2, "VoteOncePerView", 11, in_ci=False, spec_exhausted=False, byzantine={1: "equivocating-leader"},
        twins=(1,), network={"timeouts": "never"},
        note="replica 1 equivocates in view 2 while its honest twin proposes the honest block: honest replicas see two "
             "proposals of one view and vote for both (27,750 states); the unmutated spec on the same bounds was NOT "
             "exhausted (still running after 15 min)"),
    "commit-two-chain": _safety(
        "commit-two-chain", 4, "CommitMonotone", 24, in_ci=False, byzantine={2: "equivocating-leader"},
        network={"timeouts": "never"},
        note="the equivocating leader of view 3 shows b3 (on QC(b2)) to replica 0 only, which commits b1; a fork b3' on "
             "genesis is certified and extended in view 4, and replica 0 commits b3' over b1 (132,897 states; the spec "
             "on the same bounds: 360,207 states, ~60 s)"),
    "no-lock-check": _safety(
        "no-lock-check", 6, "Agreement", 37, in_ci=False, por=True, byzantine={3: "equivocating-leader"},
        network={"timeouts": "never"},
        note="b1, b2, b3 in views 1-3; the equivocating leader of view 4 shows b4 (on QC(b3)) to replica 0 only, "
             "which commits b1, and a fork b4' on genesis to the others; without the lock check every replica "
             "votes for b4', b5, b6, and the leader of view 7 commits b4' (1,538,394 states with the partial-order "
             "reduction, ~23 CPU-s; without it more than 4.5M states; the spec on the same bounds: 159,566 states "
             "with it, 497,918 without)"),
    # relab #249 on a Twins schedule: one twin (replica 0 as nodes 0 and 4), the leaders and per-view
    # partitions of the Twins fork sampler's 7-view scenario, and, before GST, only the 21 timers
    # that scenario's Twins run let fire; every interleaving of deliveries and those timeouts.
    "commit-no-consecutive-check": _safety(
        "commit-no-consecutive-check", 7, "Agreement", 79, in_ci=False, por=True, twins=(0,),
        leaders=(1, 0, 0, 0, 0, 2, 0, 1, 2, 3, 1, 2, 3, 1, 2, 3, 1), network={"timeouts": "always"},
        adversary={"name": "faulty", "params": {
            "partitions": [[0, 0, 0, 1, 1], [0, 1, 1, 1, 1], [0, 0, 0, 1, 1], [0, 0, 1, 1, 1], [0, 0, 0, 1, 1],
                           [0, 0, 1, 0, 0], [0, 1, 0, 1, 1]],
            "timers": [[0, 2], [0, 4], [0, 5], [0, 6], [1, 1], [1, 2], [1, 4], [1, 5], [1, 6], [2, 1], [2, 2], [2, 3],
                       [2, 4], [2, 6], [3, 1], [3, 3], [3, 5], [3, 6], [4, 3], [4, 5], [4, 6]]}},
        note="two forks grow in alternate views, A(v1) <- B(v3) <- C(v5) on node 0's side and Z(v2) <- Y(v4) on its "
             "twin's, each leader unaware of the other side's newer QC; in view 6 replica 2 forms QC(C) and, with no "
             "consecutive-view check, commits A; QC(Y) is newer than every other honest lock, so view 7 commits Z "
             "(3,754,192 states with the partial-order reduction, ~330 CPU-s, 8 GB; the spec on the same bounds: "
             "3,793,038 states, ~340 CPU-s, 8.1 GB; 518 MB and 358 CPU-s with --fingerprint 64). `hotswarm fuzz` finds it in about 1.4 s and `hotswarm twins "
             "--sampler forks` after 157 scenarios"),
    # Liveness under a Byzantine leader: it leads one early view only (explicit leaders), then honest
    # leaders follow, synchronously from the start (GST at step 0). The horizon is what the spec
    # needs: it commits at every honest replica by then in every run (checked exhaustively below).
    "no-liveness-clause": _liveness(
        "no-liveness-clause", 5, "EveryHonestCommits", 39, in_ci=False, max_in_flight=7, dead_first=True,
        within_horizon=True, byzantine={2: ("equivocating-leader", {"split": [3]})}, leaders=(0, 1, 2) + (3, 0, 1) * 4,
        note="judged by EveryHonestCommits within horizon v5: the premise window after the Byzantine view 3 (views "
             "4-6, due in view 6) needs horizon 6, past memory for the spec (horizon 5: 4.2 GB); CommitsInWindow "
             "calls horizon 5 inconclusive. divergent locks: the equivocating leader of view 3 shows b3 (on QC(b2)) to replica 3 (it and the "
             "leader's own core lock b1) and a fork b3' on genesis to 0 and 1, certified with the leader's vote. "
             "Shortest run: 3 locks b1 just after voting for b4 (on QC(b3')), so b5 gets only two votes and view 5 "
             "is lost; had 3 locked b1 before forming QC(b3'), no proposal of the b3' branch would ever get a "
             "quorum (argued, not checked: horizon v7 is past 1.2M states). The spec votes past the older lock and commits b3' on QC(b5) (197,459 states, ~16 CPU-s; "
             "the spec on the same bounds: 1,029,594 states, ~100 CPU-s, 4.2 GB)"),
    "lock-one-chain": _liveness(
        "lock-one-chain", 5, "CommitsInWindow", 48, in_ci=False, max_in_flight=7, dead_first=True,
        byzantine={1: ("equivocating-leader", {"split": [3], "withhold": True, "stale_new_view": True})},
        leaders=(0, 1) + (2, 0) * 6,
        note="hidden lock: the leader of view 2 forms QC(b1) and shows b2 only to replica 3, which locks b1 (one-chain); "
             "its stale NEW-VIEW lets the leader of view 3 miss QC(b1) and propose on genesis, which 3 (and the "
             "Byzantine core) refuse, so view 3 is lost and the first commit needs QC(b6): past the horizon. The spec "
             "locks only genesis there and commits b3 on QC(b5). A latency violation (one view more than the spec "
             "needs), not a permanent stall: honest leaders learn the hidden QC from late NEW-VIEWs (142,884 states, "
             "~13 CPU-s; the spec on the same bounds: 244,446 states, ~25 CPU-s)"),
    # Mutants of two-chain (adversaries/mutants.py); `base` is the protocol they change.
    "two-chain-no-tc": _safety(
        "two-chain-no-tc", 4, "CommitMonotone", 24, in_ci=False, base="two-chain", byzantine={2: "equivocating-leader"},
        network={"timeouts": "never"},
        note="two-chain drops the lock comparison because the TC rule guards a view change; without the TC rule nothing "
             "guards it: the equivocating leader of view 3 shows b3 (on QC(b2)) to replica 0 only, which commits b1, and "
             "a fork b3' on genesis to the others, who vote for it; b4 on QC(b3') and QC(b4) make replica 0 commit b3' "
             "over b1 (157,234 states, ~40 CPU-s; two-chain on the same bounds: 29,206 states, ~6 s)"),
    "no-timeout-view-change": _liveness("no-timeout-view-change", 8, "CommitsInWindow", 3, byzantine={0: "silent"}),
    "never-update-qc-high": _liveness("never-update-qc-high", 8, "CommitsInWindow", 63, byzantine={3: "silent"}),
}

# The Byzantine leader of the liveness limit (docs/leader-reputation.md): it shows its proposals to
# nobody, reports the QC below its highest in NEW-VIEWs, and still votes.
HIDING_LEADER = ("equivocating-leader", {"split": [], "withhold": True, "stale_new_view": True})
# Round-robin leaders, replica 0 hiding: the premise windows are views 2-4 (due in view 6) and 6-8.
_HIDING_LEADER_STALL = {"max_in_flight": 5, "dead_first": True, "byzantine": {0: HIDING_LEADER}}
_HIDING_LEADER_NOTE = ("the hiding leader of view 5 forms QC(b4) and shows it to nobody; the leader of view 6 proposes "
                       "on QC(b3) once n-f NEW-VIEWs are in, the Byzantine's stale one among them, before the NEW-VIEW "
                       "re-sending the third vote for b4 arrives, so the chain never has three consecutive QCs")

CORPUS["reputation-keeps-failed-proposers"] = _liveness(
    "reputation-keeps-failed-proposers", 6, "CommitsInWindow", 52, in_ci=False, spec_exhausted=False,
    note=_HIDING_LEADER_NOTE + "; DiemBFT v4's election as written keeps the voting Byzantine active and elects it "
    "(313,429 states, 28 CPU-s). The reference here is `reputation`, which has no violating lasso on "
    "these bounds; `hotstuff` stalls on this scenario too", **_HIDING_LEADER_STALL)

# Limits of a correct protocol, not bugs of a mutant: scenarios where `rules` is violated and a
# variant holds (tests/model_check/test_stall.py replays them under every registered name).
STALLS: dict[str, CorpusEntry] = {
    "hiding-leader": _liveness("hotstuff", 6, "CommitsInWindow", 52, in_ci=False, note=_HIDING_LEADER_NOTE, **_HIDING_LEADER_STALL),
}

# Mutants bounded BFS does not catch, and why (`hotswarm check --mutant` names what catches one listed here instead).
NOT_CAUGHT: dict[str, str] = {
    "two-chain-tc-no-high-qc-check": "caught by the z3 two-chain proof and its differential check (the audit's proofs "
                                     "group, `model_check.proofs.prove_two_chain_safety`, a conflict within 4 views); the "
                                     "smallest schedule needs an equivocating leader proposing on a TC after a lost view, "
                                     "6 views with timeouts, past the bounded search's budget",
    "two-chain-commit-any-views": "caught by the z3 two-chain proof and its differential check (the audit's proofs group: "
                                  "conflicting commits over gaps within 4 views); the schedule needs forks grown in "
                                  "alternate views, as relab #249 does for three-chain (a twin and per-view partitions), "
                                  "past the bounded search's budget",
}
