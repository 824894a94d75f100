"""Randomized schedules: reproducible runs, mutants found and shrunk, the unmutated spec survives."""

from __future__ import annotations

import json

import pytest

from adversaries.fuzz import FuzzTask, Plan, campaign, execute_plan, run_batch, run_one, schedule_of, shows_violation, shrink
from adversaries.network import semantics
from adversaries.scenario import Scenario, Schedule
from hotswarm.cli import main


def test_runs_reproduce_exactly():
    a = run_batch(FuzzTask("walk", "hotstuff", 7, 0, 20))
    b = run_batch(FuzzTask("walk", "hotstuff", 7, 0, 20))
    assert a == b
    plan_a, result_a = run_one("byzzfuzz", "hotstuff", 7, 3)
    plan_b, result_b = run_one("byzzfuzz", "hotstuff", 7, 3)
    assert plan_a.scenario == plan_b.scenario and result_a.events == result_b.events


def test_unmutated_spec_survives_a_short_campaign_of_each_kind():
    for kind, steps in [("walk", 3943), ("byzzfuzz", 5765), ("twins", 7487)]:
        result = run_batch(FuzzTask(kind, "hotstuff", 7, 0, 50))
        assert result == {"runs": 50, "steps": steps, "undecided": 0, "violation": None}


def test_campaign_is_independent_of_batching():
    report = campaign(["walk", "byzzfuzz", "twins"], "hotstuff", 7, runs=60)
    assert (report.runs, report.steps, report.violation) == (60, 6326, None)


@pytest.mark.parametrize("mutant, index, prop, raw, shrunk", [
    # shrunk lengths since the beam over scenario simplifications (issue 14): vote-twice 19 -> 12,
    # never-update-qc-high 46 -> 24, no-timeout-view-change 7 -> 0, commit-two-chain 26 -> 24
    ("quorum-2f", 0, "QuorumIntegrity", 57, 4),
    ("vote-twice", 27, "VoteOncePerView", 28, 12),
    ("twin-votes-per-node", 2, "QuorumIntegrity", 16, 6),
    ("never-update-qc-high", 0, "EveryHonestCommits", 146, 24),
    ("no-timeout-view-change", 0, "EveryHonestCommits", 11, 0),
    ("commit-two-chain", 170, "Agreement", 39, 24),
])
def test_walk_finds_and_shrinks_mutant(mutant, index, prop, raw, shrunk):
    report = campaign(["walk"], mutant, 1, runs=400)
    assert report.violation is not None
    v = report.violation
    assert (v["index"], v["property"], v["length"]) == (index, prop, raw)
    plan, result = run_one("walk", mutant, 1, index)
    small = shrink(plan, result.events, result.verdict, budget_seconds=1000, max_evaluations=3000)
    assert small.replayed == shrunk  # what the replay executes: a liveness schedule's prefix and continuation
    schedule = schedule_of(small.plan, small.events, result.verdict, {"tool": "test"})
    again = Schedule.from_json_text(json.dumps(schedule.to_json())) if hasattr(Schedule, "from_json_text") else schedule
    assert shows_violation(again)[0]


def test_shrunk_schedule_survives_a_json_round_trip(tmp_path):
    plan, result = run_one("walk", "quorum-2f", 1, 0)
    small = shrink(plan, result.events, result.verdict)
    path = schedule_of(small.plan, small.events, result.verdict, {"tool": "test"}).save(tmp_path / "s.json")
    loaded = Schedule.load(path)
    assert loaded.expect == {"property": "QuorumIntegrity", "step": 4}  # 1-based since issue 16
    assert shows_violation(loaded) == (True, "replay shows QuorumIntegrity at step 4, expected QuorumIntegrity at step 4")


def _hidden_qc_attack(rules: str, split: list[int], me: int = 0, round_robin: bool = True):
    params = {"split": split, "withhold": True, "abstain": True, "stale_new_view": True}
    scenario = Scenario.make(4, rules=rules, byzantine={me: ("equivocating-leader", params)}, network=semantics(),
                             adversary={"name": "faulty", "params": {"gst": 1}})
    plan = Plan(scenario, 0, "sync", sync_views=20)
    result = execute_plan(plan)
    model = scenario.model()
    state = model.initial_state()
    for event in result.events:
        state, _ = model.apply(state, event)
    return result.verdict, [len(state.nodes[i].committed) for i in model.honest_nodes]


def test_byzantine_leader_in_rotation_can_stall_the_spec():
    """Why liveness is judged with honest leaders after GST: with round-robin over n=4 and one
    Byzantine leader that shows its proposals to nobody and reports stale NEW-VIEWs, no honest
    replica ever commits (every window of three honest leaders needs the QC the Byzantine forms)."""
    assert _hidden_qc_attack("hotstuff", []) == ("EveryHonestCommits", [0, 0, 0])
    # shown to replica 3 only: replica 3 commits, the other two never do
    assert _hidden_qc_attack("hotstuff", [3]) == ("EveryHonestCommits", [0, 0, 9])


def test_lock_one_chain_stalls_where_the_spec_progresses():
    """Differential liveness: the hidden-lock attack (proposal shown to replica 3 only) stops every
    honest commit under lock-one-chain, while the spec keeps committing at replica 3."""
    assert _hidden_qc_attack("lock-one-chain", [3], me=1) == ("EveryHonestCommits", [0, 0, 0])
    verdict, commits = _hidden_qc_attack("hotstuff", [3], me=1)
    assert max(commits) > 0


def test_rotation_campaign_finds_lock_one_chain_and_spares_the_spec():
    report = campaign(["rotation"], "lock-one-chain", 1, runs=40)
    assert report.violation is not None
    assert (report.violation["index"], report.violation["property"]) == (19, "EveryHonestCommits")
    assert "the unmutated spec commits" in report.violation["reason"]
    assert campaign(["rotation"], "hotstuff", 1, runs=40).violation is None


def test_fuzz_cli_finds_saves_and_reports(tmp_path, capsys):
    out_json = tmp_path / "summary.json"
    status = main(["fuzz", "--seed", "1", "--runs", "50", "--mutant", "quorum-2f", "--campaign", "walk",
                   "--out", str(tmp_path), "--json", str(out_json), "--quiet"])
    out = capsys.readouterr().out
    assert status == 1
    assert out.splitlines()[0] == "hotswarm fuzz: seed 1, rules quorum-2f, campaigns walk, 50 runs"
    assert "schedules/s" in out and "shrunk to 4" in out
    summary = json.loads(out_json.read_text())
    assert summary["violation"]["raw_length"] == 57 and summary["violation"]["shrunk_length"] == 4
    assert Schedule.load(summary["violation"]["file"]).origin["seed"] == 1


def test_fuzz_cli_clean_run_and_usage_errors(capsys):
    assert main(["fuzz", "--seed", "2", "--runs", "5", "--quiet"]) == 0
    assert "no violation found" in capsys.readouterr().out
    assert main(["fuzz", "--mutant", "nope"]) == 2
    assert main(["fuzz", "--campaign", "bogus"]) == 2
    assert main(["fuzz", "--strategy", "bogus"]) == 2
    assert main(["fuzz", "--runs", "0"]) == 2
