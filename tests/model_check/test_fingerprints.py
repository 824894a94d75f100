"""Fingerprint mode: the store, the hash, TLC's estimates, and the same results as exact mode on every pinned configuration."""

import random

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from adversaries.scenario import Scenario
from examples.two_phase_commit import TwoPhaseCommit
from model_check.engine import DEADLOCK, FingerprintBFS, Property, check
from model_check.fingerprints import (
    FingerprintSet,
    actual_collision_probability,
    fingerprint_of,
    merge_into,
    optimistic_collision_probability,
    store_of,
)
from model_check.hotstuff import Bounds
from model_check.packed import PackedHotStuffModel, packed_twin_symmetry
from model_check.por import dead_delivery_reduction


def outcome(result) -> tuple:
    """Everything a search reports but its timing and collision estimate."""
    return (result.distinct_states, result.transitions, result.generated, result.boundary_states, result.max_depth,
            result.complete, result.stopped, result.ok, dict(result.pruned), result.queue,
            [(v.property.name, v.reason, v.trace.states, v.trace.actions) for v in result.violations],
            {name: None if t is None else (t.states, t.actions) for name, t in result.witnesses.items()})


# ----------------------------------------------------------------------------- the store and the hash

def test_the_store_answers_as_a_python_set_across_merges():
    rng = random.Random(15)
    store, reference = FingerprintSet(), set()
    for _ in range(200):
        batch = np.unique(np.array([rng.randrange(50_000) for _ in range(rng.randrange(1, 400))], dtype=np.uint64))
        fresh = store.absent(batch)
        assert fresh.tolist() == [int(v) not in reference for v in batch]
        store.add(batch[fresh])
        reference.update(int(v) for v in batch)
        assert len(store) == len(reference)
    assert len(store.runs) <= 8  # merged as they grow
    assert store.compact().tolist() == sorted(reference) and store.nbytes == 8 * len(reference)
    assert min(reference) in store and next(v for v in range(50_001) if v not in reference) not in store


@given(st.sets(st.integers(0, 10_000), max_size=60), st.sets(st.integers(0, 10_000), max_size=60), st.integers(1, 7))
def test_a_merge_in_place_a_block_at_a_time_is_the_sorted_union(stored, new, block):
    new -= stored
    merged = np.array(sorted(stored), dtype=np.uint64)
    size = merged.size
    merged.resize(size + len(new), refcheck=False)
    merge_into(merged, size, np.array(sorted(new), dtype=np.uint64), block=block)
    assert merged.tolist() == sorted(stored | new)


def test_the_smallest_gap_is_found_across_chunks():
    values = list(range(0, 10_000, 10)) + [5_001]  # one gap of 1 (5,000 to 5,001), wherever the chunks end
    store = store_of(values)
    assert [actual_collision_probability(store, chunk=chunk) for chunk in (1, 7, 10_000)] == [1.0] * 3
    assert actual_collision_probability(store_of(range(0, 100, 10)), chunk=3) == 1 / 10


def test_ints_do_not_collide_where_pythons_hash_does():
    assert hash(2**61) == hash(1)  # Python's int hash is modulo 2**61 - 1: packed bit fields would collide
    assert fingerprint_of(2**61) != fingerprint_of(1)
    packed = [1 << shift for shift in range(200)] + [(1 << shift) + 1 for shift in range(200)]
    assert len({fingerprint_of(value) for value in packed}) == len(set(packed))


def test_tlc_collision_estimates():
    assert optimistic_collision_probability(10**6, 5 * 10**6) == pytest.approx(10**6 * 4 * 10**6 / 2**64)
    store = store_of([100, 350, 1000, 2**63])
    assert actual_collision_probability(store) == 1 / 250  # 1 / the smallest gap
    assert actual_collision_probability(store_of([7])) is None


# ----------------------------------------------------------------------------- same results as exact mode

BOUNDS = [{}, {"max_depth": 3}, {"max_states": 50}, {"stop_at_first": False}, {"stop_at_first": False, "max_states": 300},
          {"deadlock": True}, {"deadlock": True, "stop_at_first": False}]


@pytest.mark.parametrize("bounds", BOUNDS, ids=[str(b) for b in BOUNDS])
@pytest.mark.parametrize("broken", [False, True])
def test_two_phase_commit_is_the_same_in_both_modes(bounds, broken):
    for managers in (2, 3):
        model = TwoPhaseCommit(managers, commit_on_first_prepared=broken)
        exact, fingerprinted = check(model, **bounds), check(model, fingerprint="64", **bounds)
        assert outcome(fingerprinted) == outcome(exact)
        assert fingerprinted.fingerprint == "64" and exact.collision_probability is None
        assert set(fingerprinted.collision_probability) == {"optimistic", "actual_fingerprints"}


@pytest.mark.parametrize("strategy", ["bfs", "dfs"])
def test_two_phase_commit_pinned_counts_in_both_modes(strategy):
    for mode in ("exact", "64"):
        figures = {n: (r.distinct_states, r.transitions) for n in (1, 2, 3, 4)
                   for r in [check(TwoPhaseCommit(n), strategy=strategy, fingerprint=mode)]}
        assert figures == {1: (12, 14), 2: (56, 105), 3: (288, 761), 4: (1568, 5377)}


# The pinned configurations of tests/model_check/test_hotstuff_model.py: (distinct, transitions, at the bound).
PINNED = {
    "n4-views1": (Scenario.make(4), Bounds(max_view=1), (222, 350, 150)),
    "n4-silent3-views1": (Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=1), (128, 208, 76)),
    "n4-silent3-views2": (Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=2), (11050, 29965, 5220)),
    "n4-twin3-views1": (Scenario.make(4, twins=(3,)), Bounds(max_view=1), (764, 1270, 560)),
    "n4-equivocator1-sync-views2": (Scenario.make(4, byzantine={1: "equivocating-leader"}, network={"timeouts": "never"}),
                                    Bounds(max_view=2), (4075, None, None)),
    "n4-silent3-views2-inflight4": (Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=2, max_in_flight=4),
                                    (1940, 3399, 1135)),
}


@pytest.mark.parametrize("name", sorted(PINNED))
def test_hotstuff_pinned_counts_in_both_modes(name):
    scenario, bounds, (states, transitions, boundary) = PINNED[name]
    results = {mode: check(PackedHotStuffModel(scenario, bounds), fingerprint=mode) for mode in ("exact", "64")}
    for result in results.values():
        assert result.ok and result.complete and result.distinct_states == states
        if transitions is not None:
            assert (result.transitions, result.boundary_states) == (transitions, boundary)
    assert outcome(results["64"]) == outcome(results["exact"])


@pytest.mark.parametrize("reduce", ["none", "symmetry", "por"])
def test_hotstuff_violations_and_reductions_are_the_same_in_both_modes(reduce):
    scenario, bounds = Scenario.make(4, rules="twin-votes-per-node", twins=(3,)), Bounds(max_view=1)
    results = []
    for mode in ("exact", "64"):
        model = PackedHotStuffModel(scenario, bounds)
        options = {"canonical": packed_twin_symmetry(model)} if reduce == "symmetry" else {}
        if reduce == "por":
            options["reduction"] = dead_delivery_reduction(model)
        results.append(check(model, fingerprint=mode, **options))
    exact, fingerprinted = results
    assert not exact.ok and outcome(fingerprinted) == outcome(exact)


def test_a_search_keeps_about_15_bytes_per_state():
    search = FingerprintBFS(PackedHotStuffModel(Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=2)))
    result = search.run()
    kept = search.store.nbytes + search.parents.itemsize * len(search.parents) + search.action_index.itemsize * len(search.action_index)
    assert kept == 14 * result.distinct_states  # 8 (fingerprint) + 4 (parent) + 2 (action index)


# ----------------------------------------------------------------------------- deadlock and completeness

class Chain:
    """0 -> 1 -> ... -> length, then nothing; `terminal` says whether the end may end."""

    def __init__(self, length: int, terminal: bool):
        self.length, self.terminal = length, terminal

    def initial_states(self):
        return [0]

    def actions(self, state):
        return ["step"] if state < self.length else []

    def next_state(self, state, action):
        return state + 1

    def is_terminal(self, state):
        return self.terminal

    def properties(self):
        return [Property.always("Small", lambda s: s < 100)]


@pytest.mark.parametrize("mode", ["exact", "64"])
@pytest.mark.parametrize("strategy", ["bfs", "dfs"])
def test_a_state_without_successors_is_a_deadlock_unless_terminal(mode, strategy):
    found = check(Chain(5, terminal=False), strategy=strategy, fingerprint=mode, deadlock=True)
    (violation,) = found.violations
    assert violation.property is DEADLOCK and violation.trace.states == [0, 1, 2, 3, 4, 5]
    assert not found.complete and found.stopped == "violation"
    assert check(Chain(5, terminal=True), strategy=strategy, fingerprint=mode, deadlock=True).ok
    assert check(Chain(5, terminal=False), strategy=strategy, fingerprint=mode).ok  # off by default in the library


def test_liveness_needs_exact_mode():
    with pytest.raises(ValueError, match="does not record the state graph"):
        check(TwoPhaseCommit(2), fingerprint="64", record_graph=True)
    with pytest.raises(ValueError, match="fingerprint must be"):
        check(TwoPhaseCommit(2), fingerprint="32")


class Counter:
    """States start + 0 .. start + 99, two steps each (+1, +2): ints, above 2**64 when start is."""

    def __init__(self, start: int):
        self.start = start

    def initial_states(self):
        return [self.start]

    def actions(self, state):
        return [1, 2]

    def next_state(self, state, action):
        return state + action if state + action < self.start + 100 else None

    def properties(self):
        return [Property.always("Below", lambda s: s < self.start + 100)]


@pytest.mark.parametrize("start", [0, 2**64 - 50, 2**70], ids=["small", "crossing 2**64", "big"])
def test_int_states_of_any_size(start):
    # the frontier of int states is an array of 8-byte words until a state does not fit
    assert outcome(check(Counter(start), fingerprint="64")) == outcome(check(Counter(start)))
    assert check(Counter(start), fingerprint="64").distinct_states == 100
