"""A new safety property that says neither what it reads nor how to check it incrementally is
evaluated in full by every consumer: the fuzz/Twins judge, Twins, the model checker (object and
packed states, whose shortcuts must not skip it) and the swarm's monitor."""

from __future__ import annotations

import pytest

from adversaries.fastcheck import Judge
from adversaries.scenario import Scenario
from adversaries.twins import TwinsSpace, execute
from hotstuff_spec.properties import SAFETY, Property
from hotstuff_spec.system import Drop
from model_check.checking import check_hotstuff
from model_check.hotstuff import Bounds
from swarm.consensus import LIVE_PROPERTIES, ConsensusEngine, swarm_scenario


def nobody_signs(model, state):
    return f"{len(state.signatures)} signatures" if state.signatures else None


def nothing_is_dropped(model, before, after):
    """Fails on exactly the steps that change no node: a transition shortcut per node would miss it."""
    return "a message was dropped" if before.nodes == after.nodes and len(after.in_flight) < len(before.in_flight) else None


NOBODY_SIGNS = Property("NobodySigns", "always", nobody_signs, "false on purpose: a vote is a signature")
NOTHING_IS_DROPPED = Property("NothingIsDropped", "always", nothing_is_dropped, "false on purpose", over="transition")


def test_the_judge_checks_a_property_without_an_incremental_check_on_every_step():
    model = Scenario.make(4, network={"lossy": True}).model()
    judge = Judge(model, SAFETY + (NOBODY_SIGNS, NOTHING_IS_DROPPED))
    state = model.initial_state()
    drop = next(e for e in model.enabled_events(state) if isinstance(e, Drop))
    after, outcome = model.apply(state, drop)
    assert judge.step(state, after, outcome) == ("NothingIsDropped", "a message was dropped")
    judge, steps = Judge(model, SAFETY + (NOBODY_SIGNS,)), 0
    while not state.signatures:
        event = next(e for e in model.enabled_events(state) if not isinstance(e, Drop))
        after, outcome = model.apply(state, event)
        found, state, steps = judge.step(state, after, outcome), after, steps + 1
        assert (found is None) == (not state.signatures)
    assert found[0] == "NobodySigns" and steps < 10


def test_twins_report_the_new_property():
    space = TwinsSpace(4, 1, 2)
    scenario = next(iter(space.enumerate_classes(2)))
    assert execute(space, scenario, properties=SAFETY + (NOBODY_SIGNS,)).safety == "NobodySigns"


@pytest.mark.parametrize("packed", [True, False], ids=["packed", "objects"])
def test_the_model_checker_reports_the_new_properties(packed):
    signs = check_hotstuff(Scenario.make(4), Bounds(max_view=1), properties=SAFETY + (NOBODY_SIGNS,), packed=packed)
    assert signs.violation.property.name == "NobodySigns" and len(signs.violation.trace) == 1
    lossy = Scenario.make(4, network={"lossy": True})
    drops = check_hotstuff(lossy, Bounds(max_view=1), properties=SAFETY + (NOTHING_IS_DROPPED,), packed=packed)
    assert drops.violation.property.name == "NothingIsDropped" and len(drops.violation.trace) == 1


def test_the_swarm_monitor_reports_the_new_property():
    engine = ConsensusEngine(swarm_scenario(4, 1, {}), live_properties=LIVE_PROPERTIES + (NOBODY_SIGNS,))
    engine.submit("x")
    for _ in range(3):
        engine.run_round([0, 0, 0, 0])
    assert engine.violation is not None and engine.violation[0] == "NobodySigns"
    assert engine.state.signatures and engine.violation[2] < engine.steps
