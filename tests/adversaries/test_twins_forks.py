"""relab/hotstuff #249 by Twins: the three-chain commit without the consecutive-view check
(`commit-no-consecutive-check`) breaks Agreement with one twin, n=4, inside the DESIGN.md §4 space;
the sampler biased toward forking twins finds it, the unmutated spec survives the same search."""

from __future__ import annotations

import itertools

import pytest

from adversaries.twins import TwinsExecutor, TwinsSpace, execute
from adversaries.twins_space import _rgs
from hotswarm.cli import main

SPACE = TwinsSpace(4, 1, 2)
MUTANT = "commit-no-consecutive-check"

# Built by hand (replica 0 is twinned: nodes 0 and 4). Two forks grow in alternate views, each
# twin node leading one: A(v1) <- B(v3) <- C(v5) on node 0's side, Z(v2) <- Y(v4) <- ... on node
# 4's. Each leader extends the highest QC it holds, so the partitions keep each side from learning
# the other's newer QC: B's proposer never sees QC(Z), Y's never sees QC(B), C's never sees QC(Y).
# In view 6 honest replica 2, alone, forms QC(C) and, without the consecutive-view check, commits
# A (C, B, A are views 5, 3, 1). QC(Y) (view 4) is newer than every lock but replica 2's B (view
# 3), so the others follow Y in view 7; replica 1 forms QC(Y7) at view 8 and commits Z: Agreement
# broken. The real rule commits nothing on either non-consecutive chain, so HotStuff stays safe.
HAND_MADE = [
    (1, [[0, 1, 2], [3, 4]]),  # A by replica 1; QC(A) reaches node 0 only
    (0, [[0], [1, 2, 3, 4]]),  # node 4 proposes Z on genesis (it never saw QC(A)); node 0 is cut off
    (0, [[0, 1, 2], [3, 4]]),  # node 0 proposes B on QC(A); node 4 holds QC(Z)
    (0, [[0, 1], [2, 3, 4]]),  # node 4 proposes Y on QC(Z) and gets QC(Y); node 0 holds QC(B)
    (0, [[0, 1, 2], [3, 4]]),  # node 0 proposes C on QC(B), voted by 0, 1, 2
    (2, [[2], [0, 1, 3, 4]]),  # replica 2 forms QC(C) alone: commits A
    (0, [[0, 2], [1, 3, 4]]),  # node 4 proposes Y7 on QC(Y) away from replica 2
]


def _scenario(views) -> tuple[int, ...]:
    out = []
    for leader, blocks in views:
        labels = [0] * SPACE.node_count
        for label, block in enumerate(blocks):
            for node in block:
                labels[node] = label
        out.append(SPACE.index[(leader, _rgs(labels))])
    return tuple(out)


def test_fork_elements_and_seeded_fork_sampling():
    assert len(SPACE.fork_elements) == 8  # leader 0 and a partition splitting nodes 0 and 4
    a = list(SPACE.sample_forks(8, 20, seed=3))
    assert a == list(SPACE.sample_forks(8, 20, seed=3)) != list(SPACE.sample_forks(8, 20, seed=4))
    assert all(SPACE.canonical(s) == s for s in a)
    assert sum(x in SPACE.fork_elements for s in a for x in s) == 119  # of 160 views
    with pytest.raises(ValueError):
        next(TwinsSpace(4, 0, 2).sample_forks(3, 1, seed=0))


def test_hand_made_scenario_breaks_agreement_only_without_the_consecutive_check():
    scenario = _scenario(HAND_MADE)
    assert scenario == (19, 15, 3, 7, 3, 36, 11) == SPACE.canonical(scenario)
    broken = execute(SPACE, scenario, MUTANT)
    assert (broken.safety, broken.steps) == ("Agreement", 88)
    assert "nodes 1 and 2 committed conflicting blocks at position 0" in broken.reason
    safe = execute(SPACE, scenario, "hotstuff")
    assert (safe.safety, safe.live, safe.steps) == (None, True, 125)


def test_fork_sampler_finds_the_mutant_and_the_spec_survives_the_same_scenarios():
    scenarios = list(SPACE.sample_forks(8, 200, seed=0))
    mutant, spec = TwinsExecutor(SPACE, MUTANT, remember_steps=False), TwinsExecutor(SPACE, "hotstuff", remember_steps=False)
    first = next(i for i, s in enumerate(scenarios) if mutant.run(s).safety is not None)
    assert (first + 1, scenarios[first]) == (157, (2, 1, 3, 7, 5, 15, 3, 11))
    assert execute(SPACE, scenarios[first], MUTANT).safety == "Agreement"
    results = [spec.run(s) for s in scenarios]
    assert [r.scenario for r in results if r.safety is not None or not r.live] == []


def test_uniform_sampling_rarely_draws_fork_views():
    uniform = list(itertools.islice(SPACE.sample(8, 20, seed=3), 20))
    assert sum(x in SPACE.fork_elements for s in uniform for x in s) == 22  # of 160 views


@pytest.mark.slow
def test_cli_fork_sampler_finds_and_saves_the_mutant(tmp_path, capsys):
    status = main(["twins", "--views", "8", "--sample", "1000", "--sampler", "forks", "--seed", "0", "--mutant", MUTANT,
                   "--out", str(tmp_path), "--quiet"])
    out = capsys.readouterr().out
    assert status == 1
    assert "scenarios 157 in" in out and "VIOLATION Agreement" in out
    assert len(list(tmp_path.glob("*.json"))) == 1


def test_cli_sampler_usage_errors(capsys):
    assert main(["twins", "--sampler", "forks", "--limit", "1"]) == 2  # needs --sample
    assert main(["twins", "--twins", "0", "--sample", "1", "--sampler", "forks"]) == 2  # no twins, no forks
    assert main(["twins", "--sample", "1", "--sampler", "forks", "--fork-rate", "1.5"]) == 2
    assert capsys.readouterr().err.count("\n") == 3


def test_corpus_schedule_breaks_agreement_and_the_same_events_are_safe_under_hotstuff():
    from dataclasses import replace
    from pathlib import Path

    from adversaries.scenario import Schedule, replay

    path = Path(__file__).resolve().parents[2] / "corpus" / "twins" / \
        "commit-no-consecutive-check-Agreement-twins-n4t1p2-2.1.3.7.5.15.3.11.json"
    schedule = Schedule.load(path)
    assert (schedule.origin["scenario"], len(schedule.events)) == ([2, 1, 3, 7, 5, 15, 3, 11], 110)
    assert replay(schedule).violated == "Agreement"
    # The mutant differs from the protocol only in what it commits, so the very same events are
    # enabled under the unmutated rules, which commit nothing conflicting.
    unmutated = Schedule(replace(schedule.scenario, rules="hotstuff"), schedule.events, None)
    assert replay(unmutated).violated is None


FORKS = TwinsSpace(4, 1, 2, restrict="forks")


def test_restricted_spaces_are_the_full_spaces_classes_that_use_only_their_views():
    twin_leads = TwinsSpace(4, 1, 2, restrict="twin-leads")
    assert FORKS.alphabet == SPACE.fork_elements and len(twin_leads.alphabet) == 16
    for space in (FORKS, twin_leads):
        allowed = set(space.alphabet)
        for views in (1, 2, 3):
            classes = list(space.enumerate_classes(views))
            assert len(classes) == space.count_classes(views)
            assert classes == [s for s in SPACE.enumerate_classes(views) if allowed.issuperset(s)]
        assert all(allowed.issuperset(s) for s in space.sample(6, 30, seed=1))
        assert space.count_raw(3) == len(allowed) ** 3
    assert [FORKS.count_classes(v) for v in (1, 2, 3, 7)] == [2, 10, 60, 178880]
    assert list(FORKS.enumerate_classes(3, (2,))) == []  # element 2 is no fork view
    with pytest.raises(ValueError, match="leaves no views"):
        TwinsSpace(4, 0, 2, restrict="forks")
    with pytest.raises(ValueError, match="restrict must be one of"):
        TwinsSpace(4, 1, 2, restrict="some")


def test_the_enumerator_over_fork_views_finds_the_mutant_in_order():
    # Every class of 7 fork views, in enumeration order, until the first unsafe one: what
    # `hotswarm twins --views 7 --restrict forks --mutant commit-no-consecutive-check` runs.
    executor = TwinsExecutor(FORKS, MUTANT)
    results = (executor.run(s) for s in FORKS.enumerate_classes(7))
    count, result = next((i, r) for i, r in enumerate(results, 1) if r.safety is not None)
    assert (count, result.scenario, result.safety, result.steps) == (3101, (1, 1, 7, 1, 7, 1, 11), "Agreement", 98)
    scenario = result.scenario
    assert execute(SPACE, scenario, "hotstuff").safety is None


def test_restricted_count_cli(capsys):
    assert main(["twins", "--views", "2", "--restrict", "forks", "--count"]) == 0
    assert capsys.readouterr().out.strip() == "10"
    assert main(["twins", "--views", "2", "--twins", "0", "--restrict", "forks", "--count"]) == 2
