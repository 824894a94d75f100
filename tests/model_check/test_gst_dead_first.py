"""The GST adversary's dead-deliveries-first pruning: fewer states, the same node states and verdicts."""

import pytest

from adversaries.scenario import Scenario
from model_check.checking import check_hotstuff
from model_check.hotstuff import Bounds, liveness_scenario

CASES = {
    # (rules, byzantine, horizon): (distinct states without, with the pruning)
    "equivocating leader, spec": (("hotstuff", {2: ("equivocating-leader", {"split": [3]})}, 2), (9_896, 6_058)),
    "silent replica, never-update-qc-high": (("never-update-qc-high", {3: "silent"}, 4), (407, 110)),
}


def _check(rules, byzantine, horizon, dead_first):
    scenario = liveness_scenario(Scenario.make(rules=rules, byzantine=byzantine), horizon, dead_first=dead_first)
    return check_hotstuff(scenario, Bounds(max_view=horizon + 1), liveness=True, observe=lambda state: state.nodes)


@pytest.mark.parametrize("name", sorted(CASES))
def test_dead_first_keeps_node_states_and_the_liveness_verdict(name):
    (rules, byzantine, horizon), (full_count, pruned_count) = CASES[name]
    full = _check(rules, byzantine, horizon, dead_first=False)
    pruned = _check(rules, byzantine, horizon, dead_first=True)
    assert (full.result.distinct_states, pruned.result.distinct_states) == (full_count, pruned_count)
    assert pruned.result.outcomes == full.result.outcomes  # every combination of node states is still reached
    assert pruned.ok == full.ok
    if not full.ok:
        assert pruned.violation.property.name == full.violation.property.name
        assert len(pruned.violation.trace) == len(full.violation.trace)


def test_liveness_scenario_names_dead_first_only_when_on():
    base = Scenario.make()
    assert liveness_scenario(base, 4).adversary == {"name": "gst", "params": {"gst": 0, "horizon": 4}}
    assert liveness_scenario(base, 4, dead_first=True).adversary["params"]["dead_first"] is True
