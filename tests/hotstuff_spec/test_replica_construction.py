"""How handlers build their new state: `_evolve` is `dataclasses.replace` for ReplicaState, and
a step that changes nothing hands back the very state it was given (a speed detail: no driver
relies on it, `Outcome.changed` says by value whether anything changed)."""

from dataclasses import fields, replace

from hypothesis import given
from hypothesis import strategies as st

from hotstuff_spec import GENESIS, GENESIS_QC, HOTSTUFF, QC, Block, Config, NewView, Receive, ReplicaState, Timeout, step
from hotstuff_spec.replica import _evolve, states_differ

CONFIG = Config(4, 1)
B1 = Block(GENESIS, 1, ("a",), GENESIS_QC, 0)
QC1 = QC(1, B1, (0, 1, 2))

values = {
    "view": st.integers(1, 9),
    "last_voted_view": st.integers(0, 9),
    "last_vote": st.sampled_from([GENESIS, B1]),
    "locked": st.sampled_from([GENESIS, B1]),
    "qc_high": st.sampled_from([GENESIS_QC, QC1]),
    "committed": st.sampled_from([(), (B1,)]),
    "votes": st.sampled_from([frozenset(), frozenset({(B1, 1, 1)})]),
    "new_views": st.sampled_from([frozenset(), frozenset({(2, 3)})]),
    "proposed_view": st.integers(0, 9),
    "mempool": st.sampled_from([(), ("a",), ("a", "b")]),
}


@given(st.fixed_dictionaries({}, optional=values), st.fixed_dictionaries({}, optional=values))
def test_evolve_is_replace(start, changes):
    state = ReplicaState(1, **start)
    evolved = _evolve(state, **changes)
    assert type(evolved) is ReplicaState
    assert evolved == replace(state, **changes)
    assert [getattr(evolved, f.name) for f in fields(evolved)] == [getattr(replace(state, **changes), f.name) for f in fields(evolved)]


@given(st.fixed_dictionaries({}, optional=values), st.fixed_dictionaries({}, optional=values), st.integers(1, 2))
def test_states_differ_is_value_inequality(start, changes, identity):
    state = ReplicaState(1, **start)
    for other in (replace(state, **changes), ReplicaState(identity, **changes), state):
        assert states_differ(other, state) == (other != state) == states_differ(state, other)


def test_evolve_covers_every_field_alone_and_all_together():
    assert set(values) == {f.name for f in fields(ReplicaState)} - {"identity"}  # a new field needs a value here
    state = ReplicaState(1)
    chosen = {"view": 5, "last_voted_view": 4, "last_vote": B1, "locked": B1, "qc_high": QC1, "committed": (B1,),
              "votes": frozenset({(B1, 1, 1)}), "new_views": frozenset({(2, 3)}), "proposed_view": 6, "mempool": ("a",)}
    assert set(chosen) == set(values)
    for name, value in chosen.items():
        assert _evolve(state, **{name: value}) == replace(state, **{name: value}), name
    assert _evolve(state, **chosen) == replace(state, **chosen)
    assert _evolve(state) == state


def test_a_new_view_with_nothing_new_hands_a_non_leader_its_very_state_back():
    state = ReplicaState(3, view=2, qc_high=QC1)
    for qc in (QC1, GENESIS_QC):  # view 2 is led by replica 1, not 3
        after, effects = step(CONFIG, HOTSTUFF, state, Receive(2, NewView(2, qc, 2)))
        assert after is state and effects == ()


def test_timeouts_keep_the_state_object_when_stale_and_build_a_new_one_otherwise():
    state = ReplicaState(2, view=3)
    stale, effects = step(CONFIG, HOTSTUFF, state, Timeout(2))
    assert stale is state and effects == ()
    moved, effects = step(CONFIG, HOTSTUFF, state, Timeout(3))
    assert moved == replace(state, view=4) and effects[0].view == 4
