"""Every audit failure carries its evidence: a saved schedule `hotswarm replay` reproduces, an
explanation, a Markdown report with the failures first, and each check printed once."""

import shutil
import subprocess
import sys

import counterexample_corpus
import pytest

from hotswarm.cli import main
from model_check import audit
from model_check.audit import COUNTEREXAMPLES, PROFILES, corpus_checks, fuzz_checks, twins_checks
from model_check.audit_reports import CheckOutcome, markdown

MUTANT = "quorum-2f"  # caught by the quick profile's fuzz campaign and Twins sample in well under a second


@pytest.fixture(scope="module")
def failures(tmp_path_factory):
    """The fuzz and Twins checks of the quick profile, run on a mutant they catch."""
    out = tmp_path_factory.mktemp("audit-out")
    [fuzz] = fuzz_checks(PROFILES["quick"], MUTANT, 0, out)
    [twins] = twins_checks(PROFILES["quick"], MUTANT, 0, out)
    return out, fuzz, twins


def replay(path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hotswarm.cli", "replay", str(path)], capture_output=True, text=True)


@pytest.mark.parametrize("which, prefix", [(1, "fuzz"), (2, "twins")])
def test_a_failing_check_saves_a_schedule_that_replay_reproduces(failures, which, prefix):
    out, outcome = failures[0], failures[which]
    assert not outcome.passed and outcome.message.startswith("VIOLATED QuorumIntegrity")
    assert outcome.counterexample == str(out / COUNTEREXAMPLES / f"{prefix}-{MUTANT}-QuorumIntegrity.json")
    assert outcome.evidence["property"] == "QuorumIntegrity"
    assert outcome.evidence["length"] == outcome.figures["trace_length"] <= outcome.figures["raw_length"]
    assert "quorum is 3" in outcome.evidence["explanation"]
    run = replay(outcome.counterexample)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "(expected QuorumIntegrity: reproduced)" in run.stdout
    assert outcome.evidence["explanation"] in run.stdout  # replay explains the run the same way


def test_a_fuzz_liveness_failure_saves_a_schedule_that_replay_reproduces(tmp_path):
    [outcome] = fuzz_checks(PROFILES["quick"], "no-timeout-view-change", 0, tmp_path)
    assert not outcome.passed and outcome.evidence["property"] == "EveryHonestCommits"
    assert "honest replica 0 never committed (stalled from view 1" in outcome.evidence["explanation"]
    run = replay(outcome.counterexample)
    assert run.returncode == 1 and "(expected EveryHonestCommits: reproduced)" in run.stdout, run.stdout + run.stderr


def test_the_markdown_puts_failures_first_with_a_relative_replay_command_and_collapses_passing_rows(failures):
    out, fuzz, twins = failures
    passing = CheckOutcome("mutants", "quorum-2f", True, 0.1, "caught: QuorumIntegrity, counterexample of 4 steps",
                           counterexample=str(out / COUNTEREXAMPLES / "mutant-quorum-2f.json"))
    text = markdown([passing, fuzz, twins], None, {"profile": "quick", "out": str(out)})
    failures_at, details_at = text.index("### Failures"), text.index("<details><summary>1 passing checks</summary>")
    assert failures_at < text.index(fuzz.key) < text.index(twins.key) < details_at < text.index(passing.key)
    assert "#### ❌ `fuzz/walk+byzzfuzz seed 0`: QuorumIntegrity, counterexample of" in text
    assert f"hotswarm replay {COUNTEREXAMPLES}/fuzz-{MUTANT}-QuorumIntegrity.json" in text
    assert f"hotswarm replay {COUNTEREXAMPLES}/twins-{MUTANT}-QuorumIntegrity.json" in text
    assert f"`{COUNTEREXAMPLES}/mutant-quorum-2f.json`" in text and str(out) not in text.replace(f"(`{out}`)", "")
    assert fuzz.evidence["explanation"] in text
    assert text.rstrip().endswith("</details>")


def test_a_saved_counterexample_that_reproduces_reads_as_expected_not_violated(tmp_path):
    for folder in ("model_check", "fuzz"):
        (tmp_path / folder).mkdir()
        for source in sorted((counterexample_corpus.root() / folder).glob("*Agreement*.json"))[:1]:
            shutil.copy(source, tmp_path / folder)
    reproduced = [o for o in corpus_checks(tmp_path) if o.passed]
    assert len(reproduced) == 2
    for outcome in reproduced:
        assert outcome.message.startswith("reproduces (expected): Agreement at step "), outcome.message
        assert "VIOLATED" not in outcome.message
        assert "VIOLATED" not in markdown([outcome], None, {"profile": "quick"})


@pytest.mark.parametrize("quiet", [False, True])
def test_each_check_is_printed_once_on_the_console(failures, monkeypatch, tmp_path, capsys, quiet):
    _, fuzz, twins = failures
    passing = CheckOutcome("proofs", "quorum-intersection", True, 0.2, "proved")

    def fake_audit(profile, rules, out, seed, on_outcome=None, fail_fast=False):
        for outcome in (passing, fuzz, twins):
            if on_outcome is not None:
                on_outcome(outcome)
        return [passing, fuzz, twins], {"passed": False, "spec_digest": "", "rules_digest": ""}

    monkeypatch.setattr("hotswarm.commands.audit.run_audit", fake_audit)
    assert main(["audit", "--out", str(tmp_path)] + (["--quiet"] if quiet else [])) == 1
    printed = capsys.readouterr()
    console = printed.out + printed.err
    for outcome in (passing, fuzz, twins):
        assert console.count(outcome.key) == 1, console
    assert console.count(f"replay with: hotswarm replay {fuzz.counterexample}") == 1
    assert console.count(f"replay with: hotswarm replay {twins.counterexample}") == 1
    assert console.rstrip().endswith("audit: 1 passed, 2 failed")


def test_an_unconfirmed_twins_violation_fails_without_a_schedule(monkeypatch, tmp_path):
    monkeypatch.setattr("adversaries.fuzz.save_counterexample", lambda *args, **kwargs: None)
    [outcome] = twins_checks(PROFILES["quick"], MUTANT, 0, tmp_path)
    assert not outcome.passed and outcome.counterexample is None
    assert outcome.message.endswith("(the generic replay does not confirm it: no schedule saved)")
    assert not (tmp_path / COUNTEREXAMPLES).exists()


def test_a_schedule_that_cannot_be_replayed_still_fails_the_check_with_a_reason(tmp_path):
    broken = tmp_path / "broken.json"
    broken.write_text("{}")
    assert audit.evidence_of(str(broken))["explanation"].startswith(f"cannot replay {broken}: ScenarioError")


def test_the_markdown_headline_fails_on_a_behaviour_change_it_does_not_accept():
    """The run exits 1 on an unaccepted change, so its headline must not read "passed"; outcome
    signatures hold `|`, which the table escapes."""
    from model_check.audit_reports import Change

    outcomes = [CheckOutcome("exhaustive", "silent replica n=4 v<=2", True, 0.8, "19806 states")]
    changes = [Change("exhaustive/silent replica n=4 v<=2", "outcomes", "1 items", "2 items", "new: -|-|1")]
    failing = markdown(outcomes, changes, {"profile": "quick"})
    assert failing.startswith("## hotswarm audit (quick): ❌ reachable behaviour changed against the baseline in 1 checks")
    assert "new: -\\|-\\|1" in failing
    accepted = markdown(outcomes, changes, {"profile": "quick", "changes_accepted": True})
    assert accepted.startswith("## hotswarm audit (quick): ✅ audit passed; behaviour changed in 1 checks, accepted")
    assert markdown(outcomes, [], {"profile": "quick"}).startswith("## hotswarm audit (quick): ✅ audit passed")
