"""Partial-order reduction (dead deliveries first) is sound: the reduced search reaches exactly the
same node states and signature ledgers as the full one, hence the same verdicts and outcomes."""

import itertools

import pytest

from adversaries.gst import MONOTONE_LOCK, MONOTONE_QC_HIGH
from adversaries.mutants import MUTANTS, rules_named
from adversaries.scenario import Scenario, replay
from model_check.checking import check_hotstuff
from model_check.engine import check
from model_check.hotstuff import Bounds, liveness_scenario
from model_check.packed import PackedHotStuffModel
from model_check.por import dead_delivery_reduction


def node_states_and_ledger(model):
    k = model.k
    return lambda s: (tuple(model.node_table.objects[n] for n in s[:k]), model.signature_table.objects[s[k + 1]])


def explore(scenario, bounds, por: bool):
    model = PackedHotStuffModel(scenario, bounds)
    reduction = dead_delivery_reduction(model) if por else None
    result = check(model, reduction=reduction, observe=node_states_and_ledger(model), stop_at_first=False)
    return result, sorted({v.property.name for v in result.violations})


SILENT = Scenario.make(4, byzantine={3: "silent"})
PINNED = {  # full -> reduced distinct states
    "honest-v1": (Scenario.make(4), Bounds(max_view=1), 222, 222),  # nothing is dead before the bound
    "silent-v2": (SILENT, Bounds(max_view=2), 11050, 1141),
    "lossy-silent-v1": (Scenario.make(4, byzantine={3: "silent"}, network={"lossy": True}), Bounds(max_view=1), 740, 371),
    "equivocator-sync-v3": (Scenario.make(4, byzantine={1: "equivocating-leader"}, network={"timeouts": "never"}),
                            Bounds(max_view=3), 22531, 9996),
    "gst-2-lossy": (liveness_scenario(Scenario.make(4, byzantine={3: "silent"}, network={"lossy": True}), 3, gst=2),
                    Bounds(max_view=3), 4126, 1179),
    "always-timeouts-v1": (Scenario.make(4, network={"timeouts": "always"}), Bounds(max_view=1), 368, 368),
}


@pytest.mark.parametrize("name", sorted(PINNED))
def test_reduction_reaches_the_same_node_states(name):
    scenario, bounds, full_count, reduced_count = PINNED[name]
    full, full_verdicts = explore(scenario, bounds, por=False)
    reduced, reduced_verdicts = explore(scenario, bounds, por=True)
    assert (full.distinct_states, reduced.distinct_states) == (full_count, reduced_count)
    assert reduced.outcomes == full.outcomes
    assert reduced_verdicts == full_verdicts
    assert reduced.pruned["actions"] > 0 or full_count == reduced_count


@pytest.mark.parametrize("name", sorted(MUTANTS))
def test_reduction_keeps_every_mutant_verdict(name):
    for scenario, bounds in ((Scenario.make(4, rules=name, byzantine={3: "silent"}), Bounds(max_view=2)),
                             (Scenario.make(4, rules=name, twins=(3,), network={"timeouts": "never"}), Bounds(max_view=1))):
        full, full_verdicts = explore(scenario, bounds, por=False)
        reduced, reduced_verdicts = explore(scenario, bounds, por=True)
        assert reduced_verdicts == full_verdicts
        assert reduced.outcomes == full.outcomes
        assert reduced.distinct_states <= full.distinct_states


def test_a_reduced_counterexample_replays_on_the_spec():
    scenario = Scenario.make(4, rules="quorum-2f", byzantine={3: "silent"})
    report = check_hotstuff(scenario, Bounds(max_view=2), por=True)
    assert report.violation.property.name == "QuorumIntegrity"
    assert report.result.pruned["actions"] > 0
    assert replay(report.schedule).violated == "QuorumIntegrity"


def test_reduction_is_refused_or_off_where_it_is_not_shown_sound():
    with pytest.raises(ValueError, match="safety verdicts only"):
        check_hotstuff(liveness_scenario(SILENT, 8), Bounds(max_view=9), liveness=True, por=True)
    duplicating = PackedHotStuffModel(Scenario.make(4, network={"duplicating": True}), Bounds(max_view=1))
    assert dead_delivery_reduction(duplicating) is None
    byzantine_only = PackedHotStuffModel(Scenario.make(4, byzantine={1: "equivocating-leader"}, twins=(1,)), Bounds(max_view=1))
    assert dead_delivery_reduction(byzantine_only) is not None  # honest receivers are still reduced


TWINS_PARTITIONS = {  # a Twins-style partition schedule, the timers a directed scenario allows
    "partitions": [[0, 0, 0, 1, 1], [0, 1, 1, 1, 1]],
    "timers": [[1, 1], [2, 1], [3, 1], [4, 1], [0, 2], [1, 2], [3, 2]],
}


@pytest.mark.parametrize("rules", ["hotstuff", "commit-no-consecutive-check", "no-lock-check"])
def test_reduction_under_partitions_reaches_the_same_node_states(rules):
    scenario = Scenario.make(4, rules=rules, twins=(0,), leaders=(1, 0, 2, 3), network={"timeouts": "always"},
                             adversary={"name": "faulty", "params": TWINS_PARTITIONS})
    full, full_verdicts = explore(scenario, Bounds(max_view=2, max_states=200_000), por=False)
    reduced, reduced_verdicts = explore(scenario, Bounds(max_view=2), por=True)
    assert full.complete
    assert reduced.outcomes == full.outcomes and reduced_verdicts == full_verdicts
    assert reduced.distinct_states < full.distinct_states


def _reachable_qcs_and_blocks():
    """QCs and blocks from an explored state space with forks (an equivocating leader)."""
    model = PackedHotStuffModel(Scenario.make(4, byzantine={1: "equivocating-leader"}, network={"timeouts": "never"}),
                                Bounds(max_view=3))
    check(model)
    qcs, blocks = set(), set()
    for replica in model.node_table.objects:
        if hasattr(replica, "qc_high"):
            qcs.add(replica.qc_high)
            blocks.add(replica.locked)
            blocks.update(replica.committed)
            blocks.update(replica.qc_high.block.ancestors())
    return sorted(qcs, key=lambda q: (q.view, q.block.id)), sorted(blocks, key=lambda b: (b.view, b.id))


def test_registered_qc_and_lock_functions_never_go_back():
    """The shape por.py relies on: f(current, qc) keeps current exactly when what qc offers is no
    higher, and otherwise returns something higher; so a no-op now stays a no-op as current grows."""
    qcs, blocks = _reachable_qcs_and_blocks()
    assert len(qcs) >= 4 and len(blocks) >= 4
    for update in MONOTONE_QC_HIGH:
        for current, candidate in itertools.product(qcs, qcs):
            after = update(current, candidate)
            assert after.view >= current.view
            if after == current:  # a no-op now: still one for any higher current
                assert all(update(higher, candidate) == higher for higher in qcs if higher.view >= current.view)
    for lock in MONOTONE_LOCK:
        for current, qc in itertools.product(blocks, qcs):
            after = lock(current, qc)
            assert after.view >= current.view
            if after == current:
                assert all(lock(higher, qc) == higher for higher in blocks if higher.view >= current.view)


def test_every_mutant_keeps_registered_qc_and_lock_functions():
    """A mutant with a new qc_high or lock function would silently get the weaker reduction; this
    makes adding one a decision (register it in adversaries/gst.py if it never goes back)."""
    for name in MUTANTS:
        rules = rules_named(name)
        assert rules.update_qc_high in MONOTONE_QC_HIGH and rules.lock_update in MONOTONE_LOCK, name
