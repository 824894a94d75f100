"""The Byzantine-fraction sweep: its cells, its summary figures and its plot."""

from __future__ import annotations

import numpy as np

from swarm.campaign import run_trials
from swarm.sweep import bootstrap_interval, summarise_sweep, sweep_plot, sweep_specs
from swarm.trial import TrialSpec


def test_the_sweep_covers_every_k_up_to_the_fault_bound_on_the_same_worlds():
    specs = sweep_specs(TrialSpec(width=8, height=8), ns=(4, 7), environments=("open",), trials=2, seed=3)
    assert [(s.n, s.k) for s in specs] == [(4, 0), (4, 0), (4, 1), (4, 1), (7, 0), (7, 0), (7, 1), (7, 1), (7, 2), (7, 2)]
    assert {s.situation for s in specs} == {"B"}
    assert {(s.index, s.world_seed) for s in specs if s.n == 4} == {(s.index, s.world_seed) for s in specs if s.n == 7}


def test_the_summary_gives_medians_intervals_and_rates_per_cell(tmp_path):
    specs = sweep_specs(TrialSpec(width=8, height=8), ns=(4,), environments=("open",), trials=4, seed=0)
    results = run_trials(specs, jobs=1)
    rows = summarise_sweep(specs, results)
    assert [(r["n"], r["k"], r["trials"]) for r in rows] == [(4, 0, 4), (4, 1, 4)]
    for row, group in zip(rows, (results[:4], results[4:])):
        rounds = [r.rounds for r in group]
        assert row["median"] == float(np.median(rounds)) and row["p10"] <= row["median"] <= row["p90"]
        assert row["mean_ci95"][0] <= row["mean"] <= row["mean_ci95"][1]
        assert row["false_completions"] == 0 and 0 <= row["failure_rate"] <= 1 and row["messages_per_agent_round"] > 0
    assert summarise_sweep(specs, results) == rows  # seeded bootstrap: the same figures again
    path = sweep_plot(rows, tmp_path / "sweep.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_bootstrap_interval_contains_the_statistic_and_narrows_with_more_data():
    few = bootstrap_interval([10, 20, 30, 40], np.mean, seed=1)
    many = bootstrap_interval([10, 20, 30, 40] * 25, np.mean, seed=1)
    assert few[0] <= 25 <= few[1] and many[0] <= 25 <= many[1] and (many[1] - many[0]) < (few[1] - few[0])


def test_the_sweep_under_several_protocols_flies_the_same_worlds_and_plots_each(tmp_path):
    protocols = ("hotstuff", "commit-two-chain")  # a mutant standing in for a variant
    specs = sweep_specs(TrialSpec(width=8, height=8), ns=(4,), environments=("open",), trials=2, seed=0, rules=protocols)
    assert [(s.rules, s.k) for s in specs] == [(r, k) for r in protocols for k in (0, 1) for _ in range(2)]
    assert [s.world_seed for s in specs[:4]] == [s.world_seed for s in specs[4:]]
    results = run_trials(specs, jobs=1)
    rows = summarise_sweep(specs, results)
    assert [(r["rules"], r["k"]) for r in rows] == [(r, k) for r in protocols for k in (0, 1)]
    hotstuff_only = sweep_specs(TrialSpec(width=8, height=8), ns=(4,), environments=("open",), trials=2, seed=0)
    assert [r.row() for r in results[:4]] == [r.row() for r in run_trials(hotstuff_only, jobs=1)]
    path = sweep_plot(rows, tmp_path / "sweep.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
