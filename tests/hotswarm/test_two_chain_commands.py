"""`--rules two-chain` on every command that takes rules: each runs the variant and finds nothing."""

import pytest

from hotswarm.cli import main

SWARM = ["--grid", "6x6", "--situation", "B"]


@pytest.mark.parametrize("argv", [
    ["check", "--views", "1", "--quiet"],
    ["fuzz", "--runs", "8", "--seed", "0", "--campaign", "walk", "--quiet"],
    ["twins", "--views", "1", "--quiet"],
    pytest.param(["trials", "--trials", "1", "--envs", "open", "--situations", "B", "--grid", "6x6", "--no-progress"],
                 marks=pytest.mark.slow),
    pytest.param(["explore", "--env", "open", *SWARM], marks=pytest.mark.slow),
], ids=lambda argv: argv[0])
def test_every_command_runs_two_chain(argv, tmp_path):
    extra = {"trials": ["--out", str(tmp_path / "trials")], "explore": ["--out", str(tmp_path / "map.png"), "--schedules", str(tmp_path)],
             "fuzz": ["--out", str(tmp_path)], "check": ["--out", str(tmp_path / "cx.json")]}.get(argv[0], [])
    assert main([*argv, "--rules", "two-chain", *extra]) == 0


@pytest.mark.slow
def test_the_no_tc_mutant_is_checked_saved_and_replayed(tmp_path, capsys):
    """`check --rules two-chain-no-tc` runs its corpus scenario (~40 CPU-s) and `replay` reproduces it."""
    schedule = tmp_path / "no-tc.json"
    assert main(["check", "--rules", "two-chain-no-tc", "--quiet", "--out", str(schedule)]) == 1
    assert main(["replay", "--quiet", str(schedule)]) == 1
    assert "expected CommitMonotone: reproduced" in capsys.readouterr().out
