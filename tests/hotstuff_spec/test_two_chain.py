"""The two-chain variant (Jolteon / DiemBFT v4) as a Rules value: its rules, the replica's TC path,
hostile TCs, unforgeable timeouts, and HotStuff left exactly as it was."""

from dataclasses import replace

import pytest

from adversaries.mutants import MUTANTS, resolve_rules
from hotstuff_spec import (
    GENESIS,
    GENESIS_QC,
    HOTSTUFF,
    QC,
    TC,
    TWO_CHAIN,
    Block,
    Broadcast,
    Config,
    InvalidMessage,
    InvalidTC,
    NewView,
    Proposal,
    Receive,
    Send,
    SystemModel,
    Vote,
    step,
)
from hotstuff_spec.properties import VOTE_ONCE_PER_VIEW, vote_once_per_view
from hotstuff_spec.replica import initial_state
from hotstuff_spec.safety_rules import no_certificate_needed
from hotstuff_spec.system import Deliver, FireTimeout, Forgery, check_unforged, timeout_signature
from hotstuff_spec.two_chain import commit_on_consecutive_two_chain, consecutive_or_certified_extension, lock_on_one_chain
from hotstuff_spec.variants import VARIANTS

CONFIG = Config(4, 1)


def block(parent: Block, view: int, justify: QC | None = None, proposer: int | None = None) -> Block:
    justify = justify if justify is not None else (GENESIS_QC if parent == GENESIS else QC(parent.view, parent, (0, 1, 2)))
    return Block(parent=parent, view=view, commands=(), justify=justify, proposer=CONFIG.leader(view) if proposer is None else proposer)


B1 = block(GENESIS, 1)
B2 = block(B1, 2)
QC1, QC2 = QC(1, B1, (0, 1, 2)), QC(2, B2, (0, 1, 2))


def test_two_chain_is_registered_and_hotstuff_keeps_its_defaults():
    assert resolve_rules("two-chain") is TWO_CHAIN and VARIANTS["hotstuff"] is HOTSTUFF
    assert HOTSTUFF.safe_to_vote is no_certificate_needed and HOTSTUFF.timeout_certificates is False
    assert TWO_CHAIN.describe()["commit_rule"] == "hotstuff_spec.two_chain.commit_on_consecutive_two_chain"
    assert {m.rules.name for m in MUTANTS.values() if m.rules.timeout_certificates} == {
        "two-chain-no-tc", "two-chain-tc-no-high-qc-check", "two-chain-commit-any-views"}


def test_commit_needs_two_consecutive_direct_qcs():
    assert commit_on_consecutive_two_chain(QC2) == B1
    gap = block(B1, 3)  # a direct child of b1, two views on
    assert commit_on_consecutive_two_chain(QC(3, gap, (0, 1, 2))) is None
    assert commit_on_consecutive_two_chain(QC1) is None  # b1's justify certifies genesis, which is never committed anew
    assert lock_on_one_chain(GENESIS, QC2) == B2 and lock_on_one_chain(B2, QC1) == B2


def test_vote_rule_is_consecutive_or_a_tc_reached_by_the_block():
    assert consecutive_or_certified_extension(B2, None)
    on_b1 = block(B1, 4)  # justify QC(b1), three views behind
    assert not consecutive_or_certified_extension(on_b1, None)
    assert consecutive_or_certified_extension(on_b1, TC(4, (0, 1, 2), (1, 1, 0)))
    assert not consecutive_or_certified_extension(on_b1, TC(4, (0, 1, 2), (1, 2, 0)))  # a signer saw QC(b2)
    assert not consecutive_or_certified_extension(on_b1, TC(3, (0, 1, 2), (1, 1, 0)))  # a TC of another view


def leader_after_new_views(senders_and_qcs, view: int = 4):
    """The leader of `view` under TWO_CHAIN after receiving the given NEW-VIEWs."""
    leader = CONFIG.leader(view)
    state = initial_state(CONFIG, TWO_CHAIN, leader)[0]
    effects = ()
    for sender, qc in senders_and_qcs:
        state, effects = step(CONFIG, TWO_CHAIN, state, Receive(sender, NewView(view, qc, sender)))
    return state, effects


def test_a_leader_proposing_on_new_views_attaches_their_tc():
    state, effects = leader_after_new_views([(0, QC1), (1, QC2), (2, GENESIS_QC)])
    proposals = [e.message for e in effects if isinstance(e, Broadcast) and isinstance(e.message, Proposal)]
    assert len(proposals) == 1
    proposal = proposals[0]
    assert proposal.block.justify == QC2 and proposal.tc == TC(4, (0, 1, 2), (1, 2, 0))
    # an honest replica in view 3 votes for it
    voter = replace(initial_state(CONFIG, TWO_CHAIN, 2)[0], view=3)
    _, voted = step(CONFIG, TWO_CHAIN, voter, Receive(proposal.block.proposer, proposal))
    assert [e for e in voted if isinstance(e, Send) and isinstance(e.message, Vote)]


def test_no_tc_when_the_leader_holds_a_qc_of_the_previous_view():
    three = block(B2, 3)
    qc3 = QC(3, three, (0, 1, 2))
    _, effects = leader_after_new_views([(0, qc3), (1, QC2), (2, QC1)])
    proposal = next(e.message for e in effects if isinstance(e, Broadcast))
    assert proposal.block.justify == qc3 and proposal.tc is None


def vote_of(rules, proposal, identity: int = 2, view: int = 3):
    state = replace(initial_state(CONFIG, rules, identity)[0], view=view)
    after, effects = step(CONFIG, rules, state, Receive(proposal.block.proposer, proposal))
    return after, [e.message for e in effects if isinstance(e, Send) and isinstance(e.message, Vote)]


def test_votes_are_guarded_by_the_tc_and_hotstuff_ignores_it():
    stale = block(B1, 4)
    tc = TC(4, (0, 1, 2), (1, 2, 0))
    after, votes = vote_of(TWO_CHAIN, Proposal(stale, tc))
    assert votes == [] and after.qc_high == QC1  # the QC is still observed
    assert vote_of(TWO_CHAIN, Proposal(stale))[1] == []  # no TC and not consecutive
    assert vote_of(TWO_CHAIN, Proposal(stale, TC(4, (0, 1, 2), (1, 1, 0))))[1] != []
    assert vote_of(HOTSTUFF, Proposal(stale, tc))[1] != []  # HotStuff's safe_node alone decides
    assert vote_of(MUTANTS["two-chain-tc-no-high-qc-check"].rules, Proposal(stale, tc))[1] != []


@pytest.mark.parametrize("defect, tc", [
    ("another view", TC(3, (0, 1, 2), (1, 1, 1))),
    ("duplicate signer", TC(4, (0, 1, 1), (1, 1, 1))),
    ("unsorted signers", TC(4, (2, 1, 0), (1, 1, 1))),
    ("unknown signer", TC(4, (0, 1, 9), (1, 1, 1))),
    ("below the quorum", TC(4, (0, 1), (1, 1))),
    ("views not one per signer", TC(4, (0, 1, 2), (1, 1))),
    ("a high-QC view not below the TC's", TC(4, (0, 1, 2), (1, 1, 4))),
    ("a high-QC view not an int", TC(4, (0, 1, 2), (1, 1, "1"))),
    ("a high-QC view a bool", TC(4, (0, 1, 2), (1, 1, True))),
    ("signers a list", TC(4, [0, 1, 2], (1, 1, 1))),
    ("not a TC", (4, (0, 1, 2), (1, 1, 1))),
])
@pytest.mark.parametrize("rules", [TWO_CHAIN, HOTSTUFF], ids=["two-chain", "hotstuff"])
def test_a_malformed_tc_is_rejected_and_the_state_untouched(defect, tc, rules):
    state = replace(initial_state(CONFIG, rules, 2)[0], view=3)
    with pytest.raises(InvalidMessage) as raised:
        step(CONFIG, rules, state, Receive(3, Proposal(block(B1, 4), tc)))
    assert isinstance(raised.value, InvalidTC) or "expected a TC" in str(raised.value)


def test_a_byzantine_leader_cannot_forge_honest_timeouts():
    tc = TC(4, (0, 1, 3), (1, 1, 2))
    proposal = Proposal(block(B1, 4, proposer=3), tc)
    faulty = frozenset({3})
    with pytest.raises(Forgery, match="timeout it never signed"):
        check_unforged(proposal, 3, frozenset(), faulty)
    votes = {(voter, 1, B1.id) for voter in QC1.voters}  # the block's own QC is genuine
    with pytest.raises(Forgery, match="timeout it never signed"):
        check_unforged(proposal, 3, frozenset(votes), faulty)
    signed = frozenset(votes | {timeout_signature(0, 4, 1), timeout_signature(1, 4, 1)})
    check_unforged(proposal, 3, signed, faulty)  # faulty 3's own entry needs no ledger
    lowered = Proposal(proposal.block, TC(4, (0, 1, 3), (0, 1, 2)))  # replica 0 reported QC(b1), not genesis
    with pytest.raises(Forgery):
        check_unforged(lowered, 3, signed, faulty)
    check_unforged(Proposal(proposal.block, TC(4, [0], "junk")), 3, frozenset(votes), faulty)  # malformed: the replica rejects it


def test_new_views_are_signed_timeouts_only_under_two_chain_and_are_not_votes():
    for rules, signed in ((TWO_CHAIN, True), (HOTSTUFF, False)):
        model = SystemModel(CONFIG, rules)
        state = model.initial_state()
        state = model.apply(state, FireTimeout(1))[0]  # replica 1 times out of view 1: NEW-VIEW(2) to leader 1
        assert (timeout_signature(1, 2, 0) in state.signatures) is signed
        # replica 1 then votes in view 2: a timeout and a vote in one view are not two votes
        new_view = next(e for e in state.in_flight if isinstance(e.message, NewView))
        state = model.apply(state, Deliver(new_view))[0]
        assert vote_once_per_view(model, state) is None and VOTE_ONCE_PER_VIEW.holds(model, state)
