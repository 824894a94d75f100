"""TLC and our engine on the same two-phase commit (examples/tla/TwoPhase.tla and examples/two_phase_commit.py) agree."""

import pytest

from examples.tla.tlc import SUCCESS, Message, TLCFailed, TLCUnavailable, java, run_tlc, summarize, tla2tools_jar
from examples.two_phase_commit import TwoPhaseCommit
from model_check.engine import check

TIMEOUT = 300  # seconds; a JVM start and 288 states take a few, far more only on a machine many times overloaded


@pytest.fixture(scope="module")
def tlc_available():
    try:
        java(), tla2tools_jar()
    except TLCUnavailable as missing:
        pytest.skip(f"TLC cannot run here: {missing}")


def test_tlc_finds_our_distinct_states_and_transitions(tlc_available):
    tlc = run_tlc(3, workers=1, timeout=TIMEOUT)
    ours = check(TwoPhaseCommit(3))
    assert tlc.verdict == "ok" and ours.ok
    assert tlc.distinct_states == ours.distinct_states == 288
    # TLC counts the initial state among the states it generated; we count transitions only
    assert tlc.generated_states == ours.transitions + 1
    assert tlc.left_on_queue == 0


def test_tlc_finds_the_broken_coordinators_violation_at_our_depth(tlc_available):
    tlc = run_tlc(3, workers=1, commit_on_first_prepared=True, timeout=TIMEOUT)
    (ours,) = check(TwoPhaseCommit(3, commit_on_first_prepared=True)).violations
    assert tlc.verdict == "violation" and tlc.violated == ours.property.name == "Consistent"
    assert tlc.trace_length == len(ours.trace) == 5  # both breadth-first: a shortest counterexample


def test_a_run_past_its_timeout_is_killed_and_reported(tlc_available):
    with pytest.raises(TLCFailed, match="did not finish within 0.5 s"):
        run_tlc(7, workers=1, timeout=0.5)


def test_output_without_a_verdict_is_an_error_carrying_tlcs_words():
    messages = [Message(2185, 0, "Starting...", 0.1),
                Message(1000, 1, "TLC threw an unexpected exception.\nFile not found.", 0.2)]
    with pytest.raises(TLCFailed, match="File not found"):
        summarize(messages, 3, 1, wall_seconds=1.0, cpu_seconds=1.0, peak_rss_mb=100.0)


def test_counts_are_read_from_the_last_report():
    messages = [Message(2189, 0, "Computing initial states...", 1.0),
                Message(2200, 0, "Progress(5): 2,083 states generated (2,083 s/min), 770 distinct states found "
                                 "(770 ds/min), 617 states left on queue.", 2.0),
                Message(SUCCESS, 0, "Model checking completed. No error has been found.", 4.5),
                Message(2199, 0, "1735810 states generated, 296448 distinct states found, 0 states left on queue.", 4.6)]
    run = summarize(messages, 7, 2, wall_seconds=6.0, cpu_seconds=9.0, peak_rss_mb=900.0)
    assert (run.verdict, run.distinct_states, run.generated_states, run.left_on_queue) == ("ok", 296448, 1735810, 0)
    assert run.search_seconds == pytest.approx(3.5)  # from "Computing initial states" to the verdict
