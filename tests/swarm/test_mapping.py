"""Map replicas: c-marking converges to BFS distances; validation rejects what is provably false."""

import random

from swarm.mapping import UNMARKED, AgentMind, MapReplica
from swarm.observations import Observation, decode
from swarm.world import build_world, parse_map

ROOM = """\
......
.##.#.
.#....
S..#..
"""


def replica_for(world, agents=4, f=1, validating=True):
    geometry = tuple(world.grid_neighbours(i) for i in range(world.width * world.height))
    return MapReplica(geometry, world.width, world.index(world.start), agents, f, validating)


def walk(world, replica, rounds, seed=0):
    """One honest agent exploring by c-marking, its observations applied to `replica` at once."""
    mind = AgentMind(replica, random.Random(seed))
    here = world.index(world.start)
    cells = [here]
    for round_ in range(1, rounds + 1):
        free = world.neighbours[here]
        blocked = mind.sense(here, free)
        mark = mind.write_mark(here)
        replica.apply(Observation(round_, 0, world.cell(here), here == world.index(world.target), blocked, (world.cell(here) + (mark,),)).encode())
        here = mind.explore(free)
        cells.append(here)
    return cells


def test_observations_round_trip_as_flat_strings():
    observation = Observation(12, 3, (4, 5), True, 5, ((4, 5, 7),))
    assert observation.encode() == "12|3|4,5|1|5|4,5,7"
    assert decode(observation.encode()) == observation


def test_c_marks_converge_to_bfs_distances_and_obstacles_are_never_entered():
    world = build_world(map_file=parse_map(ROOM))
    replica = replica_for(world)
    cells = walk(world, replica, 400)
    assert all(world.free[c] for c in cells)
    assert all(b in world.neighbours[a] for a, b in zip(cells, cells[1:]))
    distances = world.distances_from(world.start)
    reachable = [i for i, d in enumerate(distances) if d >= 0]
    assert [replica.marks[i] for i in reachable] == [distances[i] for i in reachable]
    assert all(replica.marks[i] == UNMARKED for i, free in enumerate(world.free) if not free)
    assert replica.rejected == [] and replica.excluded == set()


def test_unmarked_neighbours_are_preferred():
    world = build_world(6, 1)
    replica = replica_for(world)
    cells = walk(world, replica, 5)
    assert [world.cell(c)[1] for c in cells] == [0, 1, 2, 3, 4, 5]  # a corridor: always onwards to the unmarked cell


def test_provable_lies_are_rejected_and_their_author_excluded():
    world = build_world(8, 8)
    replica = replica_for(world)
    replica.apply(Observation(1, 2, (0, 0), False, 0, ((0, 0, 0),)).encode())
    replica.apply(Observation(2, 2, (0, 3), False, 0, ((0, 3, 3),)).encode())  # three cells in one round
    assert replica.excluded == {2} and "jumped" in replica.rejected[0][1]
    replica.apply(Observation(1, 1, (0, 1), False, 0, ((0, 1, 1), (5, 5, 9))).encode())  # a mark off its own cell
    replica.apply(Observation(1, 3, (1, 0), False, 0, ((1, 0, 0),)).encode())  # below the distance from home
    assert replica.excluded == {1, 2, 3}
    replica.apply(Observation(3, 2, (0, 1), True, 0, ()).encode())  # excluded: no longer heard
    assert replica.sightings == {}


def test_standing_on_a_reported_obstacle_excludes_nobody():
    """An obstacle is another agent's report: a liar reporting free cells as blocked must not get
    the regular agents that then stand on them excluded (it used to, failing half the trials)."""
    world = build_world(8, 8)
    replica = replica_for(world)
    replica.apply(Observation(1, 3, (0, 1), False, 0b1111, ((0, 1, 1),)).encode())  # agent 3: all four neighbours blocked
    assert replica.obstacle[world.index((0, 2))] == 1
    replica.apply(Observation(1, 0, (1, 0), False, 0, ((1, 0, 1),)).encode())
    replica.apply(Observation(2, 0, (1, 1), False, 0, ((1, 1, 2),)).encode())  # onto a cell agent 3 called blocked
    assert replica.excluded == set() and replica.rejected == []
    assert replica.obstacle[world.index((1, 1))] == 0 and replica.visited[world.index((1, 1))] == 1
    replica.apply(Observation(2, 3, (0, 1), False, 0b1111, ((0, 1, 1),)).encode())
    assert replica.obstacle[world.index((1, 1))] == 0  # a visited cell is never believed blocked again


def test_a_sighting_needs_f_plus_one_reporters_less_those_proven_byzantine():
    world = build_world(8, 8)
    replica = replica_for(world, agents=4, f=1)
    replica.apply(Observation(1, 0, (1, 0), True, 0, ((1, 0, 1),)).encode())  # agent 0 claims (1, 0)
    replica.apply(Observation(2, 3, (0, 2), True, 0, ((0, 2, 2),)).encode())  # agent 3 claims (0, 2)
    assert replica.reporters_needed() == 2 and replica.confirmed is None
    assert replica.open_claims() == [world.index((0, 2)), world.index((1, 0))]
    replica.apply(Observation(1, 1, (0, 1), False, 0, ((0, 1, 1),)).encode())
    replica.apply(Observation(2, 1, (1, 1), False, 0, ((1, 1, 2),)).encode())
    replica.apply(Observation(3, 1, (1, 0), False, 0, ((1, 0, 1),)).encode())  # agent 1 finds nothing there
    assert replica.excluded == set()  # one refutation proves nothing: agent 1 may be the liar
    replica.apply(Observation(1, 2, (1, 0), False, 0, ((1, 0, 1),)).encode())  # nor does agent 2: two refutations
    assert replica.excluded == {0} and "2 agents found nothing" in replica.rejected[0][1]
    # With the one Byzantine agent f=1 allows known, every other agent is regular: agent 3's lone
    # sighting is certain (the rebuild from the log settles it).
    assert replica.reporters_needed() == 1 and replica.confirmed == world.index((0, 2))
    assert replica.open_claims() == []


def test_with_f_liars_known_one_refutation_unmasks_the_next():
    world = build_world(8, 8)
    replica = replica_for(world, agents=7, f=2)
    replica.apply(Observation(1, 5, (0, 3), False, 0, ((0, 3, 3),)).encode())  # a jump: agent 5 is excluded
    assert replica.excluded == {5} and replica.reporters_needed() == 2
    replica.apply(Observation(1, 6, (1, 0), True, 0, ((1, 0, 1),)).encode())
    replica.apply(Observation(1, 1, (1, 0), False, 0, ((1, 0, 1),)).encode())
    assert replica.excluded == {5} and replica.confirmed is None  # one of agents 1 and 6 may still be Byzantine
    replica.apply(Observation(1, 2, (1, 0), False, 0, ((1, 0, 1),)).encode())
    assert replica.excluded == {5, 6} and replica.reporters_needed() == 1


def test_an_excluded_liars_marks_are_withdrawn():
    world = build_world(8, 8)
    replica = replica_for(world)
    replica.apply(Observation(1, 3, (0, 1), False, 0, ((0, 1, 1),)).encode())
    replica.apply(Observation(2, 3, (0, 2), False, 0, ((0, 2, 2),)).encode())
    assert replica.marks[world.index((0, 2))] == 2
    replica.apply(Observation(3, 3, (0, 3), False, 0, ((0, 3, 3), (7, 7, 14))).encode())
    assert replica.excluded == {3}
    assert replica.marks[world.index((0, 1))] == UNMARKED and replica.marks[world.index((0, 2))] == UNMARKED


def test_without_consensus_everything_heard_is_believed():
    world = build_world(8, 8)
    replica = replica_for(world, validating=False)
    replica.apply(Observation(1, 3, (5, 5), True, 0, ((5, 5, 1), (6, 6, 1))).encode())
    assert replica.excluded == set() and replica.marks[world.index((6, 6))] == 1
    assert replica.sightings == {world.index((5, 5)): {3}}


def test_vouching_prefers_a_cell_that_only_one_agent_searched():
    world = build_world(3, 3)
    replica = replica_for(world)
    centre, west, east, north, south = (world.index(c) for c in [(1, 1), (1, 0), (1, 2), (2, 1), (0, 1)])
    for agent, cells in {1: [(0, 1), (1, 1), (1, 2)], 2: [(1, 0), (1, 1), (2, 1), (2, 2), (1, 2)]}.items():
        previous = (0, 0)
        for round_, cell in enumerate([(0, 0)] + cells[:1] + cells[1:], 1):
            assert abs(cell[0] - previous[0]) + abs(cell[1] - previous[1]) <= 1
            replica.apply(Observation(round_, agent, cell, False, 0, (cell + (round_,),)).encode())
            previous = cell
    assert replica.excluded == set()
    assert (replica.vouchers(south), replica.vouchers(west), replica.vouchers(north), replica.vouchers(east)) == (1, 1, 1, 2)
    free = world.neighbours[centre]
    picks = {AgentMind(replica, random.Random(seed)).explore(free, centre, vouched_by=2) for seed in range(20)}
    assert picks == {south, west, north}  # never east: two distinct agents stood there
    assert {AgentMind(replica, random.Random(seed)).explore(free, centre) for seed in range(20)} == set(free)
