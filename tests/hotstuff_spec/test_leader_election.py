"""Leader election as a value: the config's schedule unchanged, and reputation read off the chain a block extends."""

from dataclasses import replace

import pytest

from hotstuff_spec import GENESIS, HOTSTUFF, Config, ConfigError
from hotstuff_spec.leader_election import CONFIG_SCHEDULE, LeaderReputation, elect, gap_suspects, suspected
from hotstuff_spec.leader_election import _chain as chain_of
from hotstuff_spec.replica import Receive, ReplicaState, leader, leads, step, vote_collector
from hotstuff_spec.types import NewView, Proposal, Vote
from hotstuff_spec.variants import REPUTATION, VARIANTS

from .conftest import child, qc_for

CONFIG = Config(4, 1)


def test_hotstuff_keeps_the_config_schedule_for_every_question():
    assert HOTSTUFF.leader_election is CONFIG_SCHEDULE
    assert [leader(CONFIG, HOTSTUFF, v) for v in range(1, 9)] == [0, 1, 2, 3, 0, 1, 2, 3]
    b1 = child(GENESIS, 1)
    b3 = child(child(b1, 2), 3)
    assert vote_collector(CONFIG, HOTSTUFF, b3) == 3
    assert leads(CONFIG, HOTSTUFF, 3, 4, qc_for(b3)) and leads(CONFIG, HOTSTUFF, 3, 4, qc_for(b1))
    assert not leads(CONFIG, HOTSTUFF, 0, 4, qc_for(b3))


def test_registered_variants_differ_from_hotstuff_only_in_the_election():
    assert set(VARIANTS) >= {"hotstuff", "reputation"}
    assert replace(REPUTATION, name="hotstuff", leader_election=CONFIG_SCHEDULE) == HOTSTUFF


def test_a_view_change_stays_the_schedules_and_a_direct_extension_is_elected():
    """NEW-VIEWs go to the schedule's leader, who may propose on any QC; the collector of a block's
    votes may propose only on that block's QC, in the view right after it."""
    election = REPUTATION.leader_election
    b2 = child(GENESIS, 2, proposer=1)
    b3 = child(b2, 3, proposer=2)
    b4 = child(b3, 4, proposer=3)
    elected = elect(election, CONFIG, b4, 5)
    assert election.leader(CONFIG, 5) == 0 and vote_collector(CONFIG, REPUTATION, b4) == elected
    assert leads(CONFIG, REPUTATION, elected, 5, qc_for(b4))
    assert leads(CONFIG, REPUTATION, 0, 5, qc_for(b3))  # the schedule's leader, on an older QC
    assert elected == 0 or not leads(CONFIG, REPUTATION, elected, 5, qc_for(b3))  # elected from b4, not b3


def test_a_skipped_view_suspects_its_two_leaders_and_the_direct_blocks_none():
    # G - b2 by 1 - b3 by 2 - b4 by 3: b2 skips view 1, whose leader on genesis is the schedule's
    # (0) and whose next elected leader would have been the schedule's of view 2 (1); b3 and b4
    # are by the replicas elected to extend their parents. Named once each, 0 and 1 are left out.
    b2 = child(GENESIS, 2, proposer=1)
    b3 = child(b2, 3, proposer=2)
    b4 = child(b3, 4, proposer=3)
    election = LeaderReputation()
    assert [block.view for block in chain_of(b4, 10)] == [4, 3, 2]
    assert gap_suspects(election, CONFIG, GENESIS) == (0, 1)
    assert suspected(election, CONFIG, chain_of(b4, 10)) == {0, 1}
    assert elect(election, CONFIG, b4, 5) == 2  # authors {1, 2, 3} less {0, 1}, less the last author 3


def test_diembft_as_written_draws_from_the_signers_and_keeps_a_replica_that_only_votes():
    b2 = child(GENESIS, 2, proposer=1)
    b3 = child(b2, 3, proposer=2, voters=(0, 1, 2))
    b4 = child(b3, 4, proposer=3, voters=(0, 2, 3))
    diem = LeaderReputation(exclude_failed=False, prefer_authors=False)
    # signers below b4's own justify: QC(b2) in b3 = {0, 1, 2}; less the last authors {3, 2}: {0, 1}
    assert elect(diem, CONFIG, b4, 5) in (0, 1)
    assert {elect(diem, CONFIG, b4, view) for view in range(5, 40)} == {0, 1}


def _rotation(parent, first, last):
    """Direct extensions of `parent` in views first..last, each by the leader the chain elects."""
    blocks = [parent]
    for view in range(first, last + 1):
        blocks.append(child(blocks[-1], view, proposer=elect(REPUTATION.leader_election, CONFIG, blocks[-1], view)))
    return blocks[1:]


def test_the_replica_named_most_often_is_the_one_left_out():
    """Two gaps name disjoint pairs (four replicas tie); a direct block then proposed by the
    view-change leader, not by the replica elected to extend its parent, names that replica once
    more: only it is left out."""
    election = REPUTATION.leader_election
    b7 = _rotation(GENESIS, 1, 7)[-1]
    after_first = child(b7, 9, proposer=CONFIG.leader(9))  # view 8 skipped
    b10 = _rotation(after_first, 10, 10)[-1]
    after_second = child(b10, 12, proposer=CONFIG.leader(12))  # view 11 skipped
    assert set(gap_suspects(election, CONFIG, b7)) | set(gap_suspects(election, CONFIG, b10)) == {0, 1, 2, 3}
    assert suspected(election, CONFIG, chain_of(after_second, 10)) == {0, 1, 2, 3}
    due = elect(election, CONFIG, after_second, 13)
    by_view_change = child(after_second, 13, proposer=(due + 1) % 4)
    assert suspected(election, CONFIG, chain_of(by_view_change, 10)) == {due}


def test_when_the_exclusions_leave_nobody_the_older_author_comes_back_then_the_schedule():
    b1 = child(GENESIS, 1, proposer=0)
    b2 = child(b1, 2, proposer=1)
    # authors {0, 1} are the last two and there are no signers yet: the older author comes back
    assert elect(LeaderReputation(), CONFIG, b2, 3) == 0
    # the only author is the parent's own proposer: the schedule's leader before it leads twice
    assert elect(LeaderReputation(), CONFIG, b1, 2) == CONFIG.leader(2)
    assert elect(LeaderReputation(), CONFIG, GENESIS, 1) == CONFIG.leader(1)  # nobody at all: the schedule


def test_the_pick_is_deterministic_and_seeded_by_the_view():
    election = LeaderReputation(exclude=0, exclude_failed=False)
    blocks = [child(GENESIS, 1, proposer=0)]
    for view in range(2, 12):
        blocks.append(child(blocks[-1], view, proposer=view % 4, voters=(0, 1, 2, 3)))
    picks = [elect(election, CONFIG, block, block.view + 1) for block in blocks]
    elect.cache_clear()
    assert picks == [elect(election, CONFIG, block, block.view + 1) for block in blocks] and len(set(picks)) > 1


@pytest.mark.parametrize("params", [{"window": 0}, {"window": True}, {"exclude": -1}, {"window": "4"}, {"exclude": "2"}])
def test_an_election_parameter_out_of_range_is_a_config_error(params):
    with pytest.raises(ConfigError):
        LeaderReputation(**params)


def test_replicas_that_saw_different_qcs_agree_on_the_collector():
    """The split the fuzzer found (a Byzantine leader showing a QC to one replica only, which then
    elected the next leader from it while the others kept the schedule's) has nothing to act on:
    the collector of a block's votes is read off that block, whatever else a replica saw."""
    b1 = child(GENESIS, 1, proposer=0)
    b2 = child(b1, 2, proposer=elect(REPUTATION.leader_election, CONFIG, b1, 2))
    b3 = child(b2, 3, proposer=elect(REPUTATION.leader_election, CONFIG, b2, 3))
    b4 = child(b3, 4, proposer=elect(REPUTATION.leader_election, CONFIG, b3, 4))
    plain = ReplicaState(3, view=4, qc_high=b4.justify, last_voted_view=3)
    heard, _ = step(CONFIG, REPUTATION, plain, Receive(0, NewView(6, qc_for(b4), 0)))
    sent = []
    for state in (plain, heard):
        after, effects = step(CONFIG, REPUTATION, replace(state, view=4), Receive(b4.proposer, Proposal(b4)))
        sent += [effect.to for effect in effects if isinstance(getattr(effect, "message", None), Vote)]
    assert heard.qc_high == qc_for(b4)
    assert sent in ([vote_collector(CONFIG, REPUTATION, b4)] * 2, [vote_collector(CONFIG, REPUTATION, b4)])
