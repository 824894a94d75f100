"""Whole trials: pinned figures per seed, Byzantine lies, the confirmation rule, radio, flights."""

from dataclasses import replace

import pytest

from swarm.byzantine import LIES
from swarm.mavlink.flight import EVENT_KINDS, Flight
from swarm.trial import TrialError, TrialSpec, derive_seed, run_trial

BASE = TrialSpec(width=10, height=10, world_seed=1, agent_seed=2)


@pytest.mark.parametrize("situation, rounds, steps, byzantine", [("A", 17, 202, []), ("B", 12, 147, [3]), ("C", 4, 0, [3])])
def test_pinned_rounds_per_situation(situation, rounds, steps, byzantine):
    result = run_trial(replace(BASE, situation=situation))
    assert (result.rounds, result.consensus_steps, result.byzantine_agents) == (rounds, steps, byzantine)
    assert result.success and result.false_completions == 0
    assert (result.lower_bound, result.bound) == (3, 200)


def test_same_spec_same_result_row():
    spec = replace(BASE, situation="B", environment="obstacles")
    assert run_trial(spec).row() == run_trial(spec).row()


def test_seeds_derive_stably():
    assert derive_seed(0, "world", "open", 0) == 3710316298447097182  # blake2b, never Python's salted hash


def test_every_move_is_one_step_to_a_free_cell():
    spec = replace(BASE, situation="B", environment="obstacles")
    world = spec.world()
    result = run_trial(spec)
    for cells in result.tracks:
        assert len(cells) == result.rounds + 1 and cells[0] == world.start
        assert all(world.is_free(c) for c in cells)
        steps = [abs(a[0] - b[0]) + abs(a[1] - b[1]) for a, b in zip(cells, cells[1:])]
        assert set(steps[:-1]) == {1} and steps[-1] == 0  # the round that completes the task ends hovering


@pytest.mark.parametrize("lie, rounds, rejected", [
    ("false-target", 41, 1), ("hide-target", 33, 0), ("false-position", 33, 0), ("false-marks", 29, 1),
])
def test_each_lie_alone_never_fakes_a_completion(lie, rounds, rejected):
    result = run_trial(TrialSpec(situation="B", width=10, height=10, world_seed=0, agent_seed=0, lies=(lie,), lie_rate=0.3))
    assert (result.rounds, result.success, result.false_completions, result.rejected_reports) == (rounds, True, 0, rejected)
    assert sum(e[2] == "byzantine_claim_rejected" for e in result.events) == rejected


@pytest.mark.parametrize("environment", ["open", "obstacles"])
@pytest.mark.parametrize("lies", [("false-obstacles",), LIES])
def test_only_byzantine_agents_are_ever_excluded(environment, lies):
    """Exclusion is for good and rests on proof, so a regular agent excluded is a wrong verdict:
    the obstacle lie alone, and every lie at once, over several trials."""
    for index in range(6):
        spec = TrialSpec(situation="B", environment=environment, width=10, height=10, world_seed=index, agent_seed=index,
                         lies=lies, lie_rate=0.3, n=7)
        result = run_trial(spec)
        excluded = {e[1] for e in result.events if e[2] == "byzantine_claim_rejected"}
        assert excluded <= set(result.byzantine_agents), (index, excluded, result.byzantine_agents)
        assert result.false_completions == 0


def test_without_consensus_false_claims_are_believed():
    result = run_trial(TrialSpec(situation="C", width=10, height=10, world_seed=0, agent_seed=0, lies=("false-target",), lie_rate=0.3))
    assert (result.rounds, result.success, result.false_completions) == (140, True, 22)


def test_a_trial_past_the_bound_fails_at_the_bound():
    result = run_trial(replace(BASE, situation="C", world_seed=2, agent_seed=2, max_rounds=30))
    assert (result.rounds, result.success, result.failed_at_bound, result.bound) == (30, False, True, 30)


def test_limited_radio_range_has_disconnected_rounds_and_still_completes():
    result = run_trial(TrialSpec(situation="A", width=12, height=12, world_seed=3, agent_seed=3, radio_range=3.0))
    assert (result.rounds, result.success, result.disconnected_rounds) == (26, True, 16)


@pytest.mark.parametrize("changes, message", [
    ({"n": 3, "byzantine": 1}, "n = 3 < 3k\\+1 = 4"),
    ({"byzantine": -1}, "non-negative"),
    ({"situation": "D"}, "unknown situation"),
    ({"lies": ("teleport",)}, "unknown lies"),
])
def test_bad_trial_specs_name_the_problem(changes, message):
    with pytest.raises(TrialError, match=message):
        replace(BASE, **changes).validate()


def test_a_trial_becomes_a_mavlink_flight():
    result = run_trial(replace(BASE, situation="B"))
    flight = result.to_flight()
    assert isinstance(flight, Flight) and flight.rounds == result.rounds == 12
    assert [t.index for t in flight.tracks] == [0, 1, 2, 3] and [t.byzantine for t in flight.tracks] == [False, False, False, True]
    assert flight.start_cell == (0, 0) and all(len(t.cells) == 13 for t in flight.tracks)
    kinds = [e.kind for e in flight.events]
    assert set(kinds) <= set(EVENT_KINDS)
    assert kinds[-2:] == ["target_confirmed", "task_complete"] and "target_sighted" in kinds
    assert [e.round for e in flight.events] == sorted(e.round for e in flight.events)



def test_situation_a_minus_f_flies_the_regular_agents_of_b_alone():
    """A-f: B's trial without its Byzantine agents (n - k honest agents, each drawing its moves
    from the random stream it has in B), so B against A-f is what consensus under a Byzantine
    member costs. Seed 0, open environment, trials 0..4 (pinned)."""
    from swarm.trial import Trial, TrialSpec, derive_seed

    rounds = []
    for index in range(5):
        seeds = {"world_seed": derive_seed(0, "world", "open", index), "agent_seed": derive_seed(0, "agents", "open", index)}
        spec = TrialSpec(situation="A-f", environment="open", index=index, **seeds)
        result = Trial(spec, spec.validate().world()).run()
        assert (result.n, result.k, result.byzantine_agents) == (3, 0, [])
        assert len(result.tracks) == 3 and result.false_completions == 0
        rounds.append(result.rounds)
    assert rounds == [61, 32, 124, 40, 11]
    seven = TrialSpec(situation="A-f", n=7, byzantine=2)
    assert (seven.agents, seven.k, seven.f) == (5, 0, 1)


_NO_CYCLE_LEFT = """
import gc, sys
from swarm.trial import TrialSpec, run_trial
spec = TrialSpec(width=10, height=10, world_seed=1, agent_seed=2, situation=sys.argv[1], environment="obstacles",
                 lies=("false-target", "false-marks"), lie_rate=0.5)
run_trial(spec)  # the first trial fills the process's caches; the second is what a campaign's trials cost
gc.collect()
gc.disable()  # before the trial too, so that nothing it leaves is collected before the count
print(run_trial(spec).rounds, gc.collect())
"""


@pytest.mark.parametrize("situation", ["B", "C"])
def test_a_trial_leaves_no_reference_cycle_for_the_paused_collector(situation):
    """run_trial pauses the cyclic garbage collector: what a trial frees must all go by reference counting.
    Counted in a fresh interpreter: in a test worker, a bounded cache of another test's making (one
    keyed by classes, say) may be emptied during the trial and hand the collector cycles that are not
    the trial's."""
    import subprocess
    import sys

    ran = subprocess.run([sys.executable, "-c", _NO_CYCLE_LEFT, situation], capture_output=True, text=True, check=True)
    rounds, collected = map(int, ran.stdout.split())
    assert rounds > 0 and collected == 0
