"""The HotStuff model: pinned distinct-state counts (the regression guard), bounds and GST."""

import pytest

from adversaries.scenario import Scenario
from model_check.checking import check_hotstuff
from model_check.hotstuff import Bounds


@pytest.mark.parametrize(
    ("scenario", "bounds", "figures"),
    [
        (Scenario.make(4), Bounds(max_view=1), (222, 350, 150)),
        (Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=1), (128, 208, 76)),
        (Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=2), (11050, 29965, 5220)),
        (Scenario.make(4, twins=(3,)), Bounds(max_view=1), (764, 1270, 560)),
        (Scenario.make(4, byzantine={1: "equivocating-leader"}, network={"timeouts": "never"}), Bounds(max_view=2), (4075, None, None)),
    ],
    ids=["n4-views1", "n4-silent3-views1", "n4-silent3-views2", "n4-twin3-views1", "n4-equivocator1-sync-views2"],
)
def test_spec_holds_with_pinned_state_counts(scenario, bounds, figures):
    report = check_hotstuff(scenario, bounds)
    assert report.ok and report.result.complete
    states, transitions, boundary = figures
    assert report.result.distinct_states == states
    if transitions is not None:
        assert (report.result.transitions, report.result.boundary_states) == (transitions, boundary)


def test_in_flight_bound_is_a_boundary_not_a_cut():
    bounded = check_hotstuff(Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=2, max_in_flight=4)).result
    assert (bounded.distinct_states, bounded.transitions, bounded.boundary_states) == (1940, 3399, 1135)
    assert bounded.complete


def test_byzantine_budget_is_enforced():
    with pytest.raises(ValueError, match="Byzantine budget"):
        check_hotstuff(Scenario.make(4, byzantine={3: "silent"}, twins=(1,)), Bounds(max_view=1))


def test_liveness_of_the_spec_after_gst_with_one_silent_replica():
    from model_check.hotstuff import liveness_scenario

    report = check_hotstuff(liveness_scenario(Scenario.make(4, byzantine={3: "silent"}), horizon=8), Bounds(max_view=9), liveness=True)
    assert report.ok
    assert (report.result.distinct_states, report.result.transitions) == (816, 2510)


def test_dfs_explores_the_same_hotstuff_states_as_bfs():
    scenario = Scenario.make(4, byzantine={3: "silent"})
    assert check_hotstuff(scenario, Bounds(max_view=2), strategy="dfs").result.distinct_states == 11050


def test_the_spec_is_not_vacuous_some_block_commits_within_the_liveness_bounds():
    from model_check.hotstuff import liveness_scenario

    report = check_hotstuff(liveness_scenario(Scenario.make(4, byzantine={3: "silent"}), horizon=8), Bounds(max_view=9), liveness=True)
    assert len(report.result.witnesses["SomeBlockCommitted"]) == 33


def test_memoized_and_direct_stepping_agree():
    from model_check.engine import check
    from model_check.hotstuff import HotStuffModel

    scenario = Scenario.make(4, byzantine={1: "equivocating-leader"}, network={"timeouts": "never"})
    figures = []
    for memoize in (True, False):
        result = check(HotStuffModel(scenario, Bounds(max_view=2), memoize=memoize))
        figures.append((result.distinct_states, result.transitions, result.boundary_states, result.ok))
    assert figures[0] == figures[1]
