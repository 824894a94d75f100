"""PackedTwinsRunner (packed stepping, remembered node steps, resumed prefixes) gives exactly
`execute`'s result for every scenario: verdict, violated property and reason, liveness, steps."""

from __future__ import annotations

import itertools

import pytest

from adversaries.twins import TwinsBatch, TwinsSpace, execute, run_batch
from model_check.twins_packed import PackedTwinsRunner, run_packed_batch
from tests.adversaries.test_twins_shared import CASES

SPACE = TwinsSpace(4, 1, 2)


@pytest.mark.parametrize("rules,scenarios", CASES, ids=[f"{r}-{i}" for i, (r, _) in enumerate(CASES)])
def test_packed_runs_equal_execution_from_scratch(rules, scenarios):
    expected = [execute(SPACE, s, rules).to_json() for s in scenarios]
    sorted_runner, one_by_one = PackedTwinsRunner(SPACE, rules), PackedTwinsRunner(SPACE, rules)
    assert [r.to_json() for r in sorted_runner.run_sorted(scenarios)] == expected
    assert [one_by_one.run(s).to_json() for s in scenarios] == expected


def test_violations_are_found_on_packed_steps_and_judged_by_execute():
    rules, scenarios = CASES[5]  # fork samples: three break Agreement under the #249 mutant
    runner = PackedTwinsRunner(SPACE, rules)
    results = runner.run_sorted(scenarios)
    unsafe = [r for r in results if r.safety is not None]
    assert [r.safety for r in unsafe] == ["Agreement"] * 3
    # Each suspect run, and only those, is handed to execute for the official verdict.
    assert runner.rerun == 3
    assert [r.to_json() for r in unsafe] == [execute(SPACE, r.scenario, rules).to_json() for r in unsafe]


def test_quorum_2f_breaks_safety_in_two_views_and_results_match():
    scenarios = list(itertools.islice(SPACE.enumerate_classes(2), 510))
    runner = PackedTwinsRunner(SPACE, "quorum-2f")
    results = runner.run_sorted(scenarios)
    expected = [execute(SPACE, s, "quorum-2f") for s in scenarios]
    assert [r.to_json() for r in results] == [r.to_json() for r in expected]
    assert runner.rerun == sum(r.safety is not None for r in expected) > 0


def test_sorted_runs_resume_shared_prefixes_and_remember_steps():
    scenarios = list(itertools.islice(SPACE.enumerate_classes(4, SPACE.canonical((30, 16))), 300))
    runner = PackedTwinsRunner(SPACE)
    results = runner.run_sorted(scenarios)
    assert runner.resumed_steps > 0 and runner.rerun == 0
    assert runner.misses < runner.executed_steps / 4  # neighbours step through equal node states
    assert runner.resumed_steps + runner.executed_steps == sum(r.steps for r in results)
    assert [r.to_json() for r in results] == [execute(SPACE, s).to_json() for s in scenarios]


def test_a_run_that_never_asked_about_the_last_view_gives_its_result_to_the_next():
    rules, scenarios = CASES[9]  # a disabled timeout: runs stop early
    runner = PackedTwinsRunner(SPACE, rules)
    results = runner.run_sorted(scenarios)
    assert runner.reused_results > 0
    assert [r.to_json() for r in results] == [execute(SPACE, s, rules).to_json() for s in scenarios]


def test_tables_dropped_when_full_keep_results_exact():
    rules, scenarios = CASES[1]
    bounded, unbounded = PackedTwinsRunner(SPACE, rules, limit=50), PackedTwinsRunner(SPACE, rules)
    expected = [execute(SPACE, s, rules).to_json() for s in scenarios]
    assert [r.to_json() for r in bounded.run_sorted(scenarios)] == expected
    assert [r.to_json() for r in unbounded.run_sorted(scenarios)] == expected
    assert bounded.misses > unbounded.misses  # steps forgotten, then computed again


def test_packed_batches_keep_the_batch_order_and_equal_run_batch():
    scenarios = tuple(reversed(CASES[1][1][:20]))
    batch = TwinsBatch(SPACE, "hotstuff", 10, scenarios)
    assert [r.to_json() for r in run_packed_batch(batch)] == [r.to_json() for r in run_batch(batch)]
