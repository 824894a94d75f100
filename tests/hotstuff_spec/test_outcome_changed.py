"""`Outcome.changed` and `Outcome.changed_nodes` say by value what `apply` changed, on random walks."""

import random

import pytest

from adversaries.scenario import Scenario
from adversaries.strategies import STRATEGIES
from hotstuff_spec import Config, Deliver, NetworkSemantics, Silent, SystemModel
from hotstuff_spec.system import HONEST


def assert_outcome_says_what_changed(model: SystemModel, seed: int, steps: int = 150) -> None:
    rng = random.Random(seed)
    state = model.initial_state()
    for _ in range(steps):
        events = model.enabled_events(state)
        if not events:
            break
        for event in (rng.choice(events), *rng.sample(events, min(2, len(events)))):
            after, outcome = model.apply(state, event)
            assert outcome.changed == (after != state), event
            differing = tuple(i for i in range(model.node_count) if after.nodes[i] != state.nodes[i])
            assert outcome.changed_nodes == differing, event
        state = after


NETWORKS = [
    NetworkSemantics(),
    NetworkSemantics(timeouts="always", lossy=True),
    NetworkSemantics(timeouts="always", duplicating=True),
    NetworkSemantics(timeouts="always", ordered=True, duplicating=True),
]


@pytest.mark.parametrize("network", NETWORKS, ids=["default", "lossy", "duplicating", "ordered-duplicating"])
@pytest.mark.parametrize("seed", range(3))
def test_outcome_changed_is_value_inequality_for_honest_silent_and_twins(network, seed):
    config = Config(4, 1)
    models = [
        SystemModel(config, network=network, workload=("a", "b")),
        SystemModel(config, behaviours=(Silent(), HONEST, HONEST, HONEST), network=network),
        SystemModel(config, behaviours=(HONEST,) * 5, identities=(0, 1, 2, 3, 3), network=network),
    ]
    for model in models:
        assert_outcome_says_what_changed(model, seed)


def test_a_redelivered_proposal_changes_nothing_and_says_so():
    model = SystemModel(Config(4, 1), network=NetworkSemantics(duplicating=True))
    state = model.initial_state()
    proposal = next(e for e in model.enabled_events(state) if e.__class__ is Deliver and e.envelope.dst == 1)
    state, first = model.apply(state, proposal)
    assert first.changed and first.changed_nodes == (1,)
    after, again = model.apply(state, proposal)  # still in flight: the network duplicates
    assert not again.changed and again.changed_nodes == () and after == state


@pytest.mark.parametrize("strategy", sorted(STRATEGIES))
def test_outcome_changed_under_each_byzantine_strategy(strategy):
    model = Scenario.make(4, byzantine={1: strategy}, network={"timeouts": "always", "lossy": True}).model()
    assert_outcome_says_what_changed(model, seed=len(strategy))


@pytest.mark.parametrize("adversary", [{"name": "gst", "params": {"gst": 5}}, {"name": "drops", "params": {"seed": 3}}])
def test_outcome_changed_under_a_network_adversary(adversary):
    scenario = Scenario.make(4, byzantine={3: "silent"}, network={"timeouts": "always", "lossy": True}, adversary=adversary)
    assert_outcome_says_what_changed(scenario.model(), seed=7)
