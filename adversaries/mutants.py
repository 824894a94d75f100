"""The protocols by name and the mutant corpus: known bugs (docs/known-bugs.md), each a `Rules` value, never a spec copy.

Every mutant names the property it is expected to break, so harnesses (model checker, fuzzer,
Twins, audit) can assert that they still catch it. Rule functions are module-level so that mutants
pickle (process pools, Dask) and print by name in reports.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from hotstuff_spec import HOTSTUFF, QC, TC, TWO_CHAIN, Block, Rules
from hotstuff_spec.leader_election import LeaderReputation
from hotstuff_spec.safety_rules import no_certificate_needed
from hotstuff_spec.types import extends
from hotstuff_spec.variants import REPUTATION, VARIANTS
from infrastructure.errors import InputError

from .rules_ref import REFERENCE_FORM, import_rules, is_reference

# The protocols every `--rules` accepts by name are hotstuff_spec.variants.VARIANTS (hotstuff is the
# default); a variant joins by one line there.


def vote_without_lock_check(block: Block, qc: QC, locked: Block) -> bool:
    """safe_node always true: a replica votes for a fork of its lock."""
    return True


def vote_only_on_extension(block: Block, qc: QC, locked: Block) -> bool:
    """safe_node without the liveness clause: a replica stays stuck behind a stale lock."""
    return extends(block, locked)


def lock_one_chain(locked: Block, qc: QC) -> Block:
    """Lock b'' (the QC's own block) instead of b': the two-phase "hidden lock"."""
    return qc.block if qc.block.view > locked.view else locked


def commit_three_chain_any_views(qc: QC) -> Block | None:
    """Three-chain of direct parents without the consecutive-view check (relab/hotstuff #249)."""
    b2 = qc.block
    b1 = b2.justify.block if b2.justify is not None else None
    b0 = b1.justify.block if b1 is not None and b1.justify is not None else None
    if b1 is None or b0 is None:
        return None
    return b0 if b2.parent == b1 and b1.parent == b0 else None


def commit_two_chain(qc: QC) -> Block | None:
    """Commit b' as soon as b'' -> b' is a direct chain: one phase short."""
    b2 = qc.block
    b1 = b2.justify.block if b2.justify is not None else None
    if b1 is None or b1.justify is None:
        return None
    return b1 if b2.parent == b1 else None


def keep_genesis_qc(current: QC, candidate: QC) -> QC:
    """Never update qc_high: leaders keep extending genesis."""
    return current


def vote_again_in_view(view: int, last_voted_view: int) -> bool:
    """>= instead of >: a replica may vote twice in one view."""
    return view >= last_voted_view


def quorum_two_f(n: int, f: int) -> int:
    """2f votes instead of n-f = 2f+1: two quorums need not intersect in an honest replica."""
    return max(2 * f, 1)


def count_by_node(voter: int, via_node: int | None) -> object:
    """Count a vote per sending node rather than per signing key: a twin's key counts twice."""
    return (voter, via_node)


def tc_vote_without_high_qc_check(block: Block, tc: TC | None) -> bool:
    """Two-chain voting that accepts any TC for the view, whatever QC the block extends: DiemBFT v4
    safe_to_extend without qc_round >= max(tc.tmo_high_qc_rounds)."""
    return block.justify.view + 1 == block.view or (tc is not None and tc.view == block.view)


@dataclass(frozen=True)
class Mutant:
    name: str
    rules: Rules
    breaks: str  # the property expected to fail
    kind: str  # "safety" or "liveness"
    scenario: str  # the smallest known scenario (docs/known-bugs.md)
    needs_twins: bool = False


def _mutant(name: str, breaks: str, kind: str, scenario: str, needs_twins: bool = False, base: Rules = HOTSTUFF,
            **rules) -> Mutant:
    return Mutant(name, replace(base, name=name, **rules), breaks, kind, scenario, needs_twins)


# DiemBFT v4's reputation as written: a leader whose proposals fail but who still votes stays active.
KEEPS_FAILED_PROPOSERS = LeaderReputation(exclude_failed=False, prefer_authors=False)


MUTANTS: dict[str, Mutant] = {
    m.name: m
    for m in (
        _mutant("no-lock-check", "Agreement", "safety", "n=4, one equivocating leader", safe_node=vote_without_lock_check),
        _mutant("no-liveness-clause", "EveryHonestCommits", "liveness", "n=4, divergent locks", safe_node=vote_only_on_extension),
        _mutant("lock-one-chain", "EveryHonestCommits", "liveness",
                "n=4, a Byzantine leader shows its proposal to one replica only", lock_update=lock_one_chain),
        _mutant("commit-no-consecutive-check", "Agreement", "safety", "n=4 + a twin, 7 views, partitions (relab #249)",
                needs_twins=True, commit_rule=commit_three_chain_any_views),
        _mutant("commit-two-chain", "Agreement", "safety", "n=4, f=1", commit_rule=commit_two_chain),
        _mutant("never-update-qc-high", "EveryHonestCommits", "liveness", "n=4", update_qc_high=keep_genesis_qc),
        _mutant("vote-twice", "UniqueQCPerView", "safety", "Twins lost state / amnesia", is_fresh_vote=vote_again_in_view),
        _mutant("quorum-2f", "Agreement", "safety", "n=4, f=1", quorum_size=quorum_two_f),
        _mutant("twin-votes-per-node", "QuorumIntegrity", "safety", "n=4 + a twin", needs_twins=True, vote_key=count_by_node),
        _mutant("no-timeout-view-change", "EveryHonestCommits", "liveness", "n=4, one silent replica", advance_on_timeout=False),
        _mutant("reputation-keeps-failed-proposers", "EveryHonestCommits", "liveness",
                "n=4, a Byzantine leader that hides its proposals, reports stale NEW-VIEWs and votes", base=REPUTATION,
                leader_election=KEEPS_FAILED_PROPOSERS),
        # mutants of two-chain (the rules of two_chain.TWO_CHAIN, one decision changed)
        _mutant("two-chain-no-tc", "Agreement", "safety", "n=4, one equivocating leader", base=TWO_CHAIN,
                safe_to_vote=no_certificate_needed),
        _mutant("two-chain-tc-no-high-qc-check", "Agreement", "safety",
                "n=4, an equivocating leader proposing on a TC after a lost view", base=TWO_CHAIN,
                safe_to_vote=tc_vote_without_high_qc_check),
        # commit_two_chain is HotStuff's one-phase-short commit, and two-chain's without the consecutive-view check
        _mutant("two-chain-commit-any-views", "Agreement", "safety", "n=4, forks grown in alternate views", base=TWO_CHAIN,
                commit_rule=commit_two_chain),
    )
}


class UnknownRules(InputError, KeyError):
    """A rules name that is neither the protocol nor a mutant. An input error, and still the
    KeyError of a failed lookup; its message reads as given (not quoted as a key)."""

    __str__ = BaseException.__str__


def resolve_rules(name: str) -> Rules:
    """A registered protocol variant by its name (hotstuff_spec.variants.VARIANTS: "hotstuff",
    "two-chain", "reputation", "two-chain-reputation"), a mutant's rules by its name, or the value a "package.module:ATTRIBUTE"
    reference names (imported in this process: see `rules_ref`). UnknownRules (a KeyError) names the
    known names; RulesReferenceError says what is wrong with a reference."""
    if name in VARIANTS:
        return VARIANTS[name]
    if is_reference(name):
        return import_rules(name)
    if name not in MUTANTS:
        raise UnknownRules(f"unknown rules {name!r}; known: {', '.join(VARIANTS)}, {', '.join(MUTANTS)}, or {REFERENCE_FORM}")
    return MUTANTS[name].rules


rules_named = resolve_rules  # the name existing callers use
