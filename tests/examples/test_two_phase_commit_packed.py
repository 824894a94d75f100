"""The packed two-phase commit reaches exactly the plain model's states, transitions, witnesses and counterexamples."""

import pytest

from examples.two_phase_commit import TwoPhaseCommit
from examples.two_phase_commit_packed import PackedTwoPhaseCommit
from model_check.engine import check


@pytest.mark.parametrize("resource_managers", [1, 2, 3, 4])
def test_decoded_states_are_the_plain_models_states(resource_managers):
    packed = PackedTwoPhaseCommit(resource_managers)
    plain_result = check(TwoPhaseCommit(resource_managers), observe=lambda state: state)
    packed_result = check(packed, observe=packed.decode)
    assert packed_result.outcomes == plain_result.outcomes
    assert (packed_result.distinct_states, packed_result.transitions) == (plain_result.distinct_states, plain_result.transitions)


def test_counts_match_the_pinned_plain_counts_at_five():
    result = check(PackedTwoPhaseCommit(5))
    assert result.ok and (result.distinct_states, result.transitions) == (8832, 37345)


def test_witness_and_counterexample_are_the_plain_models():
    plain, packed = check(TwoPhaseCommit(3)), check(PackedTwoPhaseCommit(3))
    assert [a.plain() for a in packed.witnesses["SomeoneCommits"].actions] == plain.witnesses["SomeoneCommits"].actions
    model = PackedTwoPhaseCommit(3, commit_on_first_prepared=True)
    (violation,) = check(model).violations
    (expected,) = check(TwoPhaseCommit(3, commit_on_first_prepared=True)).violations
    assert violation.property.name == expected.property.name == "Consistent"
    assert [a.plain() for a in violation.trace.actions] == expected.trace.actions
    assert [model.decode(s) for s in violation.trace.states] == expected.trace.states


def test_property_predicates_agree_with_the_plain_ones_on_every_state():
    packed = PackedTwoPhaseCommit(3)
    plain_properties = {p.name: p for p in TwoPhaseCommit(3).properties()}
    states = check(packed, observe=lambda state: state).outcomes
    for prop in packed.properties():
        assert all(prop.condition(s) == plain_properties[prop.name].condition(packed.decode(s)) for s in states), prop.name
