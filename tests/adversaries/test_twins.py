"""Twins: the docs/twins.md space, one scenario per class, sharding, sampling, execution."""

from __future__ import annotations

import pytest

from adversaries.twins import TwinsSpace, execute, set_partitions
from hotswarm.cli import main

SPACE = TwinsSpace(4, 1, 2)


def test_space_sizes():
    assert len(set_partitions(5, 2)) == 16
    assert len(SPACE.elements) == 64
    assert SPACE.group_order == len(SPACE.group) == 12
    assert [SPACE.count_raw(v) for v in (1, 2, 4)] == [64, 4096, 16777216]


def test_burnside_counts_match_design():
    assert [SPACE.count_classes(v) for v in (1, 2, 3, 4)] == [15, 510, 25740, 1502936]
    assert SPACE.count_classes(8) == 23548951975296


@pytest.mark.parametrize("views", [1, 2])
def test_enumeration_is_one_scenario_per_orbit_by_brute_force(views):
    orbit_minima = set()
    for raw in SPACE.enumerate_raw(views):
        orbit = {tuple(row[x] for x in raw) for row in SPACE.action}
        orbit_minima.add(min(orbit))
    classes = list(SPACE.enumerate_classes(views))
    assert len(classes) == len(set(classes)) == SPACE.count_classes(views)
    assert set(classes) == orbit_minima


def test_enumeration_count_v3_matches_burnside():
    assert sum(1 for _ in SPACE.enumerate_classes(3)) == 25740


def test_other_spaces_enumerate_their_burnside_count():
    for n, t, p, v in [(4, 0, 2, 2), (4, 2, 2, 1), (4, 1, 3, 2), (5, 1, 2, 1)]:
        space = TwinsSpace(n, t, p)
        assert sum(1 for _ in space.enumerate_classes(v)) == space.count_classes(v)


def test_shards_are_disjoint_and_complete():
    shards = [list(SPACE.scenarios(2, shard=(i, 3))) for i in range(3)]
    together = [s for shard in shards for s in shard]
    assert sorted(together) == list(SPACE.enumerate_classes(2))
    assert len(together) == len(set(together)) == 510
    assert [len(s) for s in shards] == [170, 170, 170]


def test_shards_take_runs_of_neighbours_and_are_counted_without_enumerating():
    full = list(SPACE.enumerate_classes(3))
    shards = [list(SPACE.scenarios(3, shard=(i, 5))) for i in range(5)]
    assert sorted(s for shard in shards for s in shard) == full
    assert [len(s) for s in shards] == [SPACE.shard_size(3, (i, 5)) for i in range(5)]
    chunk = SPACE.shard_chunk(3, 5)
    assert chunk == len(full) // 320 > 1
    assert shards[1][:chunk] == full[chunk : 2 * chunk]  # consecutive in enumeration order
    assert SPACE.shard_size(8, (0, 1)) == SPACE.count_classes(8)
    assert sum(SPACE.shard_size(8, (i, 7)) for i in range(7)) == SPACE.count_classes(8)
    assert sum(SPACE.shard_size(3, (i, 4), symmetry=False) for i in range(4)) == 64**3


def test_sampling_is_seeded_and_canonical():
    a = list(SPACE.sample(6, 20, seed=5))
    assert a == list(SPACE.sample(6, 20, seed=5))
    assert a != list(SPACE.sample(6, 20, seed=6))
    assert all(SPACE.canonical(s) == s for s in a)


def test_count_cli(capsys):
    for views, expected in [(1, "15"), (2, "510"), (4, "1502936")]:
        assert main(["twins", "--n", "4", "--twins", "1", "--partitions", "2", "--views", str(views), "--count"]) == 0
        assert capsys.readouterr().out.strip() == expected
    assert main(["twins", "--views", "3", "--count", "--no-symmetry"]) == 0
    assert capsys.readouterr().out.strip() == str(64**3)


def test_cli_usage_errors(capsys):
    assert main(["twins", "--shard", "2/2", "--count"]) == 2
    assert main(["twins", "--views", "0"]) == 2
    assert main(["twins", "--mutant", "nope", "--limit", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 3


def test_scenario_is_data():
    scenario = SPACE.scenario((0, 6), "hotstuff")
    assert [n.identity for n in scenario.nodes] == [0, 1, 2, 3, 0]
    assert scenario.leaders[:2] == (0, 0)
    assert set(scenario.leaders[2:]) == {1, 2, 3}  # honest leaders after the scenario
    assert SPACE.describe((0, 6)) == [{"leader": 0, "partition": [[0, 1, 2, 3, 4]]},
                                      {"leader": 0, "partition": [[0, 1, 4], [2, 3]]}]


def test_unmutated_spec_is_safe_and_live_on_every_class_of_two_views():
    results = [execute(SPACE, s) for s in SPACE.enumerate_classes(2)]
    assert len(results) == 510
    assert [r for r in results if r.safety is not None] == []
    assert [r.scenario for r in results if not r.live] == []


def test_twins_catch_twin_votes_per_node():
    results = (execute(SPACE, s, "twin-votes-per-node") for s in SPACE.enumerate_classes(2))
    found = [(i, r.scenario, r.safety) for i, r in enumerate(results) if r.safety is not None]
    assert found[0] == (4, (0, 6), "QuorumIntegrity")


def test_twins_cli_finds_and_saves_mutant(tmp_path, capsys):
    status = main(["twins", "--views", "2", "--mutant", "twin-votes-per-node", "--out", str(tmp_path), "--quiet"])
    out = capsys.readouterr().out
    assert status == 1
    assert "VIOLATION QuorumIntegrity" in out and "shrunk to 6" in out  # 12 before the beam over scenario simplifications (issue 14)
    assert len(list(tmp_path.glob("*.json"))) == 1
