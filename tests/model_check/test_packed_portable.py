"""HotStuff's partitioned search (shared numbering): the one-process numbering, counts, verdicts and traces, with 1 and 2 workers."""

from dataclasses import replace

import pytest

from adversaries.scenario import Scenario, replay
from model_check.checking import CheckOptionsError, check_hotstuff
from model_check.corpus import CORPUS
from model_check.engine import check
from model_check.hotstuff import Bounds
from model_check.packed import PackedHotStuffModel
from model_check.packed_portable import REFERENCE, TABLES, SharedNumberingModel
from model_check.parallel import InProcess, parallel_check
from model_check.por import dead_delivery_reduction

SILENT = Scenario.make(4, byzantine={3: "silent"})
EQUIVOCATOR_SYNC = Scenario.make(4, byzantine={1: "equivocating-leader"}, network={"timeouts": "never"})
# pinned elsewhere: tests/model_check/test_por.py (distinct states) and model_check/corpus.py (counterexample lengths)
PINNED = {
    "silent-v2": (SILENT, Bounds(max_view=2), False, 11050, None),
    "silent-v2-por": (SILENT, Bounds(max_view=2), True, 1141, None),
    "equivocator-sync-v3-por": (EQUIVOCATOR_SYNC, Bounds(max_view=3), True, 9996, None),
    "quorum-2f": (CORPUS["quorum-2f"].scenario, CORPUS["quorum-2f"].bounds, False, None, ("QuorumIntegrity", 4)),
    "twin-votes-per-node": (CORPUS["twin-votes-per-node"].scenario, CORPUS["twin-votes-per-node"].bounds, False, None,
                            ("QuorumIntegrity", 6)),
}


def figures(report) -> tuple:
    result, violation = report.result, report.violation
    return (result.distinct_states, result.transitions, result.boundary_states, result.max_depth, result.complete,
            result.stopped, dict(result.pruned), {name: None if t is None else len(t) for name, t in result.witnesses.items()},
            None if violation is None else (violation.property.name, violation.reason, len(violation.trace),
                                            list(violation.trace.actions), list(violation.trace.states)))


@pytest.mark.parametrize("fingerprint", ["exact", "64"])
@pytest.mark.parametrize("name", sorted(PINNED))
def test_two_workers_give_the_one_process_result(name, fingerprint):
    scenario, bounds, por, distinct, violated = PINNED[name]
    one = check_hotstuff(scenario, bounds, por=por, fingerprint=fingerprint)
    two = check_hotstuff(scenario, bounds, por=por, fingerprint=fingerprint, workers=2)
    assert figures(two) == figures(one)
    if distinct is not None:
        assert two.result.distinct_states == distinct and two.violation is None
    else:
        assert (two.violation.property.name, len(two.violation.trace)) == violated
        assert replay(two.schedule).violated == violated[0]  # the trace is a real run


def test_a_twin_behind_a_faulty_network_gives_the_one_process_result():
    """#249's scenario (a twin, the faulty network's partitions and timers, timeouts at any time) at a small view bound."""
    entry = CORPUS["commit-no-consecutive-check"]
    bounds = replace(entry.bounds, max_view=3)
    one = check_hotstuff(entry.scenario, bounds, por=True, fingerprint="64")
    two = check_hotstuff(entry.scenario, bounds, por=True, fingerprint="64", workers=2)
    assert figures(two) == figures(one) and one.result.distinct_states > 1000


def test_the_shared_numbering_is_the_one_process_numbering():
    """Every part (node state, envelope, signature set, ...) gets the number the one-process search gives it."""
    scenario, bounds = EQUIVOCATOR_SYNC, Bounds(max_view=3)
    serial = PackedHotStuffModel(scenario, bounds)
    expected = check(serial, reduction=dead_delivery_reduction(serial, monotone=True), quiet=True)
    arguments = (scenario, bounds, None, True, True)
    coordinator = SharedNumberingModel(*arguments)
    result = parallel_check(REFERENCE, 3, model=coordinator, arguments=arguments, transport=InProcess)
    assert (result.distinct_states, result.transitions) == (expected.distinct_states, expected.transitions)
    for table, (objects, _) in zip(TABLES, coordinator.shared):
        assert objects == getattr(serial, table).objects, table


def test_what_the_partitioned_search_cannot_do_is_refused():
    with pytest.raises(CheckOptionsError, match="--workers runs the BFS safety check"):
        check_hotstuff(SILENT, Bounds(max_view=1), symmetry=True, workers=2)
    with pytest.raises(CheckOptionsError, match="--workers runs the BFS safety check"):
        check_hotstuff(SILENT, Bounds(max_view=1), liveness=True, workers=2)


def test_states_that_share_their_node_states_share_a_partition():
    """The partitions split the states by their node states (the key of the property and network
    verdicts each worker remembers), evenly, and give the one-process result."""
    arguments = (SILENT, Bounds(max_view=2), None, False, False)
    coordinator = SharedNumberingModel(*arguments)
    partitions = []

    class Kept(InProcess):
        def close(self, abort: bool = False) -> None:
            partitions.extend(self.partitions)
            super().close(abort)

    result = parallel_check(REFERENCE, 2, model=coordinator, arguments=arguments, transport=Kept)
    assert result.distinct_states == PINNED["silent-v2"][3]
    nodes = [{state[:coordinator.k] for state in partition.ids} for partition in partitions]
    assert not nodes[0] & nodes[1]
    sizes = [len(partition.ids) for partition in partitions]
    assert sum(sizes) == result.distinct_states and min(sizes) > 0.4 * sum(sizes)
