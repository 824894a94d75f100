"""`--rules REF` on every command that takes rules: a reference resolves (in pooled workers too), a bad
one exits 2 on one line, and a fuzzer's schedule replays in another process from the same directory."""

import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

from hotswarm.cli import main

REPOSITORY = Path(__file__).resolve().parents[2]
CORPUS_SCHEDULE = REPOSITORY / "corpus" / "model_check" / "quorum-2f-QuorumIntegrity.json"
EQUIVALENT = "examples.equivalent_rules:QUORUM_NEGATED"
SWARM = ["--grid", "6x6", "--situation", "B"]

BROKEN_RULES = '''
from dataclasses import replace

from hotstuff_spec import HOTSTUFF


def two_f(n, f):
    """A quorum of 2f: two quorums need not share an honest replica."""
    return max(2 * f, 1)


TWO_F = replace(HOTSTUFF, name="two-f", quorum_size=two_f)
NOT_RULES = "hotstuff"
'''


@pytest.fixture
def in_repository(monkeypatch):
    """Run from the repository root (where `examples` imports from), leaving sys.path as it was."""
    monkeypatch.chdir(REPOSITORY)
    monkeypatch.setattr(sys, "path", list(sys.path))


@pytest.mark.parametrize("argv", [
    ["check", "--views", "1", "--quiet"],
    ["fuzz", "--runs", "8", "--seed", "0", "--campaign", "walk", "--quiet", "--jobs", "2"],
    ["twins", "--views", "1", "--quiet", "--jobs", "2"],
    ["trials", "--trials", "1", "--envs", "open", "--situations", "B", "--grid", "6x6", "--no-progress", "--jobs", "2"],
    ["explore", "--env", "open", *SWARM],
], ids=lambda argv: argv[0])
def test_every_command_runs_a_referenced_rules_value(argv, in_repository, tmp_path):
    extra = {"trials": ["--out", str(tmp_path / "trials")], "explore": ["--out", str(tmp_path / "map.png"), "--schedules", str(tmp_path)],
             "fuzz": ["--out", str(tmp_path)], "check": ["--out", str(tmp_path / "cx.json")]}.get(argv[0], [])
    assert main([*argv, "--rules", EQUIVALENT, *extra]) == 0  # an equivalent quorum rule: no violation


def test_replay_overrides_the_schedules_rules_by_reference_or_name(tmp_path, monkeypatch, capsys):
    (tmp_path / "replayed_rules.py").write_text(textwrap.dedent(BROKEN_RULES))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    assert main(["replay", "--quiet", "--rules", "replayed_rules:TWO_F", str(CORPUS_SCHEDULE)]) == 1  # same rule as quorum-2f
    assert "expected QuorumIntegrity: reproduced" in capsys.readouterr().out
    assert main(["replay", "--quiet", "--rules", "hotstuff", str(CORPUS_SCHEDULE)]) == 0
    assert "expected QuorumIntegrity: NOT reproduced" in capsys.readouterr().out  # the protocol does not have the bug
    sys.modules.pop("replayed_rules", None)


def test_mutant_is_an_alias_of_rules(tmp_path, capsys):
    assert main(["check", "--mutant", "quorum-2f", "--quiet", "--out", str(tmp_path / "cx.json")]) == 1
    assert "VIOLATED QuorumIntegrity" in capsys.readouterr().out
    assert main(["fuzz", "--mutant", "quorum-2f", "--runs", "16", "--seed", "1", "--campaign", "walk", "--quiet",
                 "--out", str(tmp_path)]) == 1


COMMANDS = {
    "check": ["check", "--views", "1", "--quiet"],
    "fuzz": ["fuzz", "--runs", "1"],
    "twins": ["twins", "--views", "1"],
    "replay": ["replay", str(CORPUS_SCHEDULE)],
    "audit": ["audit", "--quiet"],
    "trials": ["trials", "--trials", "1"],
    "explore": ["explore"],
}
BAD_REFERENCES = [
    ("no_such_package.rules:TWO_F", "cannot import module 'no_such_package.rules'"),
    ("{module}:MISSING", "has no attribute 'MISSING'"),
    ("{module}:NOT_RULES", "is of type str, not a hotstuff_spec.Rules value"),
]


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_bad_reference_exits_2_with_one_line(command, tmp_path, monkeypatch, capsys):
    module = f"broken_rules_{command}"
    (tmp_path / f"{module}.py").write_text(textwrap.dedent(BROKEN_RULES))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    for reference, complaint in BAD_REFERENCES:
        assert main([*COMMANDS[command], "--rules", reference.format(module=module)]) == 2, reference
        error = capsys.readouterr().err
        assert complaint in error and error.count("\n") == 1, error
    sys.modules.pop(module, None)


def _hotswarm(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    """The console script, as users run it: its sys.path does not start with the working directory."""
    return subprocess.run([str(Path(sysconfig.get_path("scripts")) / "hotswarm"), *argv], cwd=cwd, capture_output=True, text=True)


def test_a_schedule_found_with_referenced_rules_replays_in_another_process(tmp_path):
    package = tmp_path / "mypkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "rules.py").write_text(textwrap.dedent(BROKEN_RULES))
    found = _hotswarm("fuzz", "--rules", "mypkg.rules:TWO_F", "--runs", "16", "--seed", "1", "--campaign", "walk",
                      "--jobs", "2", "--out", "found", "--quiet", cwd=tmp_path)
    assert found.returncode == 1, found.stderr
    [schedule] = (tmp_path / "found").glob("*.json")
    assert '"rules": "mypkg.rules:TWO_F"' in schedule.read_text()
    replayed = _hotswarm("replay", "--quiet", str(schedule), cwd=tmp_path)
    assert replayed.returncode == 1 and "expected QuorumIntegrity: reproduced" in replayed.stdout, replayed.stderr
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    lost = _hotswarm("replay", str(schedule), cwd=elsewhere)
    assert lost.returncode == 2 and "cannot import module 'mypkg.rules'" in lost.stderr
