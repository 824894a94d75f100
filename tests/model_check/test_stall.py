"""The hiding-leader stall (docs/leader-reputation.md): violated under round-robin HotStuff as a lasso, lifted by reputation."""

from dataclasses import replace

import counterexample_corpus
import pytest

from adversaries.fuzz import Plan, execute_plan
from adversaries.network import semantics
from adversaries.scenario import ReplayError, Scenario, Schedule, replay
from hotstuff_spec.variants import VARIANTS
from hotswarm.cli import main
from model_check.corpus import CORPUS, HIDING_LEADER, STALLS
from model_check.replaying import replay_schedule

LASSO = counterexample_corpus.root() / "model_check" / "hiding-leader-stall-CommitsInWindow.json"
ENTRY = STALLS["hiding-leader"]


def test_the_stall_lasso_replays_violated_under_hotstuff():
    schedule = Schedule.load(LASSO)
    assert schedule.scenario.rules == "hotstuff" and schedule.scenario.leaders == ()  # round-robin
    verdict = replay_schedule(schedule)
    assert (verdict.property, verdict.matches_expectation) == ("CommitsInWindow", True)
    assert len(schedule.events) == ENTRY.trace_length


@pytest.mark.parametrize("rules", sorted(set(VARIANTS) - {"hotstuff"}))
def test_the_lasso_does_not_apply_under_another_election(rules):
    """Under `reputation` the votes for b4 go to the leader b4's chain elects for view 5, an honest
    author, so the recorded run (votes to the hiding replica 0) diverges."""
    schedule = Schedule.load(LASSO)
    with pytest.raises(ReplayError, match="scheduled event is not enabled"):
        replay(replace(schedule, scenario=replace(schedule.scenario, rules=rules)))


@pytest.mark.parametrize("byzantine", [0, 1, 2, 3])
def test_synchronously_after_gst_round_robin_stalls_and_reputation_commits(byzantine):
    """The fuzzer's judgement (every honest replica commits within 20 synchronous views): with the
    hiding leader at replica 0, 1 or 2, round-robin never commits; reputation commits wherever it is."""
    verdicts = {}
    for rules in ("hotstuff", "reputation"):
        scenario = Scenario.make(4, rules=rules, byzantine={byzantine: HIDING_LEADER}, network=semantics(),
                                 adversary={"name": "faulty", "params": {"gst": 1}})
        verdicts[rules] = execute_plan(Plan(scenario, 0, "sync", sync_views=20)).verdict
    assert verdicts == {"hotstuff": "ok" if byzantine == 3 else "EveryHonestCommits", "reputation": "ok"}


def test_hotswarm_replay_under_each_name(capsys):
    assert main(["replay", "--quiet", str(LASSO)]) == 1
    assert "VIOLATED CommitsInWindow on a lasso" in capsys.readouterr().out
    for rules in sorted(set(VARIANTS) - {"hotstuff"}):
        assert main(["replay", "--quiet", "--rules", rules, str(LASSO)]) == 0
        assert "the counterexample does not reproduce" in capsys.readouterr().out


@pytest.mark.slow
def test_the_stall_scenario_is_violated_under_hotstuff_with_the_saved_lasso():
    report = ENTRY.check()
    assert report.violation.property.name == "CommitsInWindow"
    assert len(report.violation.trace) == ENTRY.trace_length


@pytest.mark.slow
def test_the_stall_scenario_has_no_violating_lasso_under_reputation():
    """At the saved lasso's bounds (at most 5 messages in flight) a complete search finds no
    violating lasso but leaves 602 states past the in-flight bound unjudged: inconclusive. At 9 in
    flight, CommitsInWindow holds. (Under the map election: 163 unjudged of 490,234 states, and
    770,431 at 9; more now because where a view changes both the view-change leader and the
    elected collector may propose.)"""
    report = ENTRY.check(rules="reputation")
    assert report.violation is None and report.result.complete
    assert report.verdict == "inconclusive" and "602 states past the bounds" in report.inconclusive
    assert report.result.distinct_states == 876864
    wider = replace(ENTRY, bounds=replace(ENTRY.bounds, max_in_flight=9)).check(rules="reputation")
    assert (wider.verdict, wider.violation, wider.result.complete, wider.result.distinct_states) == ("ok", None, True, 1600067)


@pytest.mark.slow
def test_diembft_election_as_written_is_caught_on_the_stall_scenario():
    entry = CORPUS["reputation-keeps-failed-proposers"]
    assert entry.scenario.nodes == ENTRY.scenario.nodes
    report = entry.check()
    assert report.violation.property.name == "CommitsInWindow"
    assert (len(report.violation.trace), report.result.distinct_states) == (entry.trace_length, 313429)

