"""Byzantine strategies plug into SystemModel unchanged, never forge, and expose the mutants."""

from __future__ import annotations

import random

import pytest

from adversaries.registry import BEHAVIOURS, make_behaviour
from adversaries.scenario import Scenario
from adversaries.strategies import STRATEGIES, ByzState, EquivocatingLeader
from hotstuff_spec import Proposal, Send
from hotstuff_spec.runner import run

WORKLOAD = tuple(f"c{i}" for i in range(6))


def _run(strategy: str, rules: str = "hotstuff", views: int = 12, params: dict | None = None):
    scenario = Scenario.make(4, rules=rules, byzantine={0: (strategy, params or {})}, workload=WORKLOAD)
    model = scenario.model()
    trace = run(model, max_steps=800, until=lambda s: min(s.nodes[i].view for i in model.honest_nodes) > views)
    return model, trace


def test_every_strategy_is_registered_by_name():
    for name, cls in STRATEGIES.items():
        assert BEHAVIOURS[name] is cls
        behaviour = make_behaviour(name)
        assert behaviour.name == name and behaviour.honest is False
        hash(behaviour)  # a value: hashable


@pytest.mark.parametrize("strategy", sorted(STRATEGIES))
def test_unmutated_spec_survives_each_strategy_synchronously(strategy):
    model, trace = _run(strategy)
    assert trace.violation is None
    assert all(trace.final.nodes[i].committed for i in model.honest_nodes)
    assert all(isinstance(s, ByzState) for s in trace.final.nodes[:1])


def test_equivocating_leader_sends_conflicting_proposals():
    model, trace = _run("equivocating-leader", views=6)
    for outcome in trace.outcomes:
        if outcome.node == 0:
            sent = {e.message.block for e in outcome.effects if isinstance(e, Send) and isinstance(e.message, Proposal)}
            if len(sent) == 2:
                a, b = sorted(sent, key=lambda blk: blk.id)
                assert a.view == b.view and a != b
                return
    pytest.fail("the equivocating leader never equivocated")


def test_equivocating_leader_breaks_no_lock_check_deterministically():
    model, trace = _run("equivocating-leader", rules="no-lock-check")
    assert trace.violation is not None and trace.violation[0].name == "Agreement"
    assert len(trace.events) == 62


def test_split_param_from_json_list_is_normalised():
    assert EquivocatingLeader(split=[2, 3]).split == (2, 3)
    assert EquivocatingLeader(split=[2, 3]) == EquivocatingLeader(split=(2, 3))


@pytest.mark.parametrize("strategy", sorted(STRATEGIES))
def test_random_walks_with_each_strategy_never_forge(strategy):
    """check_unforged raises Forgery if a strategy ever sends a signature it does not own: random
    interleavings (with drops and timeouts at any time) must never trigger it."""
    for seed in range(6):
        scenario = Scenario.make(4, byzantine={1: strategy}, workload=WORKLOAD,
                                 network={"lossy": True, "timeouts": "always"})
        model = scenario.model()
        rng = random.Random(seed)
        run(model, lambda m, s, events, rng=rng: events[rng.randrange(len(events))], max_steps=300)
