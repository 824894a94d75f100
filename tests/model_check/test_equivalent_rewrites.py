"""Equivalent rewrites of every Rules function pass the audit with an empty behavioural diff.

examples/equivalent_rules.py holds three rewrites of each of the seven rule functions. Each is audited
as a consensus change named `examples.equivalent_rules:NAME` against the unmutated protocol: the groups
that run the audited rules (proofs, bounded exhaustive checks, fuzz, Twins) must pass with exactly the
baseline's observed figures (state counts under the same reduction, reachable outcomes, campaign
figures). One rewrite per function runs by default; all 21 with `-m slow`. One goes through the
command line with `--baseline`, as a pull request would.
"""

from __future__ import annotations

import json

import pytest

from examples import equivalent_rules
from hotswarm.cli import main
from model_check.audit import PROFILES, exhaustive_checks, fuzz_checks, load_rules, proof_checks, twins_checks
from model_check.audit_reports import behavioural_diff

PROFILE = PROFILES["quick"]
FIRST_OF_EACH = [functions[0].__name__ for functions in equivalent_rules.REWRITES.values()]
THE_REST = [f.__name__ for functions in equivalent_rules.REWRITES.values() for f in functions[1:]]


def _rules_groups(spec: str, out) -> list:
    rules = load_rules(spec)
    return [*proof_checks(PROFILE, rules), *exhaustive_checks(PROFILE, spec, out), *fuzz_checks(PROFILE, spec, 0, out),
            *twins_checks(PROFILE, spec, 0, out)]


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    outcomes = _rules_groups("hotstuff", tmp_path_factory.mktemp("baseline"))
    assert all(o.passed for o in outcomes)
    return {"checks": [{"key": o.key, "observed": o.observed} for o in outcomes]}


def _assert_equivalent(name: str, baseline: dict, out) -> None:
    outcomes = _rules_groups(f"examples.equivalent_rules:{name.upper()}", out)
    assert all(o.passed for o in outcomes), [o.key for o in outcomes if not o.passed]
    assert behavioural_diff(baseline, outcomes) == []


@pytest.mark.parametrize("name", FIRST_OF_EACH)
def test_a_rewrite_of_each_rule_changes_no_behaviour(name, baseline, tmp_path):
    _assert_equivalent(name, baseline, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("name", THE_REST)
def test_every_other_rewrite_changes_no_behaviour(name, baseline, tmp_path):
    _assert_equivalent(name, baseline, tmp_path)


def test_the_lock_comparison_written_with_greater_or_equal_passes_the_baseline_diff(tmp_path):
    """The issue's false alarm: `>` became `>=` in the lock rule, a difference no run can reach."""
    base = tmp_path / "main.json"
    assert main(["audit", "--quiet", "--out", str(tmp_path / "a"), "--json", str(base)]) == 0
    report = tmp_path / "pr.json"
    code = main(["audit", "--quiet", "--rules", "examples.equivalent_rules:LOCK_ON_TWO_CHAIN_OR_EQUAL", "--out",
                 str(tmp_path / "b"), "--baseline", str(base), "--json", str(report)])
    document = json.loads(report.read_text())
    assert code == 0, document.get("changes")
    assert not document.get("changes")
