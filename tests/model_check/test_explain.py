"""Explaining a counterexample from its replay: who committed which conflicting blocks, who stalled, or why a property failed."""

from dataclasses import replace

import counterexample_corpus

from adversaries.scenario import Schedule
from hotswarm.cli import main
from model_check import hotstuff  # noqa: F401  registers the "gst" network adversary that liveness schedules name
from model_check.explain import explain
from model_check.replaying import replay_schedule


def corpus_schedule(name: str) -> Schedule:
    return Schedule.load(counterexample_corpus.root() / name)


def test_agreement_names_the_replicas_blocks_position_and_steps_of_the_conflict():
    assert explain(corpus_schedule("model_check/no-lock-check-Agreement.json")) == (
        "Agreement fails at step 37: at position 1 of the committed logs, "
        "honest replica 0 committed the block of view 1 (proposed by replica 0) at step 25 and "
        "honest replica 2 committed the block of view 4 (proposed by replica 3) at step 37.")


def test_a_lasso_names_who_never_committed_and_from_which_view():
    text = explain(corpus_schedule("model_check/no-timeout-view-change-EveryHonestCommits.json"))
    assert text.startswith("EveryHonestCommits fails: steps 1..3 repeat forever: ")
    assert "honest replica 1 never committed (stalled from view 1, still in view 1)" in text


def test_a_fuzzer_liveness_schedule_names_the_stalled_replicas_against_its_bounds():
    text = explain(corpus_schedule("fuzz/never-update-qc-high-EveryHonestCommits-walk-s1-r0.json"))
    assert text.startswith("EveryHonestCommits fails: no commit of a view after 6 within 10 synchronous views: ")
    assert "honest replica 0 never committed (stalled from view 1, still in view 18)" in text


def test_another_safety_property_gives_its_reason_and_step():
    text = explain(corpus_schedule("model_check/vote-twice-VoteOncePerView.json"))
    # the two block ids come out in set order, which varies with the string hash seed
    assert text.startswith("VoteOncePerView fails at step 11 of 11: honest replica 2 voted for two blocks in view 2: ")
    assert {"55bd10f7", "4285a8f4"} <= set(text.replace(":", " ").split())


def test_replay_prints_the_explanation(capsys):
    path = counterexample_corpus.root() / "twins/commit-no-consecutive-check-Agreement-twins-n4t1p2-1.1.7.1.7.1.11.json"
    assert main(["replay", "--quiet", str(path)]) == 1
    assert ("honest replica 1 committed the block of view 3 (proposed by replica 0) at step 94 and "
            "honest replica 2 committed the block of view 2 (proposed by replica 0) at step 82.") in capsys.readouterr().out


def test_a_fuzzer_liveness_schedule_is_explained_by_its_whole_run_not_its_prefix():
    """A shrunk liveness schedule may record no event at all: its verdict, its explanation and its
    chart are about the synchronous continuation the replay regenerates from it."""
    recorded = corpus_schedule("fuzz/lock-one-chain-EveryHonestCommits-rotation-s1-r19.json")
    schedule = replace(recorded, events=[], notes=[])  # the scenario alone: the replay regenerates the run
    verdict = replay_schedule(schedule)
    assert (len(schedule.events), len(verdict.trace.actions), len(verdict.lines)) == (0, 157, 157)
    assert explain(schedule, verdict) == (
        "EveryHonestCommits fails: no commit of a view after 1 within 12 synchronous views: "
        "honest replica 0 never committed (stalled from view 1, still in view 15); "
        "honest replica 2 never committed (stalled from view 1, still in view 15); "
        "honest replica 3 never committed (stalled from view 1, still in view 15).")


def test_a_fixed_bug_replays_as_fixed_and_says_what_was_fixed():
    path = counterexample_corpus.root() / "fixed" / "reputation-EveryHonestCommits-rotation-s1-r166.json"
    schedule = Schedule.load(path)
    verdict = replay_schedule(schedule)
    assert verdict.property is None and verdict.matches_expectation is False
    assert verdict.summary.endswith(f"(a fixed bug, and it stays fixed: {schedule.expect['fixed']})")
    assert main(["replay", "--quiet", str(path)]) == 0
    # a schedule marked fixed whose violation still shows: the bug is back
    still = corpus_schedule("fuzz/lock-one-chain-EveryHonestCommits-rotation-s1-r19.json")
    back = replay_schedule(replace(still, expect={**still.expect, "fixed": "was fixed"}))
    assert back.property == "EveryHonestCommits" and back.summary.endswith("(a fixed bug: EveryHonestCommits is back)")
