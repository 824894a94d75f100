"""The checks added for the mutation score: the decisions check (the audited rules decide the same
on equal copies with large views; a rule comparing by identity fails it), the hostile-input check
(malformed messages are rejected; a validation that lets junk through fails it), the timers
check (the timer a step leaves running is for the replica's view) and the fifo check (an ordered
channel delivers its oldest message first)."""

import operator
from dataclasses import replace

import pytest

from hotstuff_spec import HOTSTUFF, TWO_CHAIN, replica, system, validation
from hotstuff_spec.safety_rules import commit_on_consecutive_three_chain
from model_check.audit import decision_checks, fifo_checks, hostile_input_checks, timer_checks


def commit_rule_comparing(same_block, same_view):
    """The specified commit rule with its block and view equality replaced by the given comparisons."""

    def rule(qc):
        b2 = qc.block
        b1 = b2.justify.block if b2.justify is not None else None
        b0 = b1.justify.block if b1 is not None and b1.justify is not None else None
        if b1 is None or b0 is None:
            return None
        if same_block(b2.parent, b1) and b1.parent == b0 and same_view(b2.view, b1.view + 1) and b1.view + 1 == b0.view + 2:
            return b0
        return None

    return rule


def test_the_specified_rules_decide_the_same_on_copies_with_large_views():
    [outcome] = decision_checks(HOTSTUFF, seed=0)
    assert outcome.passed, outcome.message
    assert outcome.figures["compared"]["commit_rule"] > 0 and outcome.key == "decisions/same decisions on copies at large views"
    assert replace(HOTSTUFF).commit_rule is commit_on_consecutive_three_chain


def test_identity_comparisons_fail_the_check():
    # `is` for `==` on views: the same below 257 (CPython caches small ints); on blocks: the same
    # while a chain is one object graph
    for same_block, same_view in ((operator.eq, operator.is_), (operator.is_, operator.eq)):
        [outcome] = decision_checks(replace(HOTSTUFF, commit_rule=commit_rule_comparing(same_block, same_view)), seed=0)
        assert not outcome.passed and outcome.message.startswith("commit_rule decides differently on equal copies")
    [outcome] = decision_checks(replace(HOTSTUFF, commit_rule=commit_rule_comparing(operator.eq, operator.eq)), seed=0)
    assert outcome.passed


def safe_to_vote_comparing(consecutive, same_view):
    """Two-chain's voting rule with its consecutive-view and TC-view tests replaced by the given comparisons."""

    def rule(block, tc):
        if consecutive(block.justify.view + 1, block.view):
            return True
        return tc is not None and same_view(tc.view, block.view) and block.justify.view >= tc.highest_qc_view

    return rule


def test_every_protocol_decides_the_same_on_copies_and_two_chains_vote_rule_by_identity_fails():
    from hotstuff_spec.variants import VARIANTS

    for rules in VARIANTS.values():
        [outcome] = decision_checks(rules, seed=0)
        assert outcome.passed and outcome.figures["compared"]["safe_to_vote"] > 0, (rules.name, outcome.message)
    # views compared by identity: the same below 257, so only the shifted copies tell (the
    # two-chain mutants two_chain.py:48 and :50 `==` -> `is`)
    for consecutive, same_view in ((operator.is_, operator.eq), (operator.eq, operator.is_)):
        [outcome] = decision_checks(replace(TWO_CHAIN, safe_to_vote=safe_to_vote_comparing(consecutive, same_view)), seed=0)
        assert not outcome.passed and outcome.message.startswith("safe_to_vote decides differently on equal copies")
    [outcome] = decision_checks(replace(TWO_CHAIN, safe_to_vote=safe_to_vote_comparing(operator.eq, operator.eq)), seed=0)
    assert outcome.passed


def test_the_specified_replica_rejects_every_malformed_message():
    [outcome] = hostile_input_checks(HOTSTUFF)
    assert outcome.passed and outcome.figures == {"messages": 15, "forgeries": 3}, outcome.message  # two malformed TCs, one forged


def test_two_chain_rejects_every_malformed_message_too():
    [outcome] = hostile_input_checks(TWO_CHAIN)
    assert outcome.passed and outcome.figures == {"messages": 15, "forgeries": 3}, outcome.message


def test_a_validation_that_takes_strings_for_views_fails_the_hostile_input_check(monkeypatch):
    def is_int_or_anything_but_bool(value):
        return isinstance(value, int) or not isinstance(value, bool)

    for module in (validation, replica):
        monkeypatch.setattr(module, "is_int", is_int_or_anything_but_bool)
    [outcome] = hostile_input_checks(HOTSTUFF)
    assert not outcome.passed and outcome.message.startswith("block view a string: the replica crashed (TypeError")


def test_every_timer_left_running_is_for_the_replicas_view():
    [outcome] = timer_checks(HOTSTUFF, seed=0)
    assert outcome.passed and outcome.figures["timers"] > 100, outcome.message


def test_a_timeout_arming_the_view_it_leaves_fails_the_timers_check(monkeypatch):
    real_on_timeout = replica.on_timeout

    def on_timeout_arming_the_old_view(config, rules, state, view):  # SetTimer(view + 1) becomes SetTimer(view)
        after, effects = real_on_timeout(config, rules, state, view)
        return after, tuple(replica.SetTimer(view) if isinstance(e, replica.SetTimer) else e for e in effects)

    monkeypatch.setattr(replica, "on_timeout", on_timeout_arming_the_old_view)
    [outcome] = timer_checks(HOTSTUFF, seed=0)
    assert not outcome.passed and "left running by a replica in view" in outcome.message


def test_ordered_channels_deliver_their_oldest_message_first():
    [outcome] = fifo_checks(HOTSTUFF, seed=0)
    assert outcome.passed and outcome.figures["deliverable"] > 100, outcome.message


def test_a_network_delivering_the_newest_message_first_fails_the_fifo_check(monkeypatch):
    def newest_first(self, state):
        heads = {}
        for envelope in sorted(state.in_flight, key=lambda e: -e.seq):
            heads.setdefault((envelope.src, envelope.dst), envelope)
        return list(heads.values())

    monkeypatch.setattr(system.SystemModel, "_deliverable", newest_first)
    [outcome] = fifo_checks(HOTSTUFF, seed=0)
    assert not outcome.passed and "is deliverable before message" in outcome.message


def test_a_forgery_check_that_stops_at_the_genesis_qc_fails_the_hostile_input_check(monkeypatch):
    real_check_unforged = system.check_unforged

    def stops_at_genesis(message, sender, signatures, faulty):
        if isinstance(message, system.NewView) and system.is_genesis_qc(message.qc):
            return None  # the genesis QC is checked last and ends the walk: what is behind it goes unchecked
        return real_check_unforged(message, sender, signatures, faulty)

    monkeypatch.setattr(system, "check_unforged", stops_at_genesis)
    [outcome] = hostile_input_checks(HOTSTUFF)
    assert not outcome.passed and outcome.message == "a forged QC behind the genesis QC: not caught as a forgery"


def test_leader_reputation_elects_as_specified_and_the_check_is_absent_under_the_schedule():
    from hotstuff_spec.variants import VARIANTS
    from model_check.audit import election_checks

    assert list(election_checks(HOTSTUFF, seed=0)) == [] and list(election_checks(TWO_CHAIN, seed=0)) == []
    for name in ("reputation", "two-chain-reputation"):
        [outcome] = election_checks(VARIANTS[name], seed=0)
        assert outcome.passed and outcome.figures["elections"] > 1000 and outcome.figures["lookups"] > 0, outcome.message


def _election_check_with(patch, owner, name, value):
    from hotstuff_spec import leader_election
    from hotstuff_spec.variants import REPUTATION
    from model_check.audit import election_checks

    patch.setattr(owner, name, value)
    leader_election.elect.cache_clear()
    try:
        [outcome] = election_checks(REPUTATION, seed=0)
    finally:
        leader_election.elect.cache_clear()
    return outcome


@pytest.mark.parametrize("broken", ["schedule", "no suspicion", "one suspect"])
def test_an_election_that_elects_otherwise_fails_the_election_check(monkeypatch, broken):
    """Three mutants of leader_election.py: the votes sent to the schedule's leader (reputation
    silently becomes round-robin), no replica suspected of a skipped view, and only the first of a
    gap's two suspects named (the leader hiding the QC goes free)."""
    from hotstuff_spec import leader_election

    real_gap_suspects = leader_election.gap_suspects
    owner, name, value = {
        "schedule": (leader_election.LeaderReputation, "collector", lambda self, config, block: config.leader(block.view + 1)),
        "no suspicion": (leader_election, "suspected", lambda election, config, chain: set()),
        "one suspect": (leader_election, "gap_suspects",
                        lambda election, config, parent: real_gap_suspects(election, config, parent)[:1] * 2),
    }[broken]
    outcome = _election_check_with(monkeypatch, owner, name, value)
    assert not outcome.passed and "the election says" in outcome.message, outcome.message


def test_an_elected_leader_proposing_on_an_older_qc_fails_the_election_check(monkeypatch):
    """replica.leads without `qc.view + 1 == view`: the replica a chain elects could fork off it."""
    from hotstuff_spec import replica

    def leads_on_any_qc(config, rules, who, view, qc):
        return rules.leader_election.leader(config, view) == who or replica.vote_collector(config, rules, qc.block) == who

    outcome = _election_check_with(monkeypatch, replica, "leads", leads_on_any_qc)
    assert not outcome.passed and "may propose" in outcome.message, outcome.message


def test_leader_reputation_parameters_out_of_range_fail_the_election_check(monkeypatch):
    from hotstuff_spec import leader_election
    from hotstuff_spec.variants import REPUTATION
    from model_check.audit import election_checks

    monkeypatch.setattr(leader_election, "_is_int", lambda value: isinstance(value, int))  # bools pass
    [outcome] = election_checks(REPUTATION, seed=0)
    assert not outcome.passed and outcome.message == "leader reputation accepts window=True", outcome.message


def test_an_election_declaring_static_leaders_fails_the_election_check(monkeypatch):
    """leader_election.py:68 `static = False` -> `True`: the dead-delivery reduction (adversaries.gst)
    would then judge votes by the round-robin leader under an election from history."""
    from hotstuff_spec import leader_election
    from hotstuff_spec.variants import REPUTATION
    from model_check.audit import election_checks

    monkeypatch.setattr(leader_election.LeaderReputation, "static", True)
    [outcome] = election_checks(REPUTATION, seed=0)
    assert not outcome.passed and "declares its leaders static" in outcome.message, outcome.message
