"""Exit 2 means bad input, and only typed input errors say so: any other exception is a bug and surfaces."""

from pathlib import Path

import pytest

from adversaries.mutants import UnknownRules, rules_named
from adversaries.scenario import ScenarioError, Schedule
from hotswarm.cli import main
from infrastructure.errors import InputError

CORPUS = Path(__file__).resolve().parents[2] / "corpus"


def test_a_bug_in_the_library_is_not_reported_as_bad_input(monkeypatch):
    import model_check.checking

    def broken(*args, **kwargs):
        raise ValueError("an internal mistake")

    monkeypatch.setattr(model_check.checking, "check_hotstuff", broken)
    with pytest.raises(ValueError, match="an internal mistake"):
        main(["check", "--views", "1", "--quiet"])


@pytest.mark.parametrize("argv, complaint", [
    (["check", "--views", "1", "--twins", "0", "--twins", "1", "--quiet"], "over the Byzantine budget of 1"),
    (["check", "--views", "1", "--jobs", "0", "--dask", "local"], "--jobs must be at least 1"),
    (["check", "--leaders", "0,x"], "--leaders must be comma-separated replica ids"),
    (["twins", "--n", "0", "--count"], "need n >= 1"),
    (["fuzz", "--runs", "1", "--jobs", "0"], "--jobs must be at least 1"),
    (["prove", "--config", "4,1,2"], "--config wants N,F"),
])
def test_typed_input_errors_exit_2_on_one_line(argv, complaint, capsys):
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert complaint in error and error.count("\n") == 1


def test_unknown_rules_are_an_input_error_and_still_a_key_error():
    with pytest.raises(UnknownRules) as raised:
        rules_named("no-such-rules")
    assert isinstance(raised.value, InputError) and isinstance(raised.value, KeyError)
    assert str(raised.value).startswith("unknown rules 'no-such-rules'")  # not quoted like a key


def test_a_schedule_that_cannot_be_written_is_a_scenario_error(tmp_path):
    schedule = Schedule.load(CORPUS / "model_check" / "quorum-2f-QuorumIntegrity.json")
    (tmp_path / "taken.json").mkdir()
    with pytest.raises(ScenarioError, match="cannot write schedule"):
        schedule.save(tmp_path / "taken.json")
