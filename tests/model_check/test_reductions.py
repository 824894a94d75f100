"""Symmetry reduction (twin pairs) is sound: same verdicts and same reachable committed chains."""

import pytest

from adversaries.mutants import MUTANTS
from adversaries.scenario import Scenario
from model_check.checking import check_hotstuff
from model_check.engine import check
from model_check.hotstuff import Bounds, HotStuffModel
from model_check.reductions import twin_symmetry


def committed_chains(model: HotStuffModel):
    honest = model.system.honest_nodes
    return lambda state: tuple(tuple(block.id for block in state.nodes[i].committed) for i in honest)


def explore(scenario: Scenario, bounds: Bounds, symmetry: bool):
    model = HotStuffModel(scenario, bounds)
    canonical = twin_symmetry(model.system, model.intern, scenario.adversary) if symmetry else None
    result = check(model, canonical=canonical, observe=committed_chains(model), stop_at_first=False)
    return result, sorted({v.property.name for v in result.violations})


@pytest.mark.parametrize("rules", ["hotstuff", "commit-two-chain"])
def test_symmetry_preserves_verdicts_and_committed_chains(rules):
    scenario = Scenario.make(4, rules=rules, twins=(3,), network={"timeouts": "never"})
    full, full_verdicts = explore(scenario, Bounds(max_view=2), symmetry=False)
    reduced, reduced_verdicts = explore(scenario, Bounds(max_view=2), symmetry=True)
    assert reduced_verdicts == full_verdicts
    assert reduced.outcomes == full.outcomes
    assert (full.distinct_states, reduced.distinct_states) == (16237, 8754)  # 46% of the states pruned
    if rules == "commit-two-chain":
        assert len(full.outcomes) == 2  # some honest replica commits: the comparison is not vacuous


@pytest.mark.parametrize("name", sorted(MUTANTS))
def test_symmetry_gives_the_same_verdict_on_every_mutant(name):
    scenario = Scenario.make(4, rules=name, twins=(3,))
    full = check_hotstuff(scenario, Bounds(max_view=1))
    reduced = check_hotstuff(scenario, Bounds(max_view=1), symmetry=True)
    assert (full.ok, full.violation and full.violation.property.name) == (reduced.ok, reduced.violation and reduced.violation.property.name)
    if not full.ok:  # the reported counterexample is the concrete one of the full search
        assert len(reduced.violation.trace) == len(full.violation.trace)


def test_symmetry_is_not_applied_when_a_rule_reads_the_sending_node():
    model = HotStuffModel(Scenario.make(4, rules="twin-votes-per-node", twins=(3,)), Bounds(max_view=1))
    assert twin_symmetry(model.system, model.intern) is None
