"""The generic engine on the two-phase commit example: pinned state counts, BFS/DFS, traces."""

import pytest

from examples.two_phase_commit import TwoPhaseCommit
from model_check.engine import Property, check
from model_check.liveness import check_eventually


def test_two_phase_commit_state_counts_are_pinned():
    # 288 is also TLC's figure for TLA+'s TwoPhase with three resource managers
    figures = {n: (r.distinct_states, r.transitions) for n in (1, 2, 3, 4) for r in [check(TwoPhaseCommit(n))]}
    assert figures == {1: (12, 14), 2: (56, 105), 3: (288, 761), 4: (1568, 5377)}


def test_correct_protocol_holds_and_has_a_witness():
    result = check(TwoPhaseCommit(3))
    assert result.ok and result.complete
    assert len(result.witnesses["SomeoneCommits"]) == 8


def test_dfs_reaches_the_same_states_as_bfs():
    assert check(TwoPhaseCommit(3), strategy="dfs").distinct_states == 288


def test_bfs_finds_the_shortest_counterexample_and_its_trace_replays():
    model = TwoPhaseCommit(3, commit_on_first_prepared=True)
    result = check(model)
    (violation,) = result.violations
    assert violation.property.name == "Consistent"
    assert violation.trace.actions == [("RMPrepare", 0), ("TMRcvPrepared", 0), ("TMCommit",), ("RMRcvCommit", 0), ("RMChooseToAbort", 1)]
    state = model.initial_states()[0]
    for action in violation.trace.actions:
        state = model.next_state(state, action)
    assert state == violation.trace.states[-1] and not violation.property.condition(state)


def test_depth_and_state_bounds_mark_the_result_incomplete():
    assert not check(TwoPhaseCommit(3), max_depth=3).complete
    limited = check(TwoPhaseCommit(3), max_states=50)
    assert not limited.complete and limited.distinct_states <= 60


def test_transition_property_is_checked_on_every_edge():
    class Counter:
        def initial_states(self):
            return [0]

        def actions(self, state):
            return ["inc", "reset"] if state < 3 else ["reset"]

        def next_state(self, state, action):
            return state + 1 if action == "inc" else 0

        def properties(self):
            return [Property.always_transition("NoReset", lambda a, b: b >= a)]

    (violation,) = check(Counter()).violations
    assert violation.trace.actions == ["inc", "reset"]


def test_fair_cycle_is_found_and_unfair_cycle_is_not():
    class Spinner:
        """0 -spin-> 0 and 0 -go-> 1; under weak fairness `go` must eventually happen."""

        def __init__(self, go_enabled: bool):
            self.go_enabled = go_enabled

        def initial_states(self):
            return [0]

        def actions(self, state):
            return (["spin", "go"] if self.go_enabled else ["spin"]) if state == 0 else []

        def next_state(self, state, action):
            return 0 if action == "spin" else 1

        def properties(self):
            return [Property.eventually("ReachesOne", lambda s: s == 1)]

    for go_enabled, expect_violation in ((True, False), (False, True)):
        model = Spinner(go_enabled)
        result = check(model, record_graph=True)
        violation = check_eventually(model, result, model.properties()[0])
        assert (violation is not None) == expect_violation
    assert violation.trace.actions == ["spin"] and violation.trace.lasso_start == 0


def test_progress_line_goes_to_the_given_stream_only_when_not_quiet():
    import io

    from model_check.engine import Progress

    shown, hidden = io.StringIO(), io.StringIO()
    for quiet, stream in ((False, shown), (True, hidden)):
        progress = Progress(quiet, delay=0.0, stream=stream)
        progress.last = -1.0  # as if the last report were long ago
        progress.update(states=1234, queue=5, depth=6)
        progress.close()
    assert "states" in shown.getvalue() and "queue" in shown.getvalue() and "depth" in shown.getvalue()
    assert hidden.getvalue() == ""


def test_a_search_takes_its_visited_set_and_frontier_from_the_caller():
    """Room for a partitioned search: the Search object works with a visited set and frontier it
    is given, and gives the figures `check` gives."""
    from collections import deque

    from model_check.engine import BFS, DFS, Search

    for strategy in (BFS, DFS):
        visited, frontier = {}, deque()
        search = Search(TwoPhaseCommit(3), strategy, visited=visited, frontier=frontier)
        result = search.run()
        assert len(visited) == result.distinct_states == 288 and not frontier
        expected = check(TwoPhaseCommit(3), strategy=strategy.name)
        assert (result.transitions, result.max_depth) == (expected.transitions, expected.max_depth)


def test_an_unknown_strategy_is_refused():
    with pytest.raises(ValueError, match="bfs"):
        check(TwoPhaseCommit(1), strategy="random")
