"""`hotswarm check --fingerprint 64`: the exact run's figures and verdict, the collision estimate, bad combinations exit 2."""

import json

import pytest

from hotswarm.cli import main

SCENARIO = ["check", "--views", "2", "--byzantine", "silent", "--reduce", "por", "--quiet"]


def test_fingerprint_mode_reports_what_exact_mode_does_and_the_collision_estimate(tmp_path, capsys):
    reports = {}
    for mode in ("exact", "64"):
        assert main([*SCENARIO, "--fingerprint", mode, "--json", str(tmp_path / f"{mode}.json")]) == 0
        out = capsys.readouterr().out
        assert ("fingerprint collision probability: calculated (optimistic)" in out) == (mode == "64")
        reports[mode] = json.loads((tmp_path / f"{mode}.json").read_text())
    exact, hashed = reports["exact"], reports["64"]
    assert (hashed["fingerprint"], exact["fingerprint"], exact["collision_probability"]) == ("64", "exact", None)
    keys = ("result", "distinct_states", "transitions", "boundary_states", "max_depth", "complete", "witnesses", "pruned")
    assert {k: hashed[k] for k in keys} == {k: exact[k] for k in keys}
    assert 0 < hashed["collision_probability"]["optimistic"] < 1e-6


def test_a_mutant_counterexample_in_fingerprint_mode_is_written_and_replays(tmp_path, capsys):
    out = tmp_path / "counterexample.json"
    assert main(["check", "--rules", "quorum-2f", "--fingerprint", "64", "--quiet", "--out", str(out)]) == 1
    assert "VIOLATED QuorumIntegrity" in capsys.readouterr().out
    assert main(["replay", str(out)]) == 1  # the violation again
    assert "(expected QuorumIntegrity: reproduced)" in capsys.readouterr().out


@pytest.mark.parametrize("extra, complaint", [
    (["--fingerprint", "64", "--liveness"], "--fingerprint 64 runs the BFS safety check"),
    (["--fingerprint", "64", "--strategy", "dfs"], "--fingerprint 64 runs the BFS safety check"),
    (["--spill-at", "10"], "--spill-at and --spill-dir spill the queue of --fingerprint 64"),
    (["--fingerprint", "64", "--spill-at", "-1"], "--spill-at must not be negative"),
])
def test_bad_combinations_exit_2_on_one_line(extra, complaint, capsys):
    assert main([*SCENARIO, *extra]) == 2
    error = capsys.readouterr().err
    assert complaint in error and error.count("\n") == 1


@pytest.mark.slow
def test_the_equivocating_leader_at_three_views_is_exhausted_in_fingerprint_mode(tmp_path, capsys):
    """Issue 15's "equivocating leader, views <= 3" goal, as the README runs it (about 95 CPU-s and
    565 MB; exact mode gives the same figures in 2.3 GB)."""
    report = tmp_path / "report.json"
    assert main(["check", "--byzantine", "equivocating-leader", "--views", "3", "--reduce", "por", "--fingerprint", "64",
                 "--jobs", "1", "--quiet", "--json", str(report)]) == 0
    figures = json.loads(report.read_text())
    assert (figures["result"], figures["complete"], figures["distinct_states"], figures["transitions"],
            figures["boundary_states"], figures["max_depth"]) == ("ok", True, 5_683_117, 11_481_637, 3_109_453, 34)
