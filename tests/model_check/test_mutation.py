"""The mutation runner: what it excludes, how it samples, how it matches reviewed equivalents, and a
fixed sample of safety_rules.py mutants through the real runner (Cosmic Ray, the quick audit)."""

import json
import os
from pathlib import Path

import pytest

from model_check.mutation import (
    DEFAULT_MODULES,
    REPOSITORY,
    Equivalent,
    Mutant,
    _not_behaviour_spans,
    audit_command,
    choose_sample,
    equivalent_for,
    exclusion_reason,
    load_equivalents,
    out_of_scope_spans,
)

SOURCE = '''"""Module docstring."""
from __future__ import annotations


def rule(view: int, last: int | None = None) -> bool:
    """Docstring."""
    limit: int = 3
    return view > last + 1


class Thing:
    def describe(self) -> dict[str, str]:
        return {"a": 1 + 2}
'''


def test_annotations_docstrings_and_describe_are_not_behaviour():
    spans = _not_behaviour_spans(SOURCE)
    assert exclusion_reason(spans, (5, 30), (5, 31)) == "annotation"  # the | of `int | None`
    assert exclusion_reason(spans, (7, 11), (7, 14)) == "annotation"  # limit: int
    assert exclusion_reason(spans, (5, 48), (5, 52)) == "annotation"  # -> bool
    assert exclusion_reason(spans, (13, 25), (13, 26)) == "describe()"
    assert exclusion_reason(spans, (8, 16), (8, 17)) is None  # view > last: behaviour
    assert exclusion_reason(spans, (5, 39), (5, 43)) is None  # the default value None: behaviour
    assert exclusion_reason(spans, (1, 0), (1, 5)) == "docstring"


def _mutant(job_id: str, operator: str = "core/NumberReplacer", occurrence: int = 0) -> Mutant:
    return Mutant(job_id, "hotstuff_spec/safety_rules.py", operator, occurrence, 45, 70, "line")


def test_a_seeded_sample_names_the_same_mutants_whatever_the_job_ids():
    mutants = [_mutant(f"id{i}", occurrence=i) for i in range(20)]
    renamed = [_mutant(f"other{i}", occurrence=i) for i in reversed(range(20))]
    picked = {m.occurrence for m in mutants if m.job_id in choose_sample(mutants, 5, seed=3)}
    assert picked == {m.occurrence for m in renamed if m.job_id in choose_sample(renamed, 5, seed=3)}
    assert len(picked) == 5 and choose_sample(mutants, None, 0) == {m.job_id for m in mutants}


def test_an_equivalent_matches_only_its_exact_line_and_column():
    entry = Equivalent("hotstuff_spec/safety_rules.py", "core/NumberReplacer", "line", 70, "why")
    assert equivalent_for(_mutant("a"), [entry]) is entry
    assert equivalent_for(Mutant("b", entry.module, entry.operator, 0, 45, 71, "line"), [entry]) is None
    assert equivalent_for(Mutant("c", entry.module, entry.operator, 0, 45, 70, "edited line"), [entry]) is None


def test_the_reviewed_equivalents_load_and_each_names_a_current_source_line():
    entries = load_equivalents(REPOSITORY / "docs" / "mutation-equivalent.toml")
    assert entries
    for entry in entries:
        lines = [line.strip() for line in (REPOSITORY / entry.module).read_text().splitlines()]
        assert entry.line in lines and entry.why, entry
        if entry.context is not None:  # the line after names the one place meant
            assert [i for i, line in enumerate(lines[:-1]) if line == entry.line and lines[i + 1] == entry.context], entry


def test_an_equivalent_with_a_context_matches_only_the_decorator_of_its_class():
    entry = Equivalent("m.py", "core/RemoveDecorator", "@dataclass(frozen=True)", 0, "why", context="class Silent:")
    silent = Mutant("j1", "m.py", "core/RemoveDecorator", 0, 10, 0, "@dataclass(frozen=True)", "class Silent:")
    state = Mutant("j2", "m.py", "core/RemoveDecorator", 1, 20, 0, "@dataclass(frozen=True)", "class SystemState:")
    assert equivalent_for(silent, [entry]) is entry and equivalent_for(state, [entry]) is None


def test_every_registered_protocol_has_default_modules_and_hotstuffs_are_unchanged():
    from hotstuff_spec.variants import VARIANTS

    assert list(DEFAULT_MODULES) == list(VARIANTS)
    assert DEFAULT_MODULES["hotstuff"] == ("hotstuff_spec/safety_rules.py",)
    assert DEFAULT_MODULES["two-chain"][0] == "hotstuff_spec/two_chain.py"
    assert DEFAULT_MODULES["reputation"][0] == "hotstuff_spec/leader_election.py"
    for modules in DEFAULT_MODULES.values():
        assert all((REPOSITORY / module).is_file() for module in modules)


def test_the_kill_command_audits_the_named_rules_and_hotstuffs_is_unchanged():
    assert audit_command("quick").endswith("-m hotswarm.cli audit --profile quick --fail-fast --quiet --out audit-out")
    assert "-m hotswarm.cli audit --rules two-chain --profile quick --fail-fast" in audit_command("quick", "two-chain")


def _line_of(module: str, text: str) -> int:
    return next(i for i, line in enumerate((REPOSITORY / module).read_text().splitlines(), 1) if text in line)


def test_code_a_variant_never_runs_is_out_of_scope_and_hotstuff_keeps_all_of_safety_rules():
    module = "hotstuff_spec/safety_rules.py"
    source = (REPOSITORY / module).read_text()
    safe_node = _line_of(module, "return extends(block, locked) or qc.view > locked.view")
    fresh = _line_of(module, "return view > last_voted_view")
    two_chain = out_of_scope_spans(module, source, "two-chain")
    # two-chain replaces safe_node (no_lock_comparison) but keeps HotStuff's freshness rule
    assert exclusion_reason(two_chain, (safe_node, 45), (safe_node, 46)) == "not run under two-chain"
    assert exclusion_reason(two_chain, (fresh, 16), (fresh, 17)) is None
    assert not any(reason.startswith("not run") for reason, _, _ in out_of_scope_spans(module, source, "hotstuff"))
    module = "hotstuff_spec/leader_election.py"
    source = (REPOSITORY / module).read_text()
    schedule = _line_of(module, "return config.leader(view)")  # ConfigSchedule.leader, the first such line
    pick = _line_of(module, 'ordered[int(digest(("leader-reputation", view), 8), 16) % len(ordered)]')
    reputation = out_of_scope_spans(module, source, "reputation")
    assert exclusion_reason(reputation, (schedule, 15), (schedule, 16)) == "not run under reputation"
    assert exclusion_reason(reputation, (pick, 20), (pick, 21)) is None  # reached: collector -> elect
    assert exclusion_reason(out_of_scope_spans(module, source, "two-chain"), (pick, 20), (pick, 21)) == "not run under two-chain"


def test_an_equivalent_scoped_to_some_rules_matches_only_under_them():
    scoped = Equivalent("hotstuff_spec/safety_rules.py", "core/NumberReplacer", "line", 70, "why", rules=("two-chain",))
    assert equivalent_for(_mutant("a"), [scoped], "two-chain") is scoped
    assert equivalent_for(_mutant("a"), [scoped]) is None and equivalent_for(_mutant("a"), [scoped], "reputation") is None
    unscoped = Equivalent("hotstuff_spec/safety_rules.py", "core/NumberReplacer", "line", 70, "why")
    assert equivalent_for(_mutant("a"), [unscoped], "two-chain-reputation") is unscoped


def test_every_rules_scope_in_the_equivalents_list_names_a_registered_protocol():
    for entry in load_equivalents(REPOSITORY / "docs" / "mutation-equivalent.toml"):
        assert entry.rules is None or (entry.rules and set(entry.rules) <= set(DEFAULT_MODULES)), entry


def _cosmic_ray():
    if os.environ.get("CI"):  # CI installs the mutation extra: a missing Cosmic Ray must fail there, not skip
        import cosmic_ray
    else:
        cosmic_ray = pytest.importorskip("cosmic_ray")
    return cosmic_ray


def test_a_fixed_sample_of_safety_rules_mutants_through_the_runner(tmp_path):
    """Seed 56 draws six of the 120 in-scope mutants of safety_rules.py: four killed by the quick
    audit's first checks, one (views compared with `is`) killed only by the decisions check, and
    one listed equivalent (b2.view <= b1.view + 1), counted without running it (a full audit it would
    survive). An edit of safety_rules.py moves the sample."""
    _cosmic_ray()
    from model_check.mutation import retally, run_mutation

    report = run_mutation("quick", ["hotstuff_spec/safety_rules.py"], sample=6, seed=56, jobs=2, out=tmp_path,
                          timeout=900, check_clean=False, run_listed_equivalents=False)
    assert report.excluded == {"annotation": 66, "describe()": 9} and report.not_sampled == 114
    assert (report.generated, report.killed, report.survived, report.timed_out, report.equivalent, report.errors) == (6, 5, 0, 0, 1, 0)
    [equivalent] = report.survivors
    assert equivalent["operator"] == "core/ReplaceComparisonOperator_Eq_LtE" and equivalent["column"] == 55 and equivalent["why"]
    assert equivalent["not_run"] and report.equivalent_not_run == 1 and "1 listed, not run" in report.table()
    assert report.score == 1.0 and (Path(tmp_path) / "report.json").is_file()
    recounted = retally(tmp_path)
    assert (recounted.generated, recounted.killed, recounted.equivalent, recounted.equivalent_not_run) == (6, 5, 1, 1)
    # --rerun-survivors: the one survivor is a listed equivalent, so nothing runs again
    from model_check.mutation import MutationInputError, rerun_survivors

    said = []
    assert rerun_survivors(tmp_path, progress=said.append).killed == 5 and said == ["no survivor to run again"]
    saved = json.loads((Path(tmp_path) / "report.json").read_text())
    (Path(tmp_path) / "report.json").write_text(json.dumps(saved | {"modules_digest": "another spec"}))
    with pytest.raises(MutationInputError, match="mutant positions would not match"):
        rerun_survivors(tmp_path)


def test_the_mutation_command_audits_a_variant_with_rules(tmp_path, capsys):
    """--rules two-chain: seed 29 draws two of the 84 in-scope mutants of two_chain.py, `and` ->
    `or` in the commit rule (killed by the two-chain quick audit) and the lock's `>` -> `>=`
    (listed equivalent, counted without running). The kill command is the two-chain audit, and the
    rules are in report.json, the table's heading, --retally's recount and --rerun-survivors'."""
    _cosmic_ray()
    from hotswarm.cli import main

    out = tmp_path / "run"
    argv = ["mutation", "--rules", "two-chain", "--modules", "hotstuff_spec/two_chain.py", "--sample", "2", "--seed", "29",
            "--jobs", "1", "--skip-clean-check", "--skip-listed-equivalents", "--timeout", "900", "--quiet", "--out", str(out)]
    assert main([*argv, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["rules"] == "two-chain" and report["modules"] == ["hotstuff_spec/two_chain.py"]
    assert (report["generated"], report["killed"], report["survived"], report["equivalent"], report["errors"]) == (2, 1, 0, 1, 0)
    assert report["excluded"] == {"annotation": 22} and report["not_sampled"] == 82 and report["score"] == 1.0
    [equivalent] = report["survivors"]
    assert equivalent["line"] == "return qc.block if qc.block.view > locked.view else locked" and equivalent["not_run"]
    assert "audit --rules two-chain --profile quick --fail-fast" in (out / "cosmic-ray.toml").read_text()
    assert json.loads((out / "report.json").read_text())["rules"] == "two-chain"
    assert main(["mutation", "--retally", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert table.startswith("mutation score of hotswarm audit --rules two-chain --profile quick\n") and "killed                    1" in table
    assert main(["mutation", "--rerun-survivors", "--rules", "two-chain", "--jobs", "1", "--quiet", "--out", str(out)]) == 0
    assert "score                     100.0% = 1 / (2 - 1)" in capsys.readouterr().out  # nothing to run again
    # the run audited two-chain: recounting it as another protocol is bad input
    assert main(["mutation", "--retally", "--rules", "hotstuff", "--out", str(out)]) == 2
    assert "audited --rules two-chain, not hotstuff" in capsys.readouterr().err


def test_unknown_rules_are_bad_input_to_the_mutation_command(capsys):
    from hotswarm.cli import main

    with pytest.raises(SystemExit) as usage:
        main(["mutation", "--rules", "no-such-protocol"])
    assert usage.value.code == 2 and "invalid choice: 'no-such-protocol'" in capsys.readouterr().err


@pytest.mark.slow
def test_the_quick_audit_kills_every_non_equivalent_mutant_of_safety_rules(tmp_path):
    _cosmic_ray()
    from model_check.mutation import run_mutation

    report = run_mutation("quick", ["hotstuff_spec/safety_rules.py"], jobs=2, out=tmp_path)
    assert report.generated == 120 and report.survived == 0 and report.timed_out == 0 and report.score >= 0.95, report.table()


def test_bad_input_is_a_mutation_input_error(tmp_path):
    from model_check.mutation import MutationInputError, run_mutation

    for arguments in ({"profile": "nope"}, {"modules": ["hotstuff_spec/absent.py"]}, {"jobs": 0}, {"repository": tmp_path},
                      {"rules": "nope"}, {"rules": "no-lock-check"}):
        with pytest.raises(MutationInputError):
            run_mutation(**{"out": tmp_path / "out"} | arguments)
