"""Leader election as a value: the config's schedule unchanged, and DiemBFT v4 reputation over certified history."""

from dataclasses import replace

import pytest

from hotstuff_spec import GENESIS, HOTSTUFF, Config, ConfigError
from hotstuff_spec.leader_election import CONFIG_SCHEDULE, LeaderReputation, elect_reputation_leader, failed_proposers
from hotstuff_spec.leader_election import _certified_chain as certified_chain
from hotstuff_spec.replica import ReplicaState, initial_state, leader
from hotstuff_spec.variants import REPUTATION, VARIANTS

from .conftest import child, qc_for

CONFIG = Config(4, 1)


def test_hotstuff_keeps_the_config_schedule_and_an_empty_map():
    assert HOTSTUFF.leader_election is CONFIG_SCHEDULE
    state = ReplicaState(0)
    assert [leader(CONFIG, HOTSTUFF, state, v) for v in range(1, 9)] == [0, 1, 2, 3, 0, 1, 2, 3]
    b1 = child(GENESIS, 1)
    b2 = child(b1, 2)
    assert CONFIG_SCHEDULE.updated(CONFIG, (), qc_for(b2), 3) == ()


def test_registered_variants_differ_from_hotstuff_only_in_the_election():
    assert set(VARIANTS) >= {"hotstuff", "reputation"}
    assert replace(REPUTATION, name="hotstuff", leader_election=CONFIG_SCHEDULE) == HOTSTUFF


def test_an_elected_leader_overrides_the_schedule_for_its_view_only():
    election = LeaderReputation()
    assert election.leader(CONFIG, ((5, 2),), 5) == 2
    assert election.leader(CONFIG, ((5, 2),), 6) == 1  # round-robin: (6 - 1) mod 4


def test_update_leaders_needs_a_direct_chain_and_the_view_after_the_qc():
    """DiemBFT v4 update_leaders: extended_round + 1 = qc_round and qc_round + 1 = current_round."""
    election = LeaderReputation()
    b1 = child(GENESIS, 1)
    b2 = child(b1, 2)
    b4 = child(b2, 4)  # skips view 3
    assert election.updated(CONFIG, (), qc_for(b2), 3) == ((4, elect_reputation_leader(election, CONFIG, qc_for(b2))),)
    assert election.updated(CONFIG, (), qc_for(b2), 4) == ()  # the replica is past the QC's next view
    assert election.updated(CONFIG, (), qc_for(b4), 5) == ()  # b4's parent is of view 2, not 3


def test_the_active_set_is_the_signers_less_the_last_authors_and_the_failed_proposers():
    # G - b2[2] by 1 - b3[3] by 2 - b4[4] by 3: view 1 (leader 0) left no block, so 0 failed.
    b2 = child(GENESIS, 2, proposer=1)
    b3 = child(b2, 3, proposer=2, voters=(0, 1, 2))
    b4 = child(b3, 4, proposer=3, voters=(0, 1, 3))
    qc4 = qc_for(b4, (0, 2, 3))
    chain = certified_chain(qc4, 10)
    assert [block.view for block, _ in chain] == [4, 3, 2]
    election = LeaderReputation(exclude=2)
    assert failed_proposers(election, CONFIG, chain) == {0}
    assert elect_reputation_leader(election, CONFIG, qc4) == 1  # {0,1,2,3} less {3, 2} (authors) less {0} (failed)
    diem = LeaderReputation(exclude=2, exclude_failed=False)
    assert elect_reputation_leader(diem, CONFIG, qc4) in (0, 1)


def test_when_the_exclusions_leave_nobody_the_last_authors_come_back_first():
    b2 = child(GENESIS, 2, proposer=1)
    b3 = child(b2, 3, proposer=2, voters=(0, 1, 2))
    qc3 = qc_for(b3, (0, 1, 2))
    # signers {0, 1, 2} less failed {0} = {1, 2}, both among the last two authors: the pick is among them
    assert elect_reputation_leader(LeaderReputation(exclude=2), CONFIG, qc3) in (1, 2)


def test_the_pick_is_deterministic_and_seeded_by_the_view():
    election = LeaderReputation(exclude=0, exclude_failed=False)
    blocks = [child(GENESIS, 1)]
    for view in range(2, 12):
        blocks.append(child(blocks[-1], view, voters=(0, 1, 2, 3)))
    picks = [elect_reputation_leader(election, CONFIG, qc_for(block, (0, 1, 2, 3))) for block in blocks[1:]]
    again = [elect_reputation_leader(election, CONFIG, qc_for(block, (0, 1, 2, 3))) for block in blocks[1:]]
    assert picks == again and len(set(picks)) > 1


def test_a_replica_remembers_at_most_keep_elected_leaders():
    election = LeaderReputation(keep=2)
    leaders = ()
    blocks = [child(GENESIS, 1)]
    for view in range(2, 7):
        blocks.append(child(blocks[-1], view))
        leaders = election.updated(CONFIG, leaders, qc_for(blocks[-1]), view + 1)
    assert [view for view, _ in leaders] == [7, 8]


@pytest.mark.parametrize("params", [{"window": 0}, {"window": True}, {"exclude": -1}, {"keep": 0}, {"window": "4"}])
def test_an_election_parameter_out_of_range_is_a_config_error(params):
    with pytest.raises(ConfigError):
        LeaderReputation(**params)


def test_round_robin_states_are_unchanged_by_the_new_field():
    state, _ = initial_state(CONFIG, HOTSTUFF, 0)
    assert state.reputation_leaders == () and state == replace(state, reputation_leaders=())


def test_a_qc_heard_in_a_new_view_updates_qc_high_but_elects_nobody():
    """A NEW-VIEW reaches one replica: a Byzantine sender showing QC(b4) to one replica only would
    have it elect the leader of view 6 while the others keep the schedule's (a split election the
    fuzzer found). The same QC in a proposal, which every replica receives, elects."""
    from hotstuff_spec.replica import Receive, step
    from hotstuff_spec.types import NewView, Proposal

    b1 = child(GENESIS, 1)
    b2 = child(b1, 2)
    b3 = child(b2, 3)
    b4 = child(b3, 4)
    qc4 = qc_for(b4)
    in_view_5 = ReplicaState(3, view=5, qc_high=b4.justify, last_voted_view=4)
    heard, _ = step(CONFIG, REPUTATION, in_view_5, Receive(0, NewView(6, qc4, 0)))
    assert heard.qc_high == qc4 and heard.reputation_leaders == ()
    b5 = child(b4, 5, proposer=leader(CONFIG, REPUTATION, in_view_5, 5))
    proposed, _ = step(CONFIG, REPUTATION, in_view_5, Receive(b5.proposer, Proposal(b5)))
    assert proposed.reputation_leaders == ((6, elect_reputation_leader(REPUTATION.leader_election, CONFIG, qc4)),)
