"""The audit library: a check group that finds nothing to run fails, saying so, instead of passing silently."""

import json
import shutil
from dataclasses import replace

import counterexample_corpus

from model_check import corpus
from model_check.audit import (
    BELOW_COMMIT,
    CORPUS_DIRECTORIES,
    PROFILES,
    Exhaustive,
    corpus_checks,
    exhaustive_checks,
    mutant_checks,
)


def test_an_empty_corpus_folder_is_a_failed_check_per_folder(tmp_path):
    outcomes = list(corpus_checks(tmp_path))
    assert [o.key for o in outcomes] == [f"corpus/{folder}/*.json" for folder in CORPUS_DIRECTORIES]
    assert not any(o.passed for o in outcomes)
    assert all(o.message.startswith("nothing to replay: no schedule in ") for o in outcomes)


def test_a_corpus_with_one_folder_filled_replays_it_and_fails_the_empty_others(tmp_path):
    source = sorted((counterexample_corpus.root() / "fuzz").glob("quorum-2f-*.json"))[0]
    (tmp_path / "fuzz").mkdir()
    shutil.copy(source, tmp_path / "fuzz")
    outcomes = {o.key: o for o in corpus_checks(tmp_path)}
    assert outcomes[f"corpus/fuzz/{source.stem}"].passed
    assert not outcomes["corpus/model_check/*.json"].passed and not outcomes["corpus/twins/*.json"].passed


def test_a_fixed_bug_passes_while_it_holds_and_fails_when_it_is_back(tmp_path):
    """A schedule under fixed/ records a bug since fixed: it must no longer show its violation."""
    fixed = sorted((counterexample_corpus.root() / "fixed").glob("reputation-*.json"))[0]
    still_a_bug = sorted((counterexample_corpus.root() / "fuzz").glob("quorum-2f-*.json"))[0]
    (tmp_path / "fixed").mkdir()
    shutil.copy(fixed, tmp_path / "fixed")
    recorded = json.loads(still_a_bug.read_text())
    recorded["expect"]["fixed"] = "marked fixed while it still shows"
    (tmp_path / "fixed" / still_a_bug.name).write_text(json.dumps(recorded))
    outcomes = {o.key: o for o in corpus_checks(tmp_path)}
    holds, back = outcomes[f"corpus/fixed/{fixed.stem}"], outcomes[f"corpus/fixed/{still_a_bug.stem}"]
    assert holds.passed and holds.message.startswith("fixed, and holds: "), holds.message
    assert not back.passed and back.message.startswith("the fixed bug is back: QuorumIntegrity"), back.message
    assert back.message.endswith("(marked fixed while it still shows)")
    assert back.counterexample == str(tmp_path / "fixed" / still_a_bug.name)


def test_the_installed_corpus_replays_every_folder():
    outcomes = list(corpus_checks())
    assert {o.name.split("/")[0] for o in outcomes} == set(CORPUS_DIRECTORIES)
    assert all(o.passed for o in outcomes), [o.message for o in outcomes if not o.passed]


def test_no_mutant_selected_is_a_failed_check(monkeypatch, tmp_path):
    monkeypatch.setattr(corpus, "CORPUS", {})
    [outcome] = mutant_checks(PROFILES["quick"], tmp_path)
    assert outcome.key == "mutants/nothing to run" and not outcome.passed
    assert outcome.message.startswith("nothing to run: no mutant")


def test_a_profile_without_exhaustive_checks_is_a_failed_check(tmp_path):
    [outcome] = exhaustive_checks(replace(PROFILES["quick"], exhaustive=()), "hotstuff", tmp_path)
    assert outcome.key == "exhaustive/nothing to run" and not outcome.passed


def _only(*entries):
    return replace(PROFILES["quick"], exhaustive=entries)


def test_a_check_that_never_reaches_its_witness_fails_as_vacuous(tmp_path):
    [outcome] = exhaustive_checks(_only(Exhaustive("honest n=4 v<=1", {}, 1)), "hotstuff", tmp_path)
    assert not outcome.passed and outcome.message == "vacuous: never reached SomeBlockCommitted within the bounds"
    [outcome] = exhaustive_checks(_only(Exhaustive("honest n=4 v<=1", {}, 1, witnesses=BELOW_COMMIT)), "hotstuff", tmp_path)
    assert outcome.passed


def test_a_check_without_a_verdict_fails_unless_its_profile_expects_it(tmp_path):
    short = Exhaustive("liveness, silent replica n=4 horizon 4", {"byzantine": {3: "silent"}}, 5, 4, witnesses=BELOW_COMMIT)
    [outcome] = exhaustive_checks(_only(short), "hotstuff", tmp_path)
    assert not outcome.passed and outcome.message.startswith("no verdict: the view horizon v4 ends before the premise")
    expected = replace(short, no_verdict_expected="horizon 4 is one view short of the first premise window")
    [outcome] = exhaustive_checks(_only(expected), "hotstuff", tmp_path)
    assert outcome.passed and outcome.message.startswith("no verdict, as the profile expects (horizon 4 is one view short")


def test_every_profile_check_declares_witnesses_and_the_liveness_checks_bite():
    for profile in PROFILES.values():
        assert all(entry.witnesses for entry in profile.exhaustive)
        assert any(entry.horizon >= 10 for entry in profile.exhaustive)  # two premise windows: commit-once stalls fail


def _one(checks):
    [outcome] = list(checks)
    return outcome


def test_the_step_contract_holds_on_the_spec_and_catches_a_lost_update(monkeypatch):
    from hotstuff_spec import HOTSTUFF, system
    from model_check.audit import step_contract_checks

    clean = _one(step_contract_checks(HOTSTUFF, 0))
    assert clean.passed and clean.figures["signatures"] > 256  # past CPython's small-int cache
    # a change detection that misses a qc_high-only change drops the update: caught against the plain step
    monkeypatch.setattr(system, "states_differ", lambda a, b: (a.view, a.last_voted_view, a.locked) != (b.view, b.last_voted_view, b.locked))
    broken = _one(step_contract_checks(HOTSTUFF, 0))
    assert not broken.passed and "is not what the replica step gives it" in broken.message


def test_the_boundary_checks_hold_on_the_spec_and_catch_an_off_by_one_window(monkeypatch):
    from hotstuff_spec import HOTSTUFF, replica
    from hotstuff_spec.errors import ViewOutOfRange
    from model_check.audit import boundary_checks

    assert _one(boundary_checks(HOTSTUFF)).passed

    def narrower(config, view, current):
        if view >= current + config.view_window:
            raise ViewOutOfRange(view, current, config.view_window)

    monkeypatch.setattr(replica, "check_view_in_range", narrower)
    broken = _one(boundary_checks(HOTSTUFF))
    assert not broken.passed and "expected in range" in broken.message


def test_the_memo_check_catches_a_memo_that_ignores_the_quorum(monkeypatch):
    from hotstuff_spec import HOTSTUFF
    from hotstuff_spec.memo import MemoisedValidation
    from hotstuff_spec.validation import check_qc
    from model_check.audit import memo_checks

    assert _one(memo_checks(HOTSTUFF)).passed
    remembered = {}

    def forgetful_qc(self, config, rules, qc):  # keyed by the QC alone
        if id(qc) not in remembered:
            check_qc(config, rules, qc, self)
            remembered[id(qc)] = qc

    monkeypatch.setattr(MemoisedValidation, "qc", forgetful_qc)
    broken = _one(memo_checks(HOTSTUFF))
    assert not broken.passed and "the memo says valid, the plain validation invalid" in broken.message


def test_the_long_walk_catches_a_replayed_message_reported_as_a_change(monkeypatch):
    # `len(a) is not len(b)` for `!=` in the system's change detection: the same below 257
    # signatures (CPython caches small ints), a no-op reported as a change above
    from hotstuff_spec import HOTSTUFF, system
    from model_check.audit import step_contract_checks

    clean = _one(step_contract_checks(HOTSTUFF, 0, walks=0))
    assert clean.passed and "a replayed message changes nothing" in clean.message
    stepped = system.SystemModel._stepped

    def by_identity(self, state, node, node_state, effects, in_flight, removed):
        after, changed, nodes = stepped(self, state, node, node_state, effects, in_flight, removed)
        return after, changed or len(state.signatures) > 256, nodes

    monkeypatch.setattr(system.SystemModel, "_stepped", by_identity)
    broken = _one(step_contract_checks(HOTSTUFF, 0, walks=0))
    assert not broken.passed and "the second replay of one NEW-VIEW" in broken.message
