"""Packed states explore exactly the object model: same states, transitions, verdicts, outcomes."""

import pytest

from adversaries.scenario import Scenario
from hotstuff_spec.properties import EVERY_HONEST_COMMITS, SAFETY, SOME_BLOCK_COMMITTED
from model_check.checking import check_hotstuff
from model_check.corpus import CORPUS
from model_check.engine import check
from model_check.hotstuff import Bounds, HotStuffModel, liveness_scenario
from model_check.packed import PackedHotStuffModel, packable, packed_twin_symmetry
from model_check.reductions import twin_symmetry


def committed_views(system, state):
    return tuple(tuple(b.view for b in state.nodes[i].committed) for i in system.honest_nodes)


SILENT = Scenario.make(4, byzantine={3: "silent"})
DROPS_AND_DELAYS = Scenario.make(4, byzantine={3: "silent"}, network={"lossy": True, "timeouts": "always"}, adversary={
    "name": "faulty", "params": {"drop_rate": 0.3, "delay_rate": 0.4, "seed": 5, "gst": 3, "partitions": [[0, 0, 1, 1]]}})
CASES = {
    "honest-v1": (Scenario.make(4), Bounds(max_view=1)),
    "silent-v2": (SILENT, Bounds(max_view=2)),
    "twin-v1": (Scenario.make(4, twins=(3,)), Bounds(max_view=1)),
    "equivocator-sync-v2": (Scenario.make(4, byzantine={1: "equivocating-leader"}, network={"timeouts": "never"}), Bounds(max_view=2)),
    "lossy-v1": (Scenario.make(4, byzantine={3: "silent"}, network={"lossy": True}), Bounds(max_view=1)),
    "duplicating-v1": (Scenario.make(4, network={"duplicating": True}), Bounds(max_view=1, max_in_flight=12)),
    "always-timeouts-v1": (Scenario.make(4, network={"timeouts": "always"}), Bounds(max_view=1)),
    "workload-v1": (Scenario.make(4, workload=("a", "b")), Bounds(max_view=1)),
    "quorum-2f": (Scenario.make(4, rules="quorum-2f"), Bounds(max_view=1)),
    "twin-votes-per-node": (Scenario.make(4, rules="twin-votes-per-node", twins=(3,)), Bounds(max_view=1)),
    "gst-liveness-h8": (liveness_scenario(SILENT, 8), Bounds(max_view=9)),
    "gst-2-lossy": (liveness_scenario(Scenario.make(4, byzantine={3: "silent"}, network={"lossy": True}), 3, gst=2), Bounds(max_view=4)),
    # FaultyNetwork, whose verdicts packed states remember: #249's Twins schedule (partitions, timers), and drops and delays
    "twins-schedule-v2": (CORPUS["commit-no-consecutive-check"].scenario, Bounds(max_view=2)),
    "drops-delays-v2": (DROPS_AND_DELAYS, Bounds(max_view=2)),
}


def explore(model, canonical=None):
    result = check(model, canonical=canonical, stop_at_first=False,
                   observe=lambda s: committed_views(model.system, s if isinstance(model, HotStuffModel) else model.decode(s)))
    return result


@pytest.mark.parametrize("name", sorted(CASES))
def test_packed_and_object_models_agree(name):
    scenario, bounds = CASES[name]
    full, packed = explore(HotStuffModel(scenario, bounds)), explore(PackedHotStuffModel(scenario, bounds))
    assert (packed.distinct_states, packed.transitions, packed.boundary_states, packed.max_depth) == (
        full.distinct_states, full.transitions, full.boundary_states, full.max_depth)
    assert sorted(v.property.name for v in packed.violations) == sorted(v.property.name for v in full.violations)
    assert sorted(map(len, (v.trace for v in packed.violations))) == sorted(map(len, (v.trace for v in full.violations)))
    assert packed.outcomes == full.outcomes
    assert {k: None if t is None else len(t) for k, t in packed.witnesses.items()} == {
        k: None if t is None else len(t) for k, t in full.witnesses.items()}


@pytest.mark.parametrize("name", ["twins-schedule-v2", "drops-delays-v2"])
def test_remembered_network_verdicts_are_the_spec_enabled_events(name):
    """Every reached state's actions, with the FaultyNetwork's verdicts remembered per views and
    messages, are the spec's enabled events of the decoded state (the adversary asked directly)."""
    scenario, bounds = CASES[name]
    model = PackedHotStuffModel(scenario, bounds)
    states = check(model, observe=lambda state: state).outcomes
    assert len(states) > 500
    for state in states:
        actions = [model.decode_action(a) for a in model.actions(state)]
        expected = model.system.enabled_events(model.decode(state))
        assert len(actions) == len(expected) and set(actions) == set(expected)


def test_decoded_trace_replays_on_the_spec():
    scenario, bounds = CASES["twin-votes-per-node"]
    model = PackedHotStuffModel(scenario, bounds)
    (violation, *_) = check(model).violations
    trace = model.decode_trace(violation.trace)
    system = scenario.model()
    state = system.initial_state()
    assert trace.states[0] == state
    for action, expected in zip(trace.actions, trace.states[1:]):
        state = system.apply(state, action)[0]
        assert state == expected


def test_numbering_is_the_same_every_run():
    scenario, bounds = CASES["silent-v2"]
    runs = []
    for _ in range(2):
        model = PackedHotStuffModel(scenario, bounds)
        result = check(model, record_graph=True)
        runs.append((result.distinct_states, sorted(result.graph.edges(keys=False))[:500], len(model.envelope_table)))
    assert runs[0] == runs[1]


def test_liveness_verdicts_agree():
    for rules, expected in (("hotstuff", True), ("no-timeout-view-change", False), ("never-update-qc-high", False)):
        scenario = liveness_scenario(Scenario.make(4, rules=rules, byzantine={0 if rules == "no-timeout-view-change" else 3: "silent"}), 8)
        reports = [check_hotstuff(scenario, Bounds(max_view=9), liveness=True, packed=p) for p in (True, False)]
        assert [r.ok for r in reports] == [expected, expected]
        assert reports[0].result.distinct_states == reports[1].result.distinct_states
        if not expected:
            assert len(reports[0].violation.trace) == len(reports[1].violation.trace)
            assert reports[0].violation.trace.lasso_start == reports[1].violation.trace.lasso_start
            assert reports[0].schedule.events == reports[1].schedule.events or len(reports[0].schedule.events) == len(
                reports[1].schedule.events)


def test_packed_symmetry_keeps_verdicts_and_outcomes():
    for rules in ("hotstuff", "vote-twice", "commit-two-chain", "no-lock-check"):
        scenario = Scenario.make(4, rules=rules, twins=(3,))
        bounds = Bounds(max_view=1)
        model = PackedHotStuffModel(scenario, bounds)
        full = explore(model)
        reduced_model = PackedHotStuffModel(scenario, bounds)
        reduced = explore(reduced_model, packed_twin_symmetry(reduced_model))
        assert reduced.distinct_states < full.distinct_states
        assert reduced.pruned["symmetric"] > 0
        assert sorted({v.property.name for v in reduced.violations}) == sorted({v.property.name for v in full.violations})
        assert reduced.outcomes == full.outcomes
        objects = HotStuffModel(scenario, bounds)
        assert explore(objects, twin_symmetry(objects.system, objects.intern)).outcomes == full.outcomes


def test_check_hotstuff_reports_spec_objects_and_falls_back_for_fifo():
    report = check_hotstuff(Scenario.make(4, rules="quorum-2f"), Bounds(max_view=1))
    assert report.violation.property.name == "QuorumIntegrity"
    assert type(report.violation.trace.states[0]).__name__ == "SystemState"
    assert len(report.schedule.events) == 4
    fifo = Scenario.make(4, network={"ordered": True})
    assert not packable(fifo)
    with pytest.raises(ValueError, match="FIFO"):
        PackedHotStuffModel(fifo, Bounds(max_view=1))
    assert check_hotstuff(fifo, Bounds(max_view=1)).ok


def test_shortcuts_agree_with_each_property():
    """all_hold_in / all_hold_on_step never say "holds" where a property fails."""
    scenario, bounds = CASES["twin-votes-per-node"]
    model = PackedHotStuffModel(scenario, bounds, properties=SAFETY + (SOME_BLOCK_COMMITTED, EVERY_HONEST_COMMITS))
    state_props = [p for p in model.properties() if p.expectation == "always" and p.over == "state"]
    step_props = [p for p in model.properties() if p.expectation == "always" and p.over == "transition"]
    frontier, seen, checked = [model.initial_states()[0]], set(), 0
    while frontier and checked < 3000:
        state = frontier.pop()
        if state in seen:
            continue
        seen.add(state)
        assert model.all_hold_in(state) == all(p.condition(state) for p in state_props)
        for action in model.actions(state):
            after, change = model.successor(state, action)
            assert after == model.next_state(state, action)
            checked += 1
            if model.all_hold_on_step(state, after, change):
                assert all(p.condition(state, after) for p in step_props)
            frontier.append(after)
    assert checked >= 400


def test_a_bounded_admission_memo_explores_the_same_states():
    """Forgetting the remembered network verdicts (the memo's bound, here tiny, as a partition's
    share of it is smaller) changes nothing."""
    from model_check.packed import ADMISSION_MEMO

    scenario, bounds = CASES["twins-schedule-v2"]
    full = check(PackedHotStuffModel(scenario, bounds), stop_at_first=False)
    forgetful_model = PackedHotStuffModel(scenario, bounds)
    forgetful_model.share_memos(ADMISSION_MEMO // 16)
    assert forgetful_model.admission_memo == 16
    forgetful = check(forgetful_model, stop_at_first=False)
    assert (forgetful.distinct_states, forgetful.transitions) == (full.distinct_states, full.transitions) == (3535, 8166)
