"""`hotswarm check --workers N`: the one-process figures and counterexample from N processes; what it cannot run exits 2 on one line."""

import json

import pytest

from hotswarm.cli import main

SCENARIO = ["check", "--views", "2", "--byzantine", "silent", "--reduce", "por", "--quiet"]  # 1,141 states (tests/model_check/test_por.py)
KEYS = ("result", "property", "reason", "distinct_states", "transitions", "boundary_states", "max_depth", "complete", "stopped",
        "trace_length", "witnesses", "pruned", "fingerprint")


def figures(tmp_path, arguments: list[str], name: str) -> tuple[int, dict]:
    report = tmp_path / f"{name}.json"
    status = main([*arguments, "--json", str(report)])
    return status, {k: json.loads(report.read_text())[k] for k in KEYS}


@pytest.mark.parametrize("fingerprint", ["exact", "64"])
def test_two_workers_print_what_one_does(tmp_path, capsys, fingerprint):
    one = figures(tmp_path, [*SCENARIO, "--fingerprint", fingerprint, "--workers", "1"], "one")
    assert "worker processes" not in capsys.readouterr().out
    two = figures(tmp_path, [*SCENARIO, "--fingerprint", fingerprint, "--workers", "2"], "two")
    assert "search: 2 worker processes, the states partitioned by fingerprint" in capsys.readouterr().out
    assert two == one and one[0] == 0 and one[1]["distinct_states"] == 1141


def test_a_counterexample_from_two_workers_is_the_one_process_one_and_replays(tmp_path, capsys):
    schedules = {}
    for workers in ("1", "2"):
        out = tmp_path / f"counterexample-{workers}.json"
        assert main(["check", "--rules", "twin-votes-per-node", "--quiet", "--workers", workers, "--out", str(out)]) == 1
        assert "VIOLATED QuorumIntegrity" in capsys.readouterr().out
        schedules[workers] = json.loads(out.read_text())
        assert main(["replay", str(out)]) == 1
        assert "(expected QuorumIntegrity: reproduced)" in capsys.readouterr().out
    assert schedules["2"]["events"] == schedules["1"]["events"] and len(schedules["1"]["events"]) == 6


@pytest.mark.parametrize("extra, complaint", [
    (["--workers", "0"], "--workers must be at least 1, got 0"),
    (["--workers", "2", "--reduce", "symmetry"], "--workers 2 runs the BFS safety check on packed states: drop --reduce symmetry"),
    (["--workers", "2", "--liveness"], "drop --liveness"),
    (["--workers", "2", "--strategy", "dfs"], "drop --strategy dfs"),
    (["--workers", "2", "--fingerprint", "64", "--spill-at", "10"], "drop --spill-at/--spill-dir"),
    (["--workers", "2", "--network", "fifo"], "drop the fifo network"),
])
def test_what_the_workers_cannot_run_exits_2_on_one_line(extra, complaint, capsys):
    assert main([*SCENARIO, *extra]) == 2
    error = capsys.readouterr().err
    assert complaint in error and error.count("\n") == 1
