"""The command line: demo and spec output, exit codes, one-line errors."""

import json
import subprocess
import sys

import pytest

from hotswarm.cli import main


def test_demo_prints_the_committed_chains_and_exits_0(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "committed chain of node 0 (7 blocks)" in out
    assert "first commit: block of view 1 in view 4" in out
    assert "replica 0 crashed" in out and "all safety properties hold" in out


def test_spec_prints_configuration_and_run(capsys, tmp_path):
    report = tmp_path / "spec.json"
    assert main(["spec", "--n", "7", "--views", "6", "--json", str(report)]) == 0
    out = capsys.readouterr().out
    assert "n=7, f=2, quorum n-f=5" in out and "v1->0, v2->1" in out
    document = json.loads(report.read_text())
    assert document["quorum"] == 5 and document["violation"] is None
    assert [b["view"] for b in document["committed"]] == [1, 2]  # when the first replica enters view 6


def test_spec_with_a_crash_still_commits(capsys):
    assert main(["spec", "--crash", "0", "--views", "12"]) == 0
    assert "crashed: [0]" in capsys.readouterr().out


def test_bad_configuration_exits_2_with_the_reason(capsys):
    assert main(["spec", "--n", "3", "--f", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "hotswarm spec: error: n must be at least 3f+1 = 4 to tolerate f=1 Byzantine replicas, got n=3"


def test_other_bad_input_exits_2(capsys):
    assert main(["spec", "--crash", "9"]) == 2
    assert "--crash names unknown replicas [9]" in capsys.readouterr().err
    assert main(["spec", "--crash", "0", "--crash", "1"]) == 2
    assert "exceed f=1" in capsys.readouterr().err
    assert main(["spec", "--views", "0"]) == 2


def test_the_console_script_runs_and_usage_errors_exit_2():
    result = subprocess.run([sys.executable, "-m", "hotswarm.cli", "spec", "--n", "3", "--f", "1"], capture_output=True, text=True)
    assert result.returncode == 2 and "3f+1" in result.stderr
    result = subprocess.run([sys.executable, "-m", "hotswarm.cli", "no-such-command"], capture_output=True, text=True)
    assert result.returncode == 2


def test_version_names_the_installed_package(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.startswith("hotswarm 0.")


def test_a_misspelt_option_gets_the_subcommands_usage_and_a_suggestion(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["check", "--veiws", "3"])
    err = capsys.readouterr().err
    assert stop.value.code == 2
    assert err.startswith("usage: hotswarm check") and "did you mean --views?" in err


def test_a_command_line_imports_only_its_own_subcommand():
    """`hotswarm trials` need not load pymavlink, the audit or the Twins kernel: the start-up of
    every run is paid by whoever runs many short ones (shell loops, CI)."""
    probe = ("import sys; from hotswarm.cli import build_parser; "
             "parser = build_parser(['trials', '--trials', '1']); parser.parse_args(['trials', '--trials', '1']); "
             "print(sorted(m for m in ('pymavlink', 'model_check.audit', 'model_check.mutation', 'hotswarm.commands.mavlink', "
             "'hotswarm.commands.check') if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == "[]"
    from hotswarm.cli import build_parser

    assert build_parser(["model-check", "x:y"]).parse_args(["model-check", "x:y"]).model == "x:y"  # hyphen, module model_check


def test_the_full_help_still_lists_every_subcommand_and_a_typo_names_them(capsys):
    from hotswarm.commands import COMMAND_NAMES

    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert all(f"    {name}" in out for name in COMMAND_NAMES) and "run the swarm experiment" in out
    with pytest.raises(SystemExit) as stop:
        main(["trails"])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "invalid choice: 'trails'" in err and "'trials'" in err
