"""The harness on the two-chain variant: exhaustive safety at the audit's quick bounds, the packed
model against the object model, Twins, a fuzz campaign, the z3 proofs, and the new mutants caught."""

import pytest

from adversaries import twins
from adversaries.fuzz import campaign
from adversaries.mutants import MUTANTS
from adversaries.scenario import Scenario
from hotstuff_spec.properties import SAFETY, WITNESSES
from model_check.checking import check_hotstuff
from model_check.engine import check
from model_check.hotstuff import Bounds, liveness_scenario
from model_check.packed import PackedHotStuffModel
from model_check.proofs import differential_check, prove_rules_safety, prove_two_chain_safety

TWO_CHAIN_MUTANTS = ("two-chain-no-tc", "two-chain-tc-no-high-qc-check", "two-chain-commit-any-views")


# The audit's quick bounds (model_check/audit.py PROFILES), plus its CI twin; (distinct states, transitions).
@pytest.mark.parametrize("scenario, max_view, por, pinned", [
    ({}, 1, False, (222, 350)),
    ({"byzantine": {3: "silent"}}, 2, False, (19806, 49901)),
    ({"byzantine": {0: "equivocating-leader"}, "workload": ("a", "b")}, 1, False, (666, 1194)),
    ({"twins": (3,)}, 1, False, (764, 1270)),
    pytest.param({"network": {"timeouts": "never"}}, 4, True, (59268, 140920), marks=pytest.mark.slow),
], ids=["honest", "silent", "equivocating-leader", "twin", "synchronous-por"])
def test_two_chain_is_safe_at_the_audit_bounds(scenario, max_view, por, pinned):
    report = check_hotstuff(Scenario.make(rules="two-chain", **scenario), Bounds(max_view=max_view), por=por,
                            properties=SAFETY + WITNESSES)
    assert report.verdict == "ok" and report.result.complete
    assert (report.result.distinct_states, report.result.transitions) == pinned


def test_with_a_silent_replica_two_chain_commits_where_hotstuff_cannot_yet():
    """Views <= 2: two consecutive QCs commit under two-chain; HotStuff needs a third."""
    for rules, commits in (("two-chain", True), ("hotstuff", False)):
        report = check_hotstuff(Scenario.make(rules=rules, byzantine={3: "silent"}), Bounds(max_view=2),
                                properties=SAFETY + WITNESSES)
        assert (report.result.witnesses.get("SomeBlockCommitted") is not None) is commits


@pytest.mark.slow
def test_packed_and_object_models_count_the_same_two_chain_states():
    scenario, bounds = Scenario.make(rules="two-chain", byzantine={3: "silent"}), Bounds(max_view=2)
    packed, plain = (check_hotstuff(scenario, bounds, packed=p) for p in (True, False))
    assert packed.result.distinct_states == plain.result.distinct_states == 19806
    assert packed.verdict == plain.verdict == "ok"


def test_the_packed_model_counts_two_chain_states_the_same_with_64_bit_fingerprints():
    """The packed model and fingerprints encode TCs and TC entries as any other value: no change needed."""
    model = PackedHotStuffModel(Scenario.make(rules="two-chain", byzantine={3: "silent"}), Bounds(max_view=2))
    for mode in ("exact", "64"):
        result = check(model, fingerprint=mode)
        assert result.ok and result.complete and (result.distinct_states, result.transitions) == (19806, 49901)


@pytest.mark.parametrize("horizon, states", [(8, 819), (10, 913)])
def test_liveness_with_a_crashed_leader_holds_under_two_chain(horizon, states):
    """The audit's liveness checks: every fair run commits within the window after GST."""
    scenario = liveness_scenario(Scenario.make(rules="two-chain", byzantine={0: "silent"}), horizon)
    report = check_hotstuff(scenario, Bounds(max_view=horizon + 1), liveness=True)
    assert report.verdict == "ok" and report.violation is None and report.result.distinct_states == states


def test_twins_sample_of_two_views_is_safe_and_live():
    space = twins.TwinsSpace(n=4, twins=1, partitions=2)
    results = [twins.execute(space, scenario, "two-chain", 10) for scenario in space.sample(2, 24, 0)]
    assert len(results) == 24 and [r for r in results if r.safety is not None] == []
    assert all(r.live for r in results) and sum(r.steps for r in results) == 1065


@pytest.mark.slow
def test_twins_enumeration_of_two_views_is_safe_and_live():
    space = twins.TwinsSpace(n=4, twins=1, partitions=2)
    results = [twins.execute(space, scenario, "two-chain") for scenario in space.enumerate_classes(2)]
    assert len(results) == 510
    assert [r.scenario for r in results if r.safety is not None or not r.live] == []


def test_fuzz_campaign_finds_nothing_and_is_seeded():
    report = campaign(["walk", "byzzfuzz", "twins"], "two-chain", 7, runs=60)
    assert (report.runs, report.steps, report.undecided, report.violation) == (60, 5712, 0, None)


@pytest.mark.parametrize("n, f", [(4, 1), (7, 2), (10, 3)])
def test_z3_proves_the_two_chain_lock_argument(n, f):
    result = prove_two_chain_safety(n, f, views=4)
    assert result.proven, result.detail


@pytest.mark.parametrize("mutation", [{"tc_rule": False}, {"high_qc_check": False}, {"consecutive": False}],
                         ids=["no-tc", "no-high-qc-check", "any-views"])
def test_the_two_chain_encoding_is_not_vacuous(mutation):
    assert not prove_two_chain_safety(4, 1, views=4, **mutation).proven


def test_the_audit_proves_the_encoding_of_the_audited_rules():
    assert prove_rules_safety(MUTANTS["two-chain-no-tc"].rules, 4, 1, 2).name.startswith("TwoChainAgreement")
    assert prove_rules_safety(MUTANTS["quorum-2f"].rules, 4, 1, 2).name.startswith("BoundedAgreement")


def test_the_two_chain_encoding_describes_the_rules_and_notices_each_mutant():
    from hotstuff_spec import TWO_CHAIN

    agreed = differential_check(samples=1500, rules=TWO_CHAIN)
    assert set(agreed.values()) == {1500} and "safe_to_vote" in agreed
    for name in TWO_CHAIN_MUTANTS:
        with pytest.raises(AssertionError):
            differential_check(samples=1500, rules=MUTANTS[name].rules)
