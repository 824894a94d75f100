"""Network adversaries: partitions cut, drops and delays happen only before GST."""

from __future__ import annotations

import random

import adversaries  # noqa: F401
from adversaries.network import FaultyNetwork, message_view
from adversaries.registry import NETWORK_ADVERSARIES, make_network_adversary
from adversaries.scenario import Scenario
from hotstuff_spec import Deliver, Drop, FireTimeout
from hotstuff_spec.runner import run


def _model(params: dict, **fields):
    return Scenario.make(4, network={"lossy": True, "timeouts": "always"}, adversary={"name": "faulty", "params": params},
                         workload=("a", "b"), **fields).model()


def test_registered():
    assert {"faulty", "partitions", "drops", "delays", "gst"} <= set(NETWORK_ADVERSARIES)
    assert make_network_adversary("partitions", {"partitions": [[[0, 1], [2, 3]]]}).partitions == ((0, 0, 1, 1),)
    assert FaultyNetwork(partitions=[[0, 0, 1, 1], None]).gst == 3


def _walk(model, seed: int, steps: int = 400):
    rng = random.Random(seed)
    return run(model, lambda m, s, events: events[rng.randrange(len(events))], max_steps=steps)


def test_a_partition_cuts_only_links_between_its_blocks_and_only_in_its_view():
    network = FaultyNetwork(partitions=[[[0, 1], [2, 3]], None])
    assert network.cuts(1, 0, 2) and network.cuts(1, 3, 1)
    assert not network.cuts(1, 0, 1) and not network.cuts(1, 3, 2)
    assert not any(network.cuts(view, 0, 2) for view in (0, 2, 3))  # before, unpartitioned, past the list


def test_partition_cuts_messages_of_its_view_only():
    model = _model({"partitions": [[0, 0, 1, 1], [0, 0, 1, 1]], "gst": 3})
    for seed in range(5):
        trace = _walk(model, seed)
        for event in trace.events:
            if isinstance(event, Deliver):
                e = event.envelope
                view = message_view(e.message)
                if view in (1, 2):
                    assert (e.src < 2) == (e.dst < 2)
            if isinstance(event, Drop):
                e = event.envelope
                assert message_view(e.message) < 3 and (e.src < 2) != (e.dst < 2)


def test_drops_only_before_gst_and_timeouts_only_when_idle_after():
    model = _model({"drop_rate": 0.5, "seed": 3, "gst": 4, "early_timeouts": True})
    adversary = model.adversary
    dropped = 0
    for seed in range(5):
        trace = _walk(model, seed)
        state = trace.initial
        for event in trace.events:
            if isinstance(event, Drop):
                dropped += 1
                assert message_view(event.envelope.message) < 4
            if isinstance(event, FireTimeout) and adversary._after_gst(model, state):
                assert not any(e.dst == event.node and adversary._deliverable(model, state, e) for e in state.in_flight)
            state, _ = model.apply(state, event)
        assert trace.violation is None
    assert dropped > 0


def test_delayed_messages_arrive_after_the_receiver_left_their_view():
    model = _model({"delay_rate": 1.0, "seed": 1, "gst": 3})
    trace = _walk(model, 0)
    state = trace.initial
    for event in trace.events:
        if isinstance(event, Deliver):
            view = message_view(event.envelope.message)
            if view < 3:
                assert model.behaviours[event.envelope.dst].timer_view(state.nodes[event.envelope.dst]) > view
        state, _ = model.apply(state, event)


def test_scenario_json_round_trip_keeps_the_adversary():
    scenario = Scenario.make(4, network={"lossy": True, "timeouts": "always"},
                             adversary={"name": "faulty", "params": {"partitions": [[0, 1, 1, 0]], "drop_rate": 0.25, "seed": 9}})
    again = Scenario.from_json(scenario.to_json())
    assert again.model().adversary == scenario.model().adversary


def test_only_the_listed_timers_fire_before_gst():
    allowed = {(0, 1), (1, 1), (2, 2)}
    model = _model({"partitions": [[0, 0, 1, 1], [0, 1, 1, 1]], "timers": sorted(allowed), "early_timeouts": True})
    fired = set()
    for seed in range(8):
        trace = _walk(model, seed)
        state = trace.initial
        for event in trace.events:
            if isinstance(event, FireTimeout) and not model.adversary._after_gst(model, state):
                fired.add((event.node, model.behaviours[event.node].timer_view(state.nodes[event.node])))
            state, _ = model.apply(state, event)
    assert fired and fired <= allowed
