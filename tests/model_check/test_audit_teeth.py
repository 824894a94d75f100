"""The checks added for the mutation score: the decisions check (the audited rules decide the same
on equal copies with large views; a rule comparing by identity fails it), the hostile-input check
(malformed messages are rejected; a validation that lets junk through fails it), the timers
check (the timer a step leaves running is for the replica's view) and the fifo check (an ordered
channel delivers its oldest message first)."""

import operator
from dataclasses import replace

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


def test_leader_reputation_elects_as_diembft_and_the_check_is_absent_under_the_schedule():
    from hotstuff_spec.variants import VARIANTS
    from model_check.audit import election_checks

    assert list(election_checks(HOTSTUFF, seed=0)) == [] and list(election_checks(TWO_CHAIN, seed=0)) == []
    for name in ("reputation", "two-chain-reputation"):
        [outcome] = election_checks(VARIANTS[name], seed=0)
        assert outcome.passed and outcome.figures["elections"] > 1000 and outcome.figures["lookups"] > 0, outcome.message


def updated_comparing(already, kept):
    """LeaderReputation.updated with its already-elected test and its kept-entries test replaced."""
    from hotstuff_spec import leader_election

    def updated(self, config, leaders, qc, current_view):
        block = qc.block
        if block.parent is None or block.parent.view + 1 != qc.view or qc.view + 1 != current_view:
            return leaders
        view = current_view + 1
        if any(already(elected_view, view) for elected_view, _ in leaders):
            return leaders
        elected = leader_election.elect_reputation_leader(self, config, qc)
        return (tuple(entry for entry in leaders if kept(entry[0], view)) + ((view, elected),))[-self.keep:]

    return updated


def test_an_election_by_identity_or_keeping_later_views_fails_the_election_check(monkeypatch):
    """leader_election.py:94 `elected_view == view` -> `is` (past 256 a second QC of the view, which
    a Byzantine collector may form, elects again) and :97 `entry[0] < view` -> `is not` (an
    election for a lower view, by a lagging replica, leaves the views unordered)."""
    from hotstuff_spec import leader_election
    from hotstuff_spec.variants import REPUTATION
    from model_check.audit import election_checks

    for broken, says in ((updated_comparing(operator.is_, operator.lt), "a second QC of view"),
                         (updated_comparing(operator.eq, operator.is_not), "not views increasing")):
        with monkeypatch.context() as patch:
            patch.setattr(leader_election.LeaderReputation, "updated", broken)
            [outcome] = election_checks(REPUTATION, seed=0)
        assert not outcome.passed and says in outcome.message, outcome.message
    with monkeypatch.context() as patch:  # the comparisons as specified: the check passes
        patch.setattr(leader_election.LeaderReputation, "updated", updated_comparing(operator.eq, operator.lt))
        [outcome] = election_checks(REPUTATION, seed=0)
    assert outcome.passed, outcome.message


def test_an_election_that_drops_its_older_elections_or_never_elects_fails_the_election_check(monkeypatch):
    """Two mutants of leader_election.py the quick audit let through before this check: the kept
    elections filtered with `>` for `<` (only the newest survives), and the trigger
    `parent.view + 0 != qc.view` (never true: reputation silently becomes round-robin)."""
    from hotstuff_spec import leader_election
    from hotstuff_spec.variants import REPUTATION
    from model_check.audit import election_checks

    def never_elects(self, config, leaders, qc, current_view):
        return leaders

    for broken, says in ((updated_comparing(operator.eq, operator.gt), "the elections are"), (never_elects, "the elections are ()")):
        with monkeypatch.context() as patch:
            patch.setattr(leader_election.LeaderReputation, "updated", broken)
            [outcome] = election_checks(REPUTATION, seed=0)
        assert not outcome.passed and says in outcome.message, outcome.message


def test_an_election_counting_the_parents_view_as_failed_fails_the_election_check(monkeypatch):
    """As leader_election.py:140 `range(parent_view + 1, ...)` -> `range(parent_view ** 1, ...)`
    does: the leader of each block's parent view counted as failed, so another replica is elected."""
    from hotstuff_spec import leader_election
    from hotstuff_spec.variants import REPUTATION
    from model_check.audit import election_checks

    failed_proposers = leader_election.failed_proposers

    def also_the_parent(election, config, chain):
        return failed_proposers(election, config, chain) | {config.leader(block.justify.view) for block, _ in chain}

    monkeypatch.setattr(leader_election, "failed_proposers", also_the_parent)
    leader_election.elect_reputation_leader.cache_clear()
    try:
        [outcome] = election_checks(REPUTATION, seed=0)
    finally:
        leader_election.elect_reputation_leader.cache_clear()
    assert not outcome.passed and "DiemBFT v4 says" in outcome.message, outcome.message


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
