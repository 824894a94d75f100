"""TwinsExecutor (the question trie, remembered node steps, incremental event choice) gives exactly
`execute`'s result for every scenario: verdict, violated property and reason, liveness, steps."""

from __future__ import annotations

import itertools

import pytest

from adversaries.twins import TwinsBatch, TwinsExecutor, TwinsSpace, execute, run_batch
from adversaries.twins_shared import _LeaderLog
from hotstuff_spec import ExplicitSchedule

SPACE = TwinsSpace(4, 1, 2)


def _subtree(prefix: tuple[int, ...], extra: int, limit: int) -> list[tuple[int, ...]]:
    """Canonical scenarios extending `prefix` by `extra` views, in lexicographic order."""
    tails = itertools.product(range(len(SPACE.elements)), repeat=extra)
    return list(itertools.islice((s for s in (prefix + t for t in tails) if SPACE.canonical(s) == s), limit))


CASES = [
    ("hotstuff", list(itertools.islice(SPACE.enumerate_classes(3), 120))),
    ("hotstuff", _subtree(SPACE.canonical((30, 16, 33, 60)), 2, 80)),
    ("hotstuff", sorted(SPACE.sample(8, 60, seed=4))),
    ("commit-two-chain", _subtree((26, 40, 19, 54, 27, 50, 17), 1, 64)),  # corpus/twins' scenario among them
    ("commit-no-consecutive-check", sorted(SPACE.sample(6, 60, seed=9))),
    ("commit-no-consecutive-check", sorted(SPACE.sample_forks(8, 200, seed=6))),  # three break Agreement
    ("vote-twice", _subtree((3, 7, 6), 1, 64)),
    ("quorum-2f", list(itertools.islice(SPACE.enumerate_classes(2), 40))),
    ("twin-votes-per-node", list(itertools.islice(SPACE.enumerate_classes(2), 40))),
    # A disabled timeout leaves the system state itself unchanged (the run stops there), so a step
    # remembered from an equal state of an earlier scenario must still hand back this one.
    ("no-timeout-view-change", sorted(SPACE.sample(6, 40, seed=1)) + _subtree((23, 36, 10, 3), 2, 40)),
    # Two twin nodes reach equal states; a timeout remembered for one must not be reused for the
    # other (it sends from a different node).
    ("hotstuff", [(16, 19, 13, 57, 33, 10, 0, 23), (16, 19, 13, 57, 33, 10, 0, 25)]),
]


@pytest.mark.parametrize("remember_steps", [True, False])
@pytest.mark.parametrize("rules,scenarios", CASES, ids=[f"{r}-{i}" for i, (r, _) in enumerate(CASES)])
def test_shared_execution_equals_execution_from_scratch(rules, scenarios, remember_steps):
    executor = TwinsExecutor(SPACE, rules, 10, remember_steps=remember_steps)
    for scenario in scenarios:
        expected = execute(SPACE, scenario, rules)
        got = executor.run(scenario)
        assert got.to_json() == expected.to_json(), scenario


def test_the_trie_skips_work_and_unsafe_scenarios_are_still_found():
    scenarios = CASES[3][1]  # one 7-view prefix, every last view
    executor = TwinsExecutor(SPACE, "commit-two-chain", 10)
    results = [executor.run(s) for s in scenarios]
    assert [r.scenario[-1] for r in results if r.safety is not None] == list(range(64))  # broken before view 8
    # Sharing by scenario prefix alone re-executed 1,225 of these steps; the trie resumes each
    # scenario where its answers first differ from an earlier one's.
    assert (executor.resumed_steps, executor.executed_steps) == (3766, 294)
    assert executor.executed_steps + executor.resumed_steps == sum(r.steps for r in results)


def test_a_scenario_that_asks_nothing_new_takes_an_earlier_result_without_running():
    rules, scenarios = CASES[9]
    executor = TwinsExecutor(SPACE, rules, 10)
    results = [executor.run(s) for s in scenarios]
    assert executor.reused_results == 45
    assert [r.to_json() for r in results] == [execute(SPACE, s, rules).to_json() for s in scenarios]


def test_a_trie_that_outgrows_its_limits_is_regrown_and_results_stay_exact():
    rules, scenarios = CASES[1]
    executor = TwinsExecutor(SPACE, rules, 10, max_nodes=40, max_positions=5)
    results = [executor.run(s) for s in scenarios]
    assert [r.to_json() for r in results] == [execute(SPACE, s, rules).to_json() for s in scenarios]
    assert executor._tries[len(scenarios[0])].nodes <= 40 + 30  # dropped when over, then one run's growth


def test_run_batch_keeps_the_batch_order():
    scenarios = tuple(reversed(CASES[1][1][:20]))
    for remember in (True, False):
        results = run_batch(TwinsBatch(SPACE, "hotstuff", 10, scenarios, remember))
        assert [r.scenario for r in results] == list(scenarios)
        assert [r.to_json() for r in results] == [execute(SPACE, s).to_json() for s in scenarios]


def test_leader_log_names_the_explicit_schedules_leaders():
    leaders = (0, 3, 3, 1, 2, 0, 1)
    log, explicit = _LeaderLog(leaders, 4), ExplicitSchedule(leaders)
    replicas = (0, 1, 2, 3)
    assert [log.leader(replicas, v) for v in range(0, 30)] == [explicit.leader(replicas, v) for v in range(0, 30)]


def test_enumeration_under_a_prefix_is_that_part_of_the_enumeration():
    full = list(SPACE.enumerate_classes(3))
    for prefix in [(0,), (3, 7), (26,), (19, 15)]:
        assert list(SPACE.enumerate_classes(3, prefix)) == [s for s in full if s[: len(prefix)] == prefix]
    assert list(SPACE.enumerate_classes(3, (63,))) == []  # not canonical: no class starts with it
    assert list(SPACE.enumerate_classes(2, (3, 7, 6))) == []
    assert len(list(SPACE.enumerate_classes(3, (19, 15)))) == 64


def test_one_executor_serves_scenarios_of_different_lengths_interleaved():
    scenarios = [s for group in zip(CASES[0][1][:30], CASES[1][1][:30], sorted(SPACE.sample(6, 30, seed=2))) for s in group]
    executor = TwinsExecutor(SPACE, "hotstuff", 10)
    assert [executor.run(s).to_json() for s in scenarios] == [execute(SPACE, s).to_json() for s in scenarios]
