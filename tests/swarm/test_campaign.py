"""Campaigns: trial lists under several protocols, and the paper's comparisons beside the A-f control."""

from dataclasses import replace

from swarm.campaign import comparisons, format_comparisons, format_table, summarize, trial_specs
from swarm.trial import TrialSpec, run_trial


def test_a_campaign_under_several_protocols_flies_the_same_trials_under_each():
    specs = trial_specs(TrialSpec(), 2, ("open",), ("A", "B"), 0, rules=("hotstuff", "commit-two-chain"))
    assert [(s.rules, s.situation, s.index) for s in specs] == [
        (rules, situation, index) for rules in ("hotstuff", "commit-two-chain") for situation in ("A", "B") for index in (0, 1)]
    assert [(s.world_seed, s.agent_seed) for s in specs[:4]] == [(s.world_seed, s.agent_seed) for s in specs[4:]]
    assert trial_specs(TrialSpec(rules="quorum-2f"), 1, ("open",), ("A",), 0)[0].rules == "quorum-2f"  # default: the base's


def _results(template, situation, rounds, rules="hotstuff"):
    return [replace(template, situation=situation, rounds=r, rules=rules) for r in rounds]


def test_comparisons_give_the_papers_figures_and_the_cost_of_consensus():
    template = run_trial(TrialSpec(width=6, height=6))
    results = (_results(template, "A", [10, 20, 30]) + _results(template, "A-f", [20, 40])
               + _results(template, "B", [5, 25, 30, 60]) + _results(template, "C", [100]))
    # Means A 20, A-f 30, B 30; B trials below A's slowest (30): 5 and 25, so half of them.
    assert comparisons(results) == [{"rules": "hotstuff", "environment": "open", "b_below_a_max": 0.5, "b_over_a": 1.5,
                                     "a_f_over_a": 1.5, "b_over_a_f": 1.0, "b_over_a_f_ci95": None}]
    without_control = comparisons(_results(template, "A", [10]) + _results(template, "B", [20]))
    assert [(row["b_over_a"], row["a_f_over_a"], row["b_over_a_f"]) for row in without_control] == [(2.0, None, None)]
    assert comparisons(_results(template, "C", [100])) == []  # nothing to compare
    table = format_comparisons(without_control).splitlines()
    assert table[2].split() == ["env", "B<max", "A", "B/A", "A-f/A", "B/A-f", "95%", "CI"]
    assert table[4].split() == ["open", "0%", "2.00", "-", "-", "-"]


def test_the_cost_of_consensus_has_a_paired_bootstrap_interval():
    template = run_trial(TrialSpec(width=6, height=6))
    pairs = [(10, 20), (20, 20), (30, 60), (40, 40)]  # (A-f, B) of trials 0..3: B/A-f = 140 / 100
    results = [replace(template, situation=situation, rounds=rounds, index=index)
               for index, pair in enumerate(pairs) for situation, rounds in zip(("A-f", "B"), pair)]
    [row] = comparisons(results)
    low, high = row["b_over_a_f_ci95"]
    assert row["b_over_a_f"] == 1.4 and 1.0 <= low < 1.4 < high <= 2.0  # every resample's ratio lies in [1, 2]
    assert comparisons(results) == [row]  # a fixed bootstrap seed: the same interval every run
    assert f"{low:.2f}-{high:.2f}" in format_comparisons([row])


def test_tables_show_a_rules_column_only_when_they_cover_several_protocols():
    template = run_trial(TrialSpec(width=6, height=6))
    one = _results(template, "A", [10, 20]) + _results(template, "B", [30])
    assert format_table(summarize(one)).startswith("env ")
    both = one + _results(template, "A", [12], rules="commit-two-chain") + _results(template, "B", [14], rules="commit-two-chain")
    lines = format_table(summarize(both)).splitlines()
    assert lines[0].startswith("rules            env ") and lines[-1].startswith("commit-two-chain open       B ")
    assert format_comparisons(comparisons(both)).splitlines()[-1].split() == ["commit-two-chain", "open", "0%", "1.17", "-", "-", "-"]


def test_meanwhile_runs_beside_the_trials_and_changes_no_result():
    """run_trials' `meanwhile` (the trials command loads matplotlib with it) runs once, in its own
    thread, and the results are those of a campaign without it, on one worker or a pool."""
    import threading

    from swarm.campaign import run_trials

    specs = trial_specs(replace(TrialSpec(), width=8, height=8), 2, ("open",), ("A", "C"), 5)
    ran = []
    plain = [r.row() for r in run_trials(specs, jobs=1)]
    for jobs in (1, 2):
        results = run_trials(specs, jobs=jobs, meanwhile=lambda: ran.append(threading.current_thread().name))
        assert [r.row() for r in results] == plain
    assert ran == ["meanwhile", "meanwhile"]
