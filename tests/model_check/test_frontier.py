"""The fast paths give Search's results, and a frontier spilled to disk gives the in-memory search's results and leaves no file."""

import pytest

from adversaries.scenario import Scenario
from examples.byzantine_voting import ByzantineVoting
from examples.two_phase_commit import TwoPhaseCommit
from model_check.engine import BFS, ExactBFS, FingerprintBFS, Search, check
from model_check.frontier import Level, SpillDirectory
from model_check.hotstuff import Bounds
from model_check.packed import PackedHotStuffModel
from tests.model_check.test_fingerprints import BOUNDS, Chain, Counter, outcome

MODELS = {
    "2pc-3": lambda: TwoPhaseCommit(3),
    "2pc-3-broken": lambda: TwoPhaseCommit(3, commit_on_first_prepared=True),
    "voting-3-0": lambda: ByzantineVoting(3, 0),
    "voting-broken": lambda: ByzantineVoting(2, 0, quorum=1),  # a node decides on the first vote it gets
    "hotstuff-silent3-views1": lambda: PackedHotStuffModel(Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=1)),
    "chain": lambda: Chain(5, terminal=False),
    "big-ints": lambda: Counter(2**64 - 50),
}


@pytest.mark.parametrize("bounds", BOUNDS, ids=[str(b) for b in BOUNDS])
@pytest.mark.parametrize("name", sorted(MODELS))
def test_the_exact_fast_path_is_search_with_bfs(name, bounds):
    fast = check(MODELS[name](), **bounds)
    general = Search(MODELS[name](), BFS, **bounds).run()
    assert outcome(fast) == outcome(general)


def test_check_takes_the_fast_path_only_where_it_applies():
    model = TwoPhaseCommit(2)
    assert ExactBFS(model).run().distinct_states == 56
    # with a canonical the general search runs, and still gives the pinned count (identity: nothing merged)
    assert check(model, canonical=lambda state: state).distinct_states == 56


@pytest.mark.parametrize("bounds", BOUNDS, ids=[str(b) for b in BOUNDS])
@pytest.mark.parametrize("name", ["2pc-3", "2pc-3-broken", "voting-broken", "hotstuff-silent3-views1", "big-ints"])
def test_a_spilled_frontier_gives_the_in_memory_results_and_leaves_nothing(name, bounds, tmp_path):
    in_memory = FingerprintBFS(MODELS[name](), **bounds).run()
    spilling = FingerprintBFS(MODELS[name](), spill_mb=0, spill_dir=tmp_path, spill_chunk=1, **bounds)
    spilled = spilling.run()
    assert outcome(spilled) == outcome(in_memory)
    assert spilling.spill_directory.files > 0 and spilled.spilled_states == spilling.spill_directory.states > 0
    assert list(tmp_path.iterdir()) == []


def test_the_pinned_hotstuff_count_with_a_spilled_frontier(tmp_path):
    search = FingerprintBFS(PackedHotStuffModel(Scenario.make(4, byzantine={3: "silent"}), Bounds(max_view=2)),
                            spill_mb=0, spill_dir=tmp_path, spill_chunk=500)
    result = search.run()
    assert (result.distinct_states, result.transitions, result.boundary_states) == (11050, 29965, 5220)
    assert search.spill_directory.files >= 2 and result.spilled_states >= 1000 and list(tmp_path.iterdir()) == []


def test_check_spills_past_the_threshold_only(tmp_path):
    model = ByzantineVoting(3, 0)
    assert check(model, fingerprint="64", spill_mb=10**9, spill_dir=tmp_path).spilled_states == 0
    # spill_mb=0: from the start, but a file holds SPILL_CHUNK states and no level of this model has that many
    assert check(model, fingerprint="64", spill_mb=0, spill_dir=tmp_path).spilled_states == 0
    assert list(tmp_path.iterdir()) == []


class Interrupting(TwoPhaseCommit):
    """Ctrl-C after `calls` successor computations."""

    def __init__(self, managers: int, calls: int):
        super().__init__(managers)
        self.calls = calls

    def next_state(self, state, action):
        self.calls -= 1
        if self.calls == 0:
            raise KeyboardInterrupt
        return super().next_state(state, action)


def test_a_stopped_search_removes_its_spilled_chunks(tmp_path):
    search = FingerprintBFS(Interrupting(4, 3000), spill_mb=0, spill_dir=tmp_path, spill_chunk=5)
    with pytest.raises(KeyboardInterrupt) as stop:
        search.run()
    assert search.spill_directory.files > 0 and list(tmp_path.iterdir()) == []
    partial = stop.value.partial
    assert partial.stopped == "interrupted" and not partial.complete and 0 < partial.distinct_states < 1568


def test_max_memory_still_stops_a_spilling_search(tmp_path):
    result = FingerprintBFS(TwoPhaseCommit(4), spill_mb=0, max_memory_mb=1, spill_dir=tmp_path, spill_chunk=5).run()
    assert result.stopped == "memory" and not result.complete and result.queue > 0
    assert list(tmp_path.iterdir()) == []


def test_a_level_reads_back_in_order_from_files_and_memory(tmp_path):
    directory = SpillDirectory(tmp_path)
    level = Level(int_states=True)
    for value in range(10):
        level.states.append(value * 3)
        level.ids.append(value)
        if value % 4 == 3:
            level.spill(directory)
    assert len(level) == 10 and level.spilled == 8 and len(list(directory.path.iterdir())) == 2
    read = [(list(states), list(ids)) for states, ids in level.segments()]
    assert read == [([0, 3, 6, 9], [0, 1, 2, 3]), ([12, 15, 18, 21], [4, 5, 6, 7]), ([24, 27], [8, 9])]
    assert list(directory.path.iterdir()) == []  # each file removed once read
    directory.close()
    assert list(tmp_path.iterdir()) == []
