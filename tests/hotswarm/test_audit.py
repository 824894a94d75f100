"""`hotswarm audit`: a clean audit passes, a mutated Rules fails by name, and the behavioural diff
tells a refactor from a change in reachable behaviour."""

import json
import textwrap
import xml.etree.ElementTree as ET

import pytest

from hotswarm.cli import main

EQUIVALENT_RULES = '''
from dataclasses import replace

from hotstuff_spec import HOTSTUFF
from hotstuff_spec.types import extends


def safe_node_rewritten(block, qc, locked):
    """The same rule, written the other way round."""
    if qc.view > locked.view:
        return True
    return extends(block, locked)


REFACTORED = replace(HOTSTUFF, name="refactored", safe_node=safe_node_rewritten)
NO_RESENT_VOTES = replace(HOTSTUFF, name="no-resent-votes", new_view_carries_vote=False)
'''


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """One clean quick audit, with every report written."""
    directory = tmp_path_factory.mktemp("audit")
    paths = {kind: directory / f"report.{kind}" for kind in ("json", "xml", "md")}
    code = main(["audit", "--quiet", "--out", str(directory / "out"), "--json", str(paths["json"]),
                 "--junit", str(paths["xml"]), "--markdown", str(paths["md"])])
    return code, paths, directory


@pytest.fixture
def rules_module(tmp_path, monkeypatch):
    (tmp_path / "audited_rules.py").write_text(textwrap.dedent(EQUIVALENT_RULES))
    monkeypatch.syspath_prepend(str(tmp_path))
    return "audited_rules"


def test_a_clean_audit_passes_and_writes_every_report(baseline):
    code, paths, _ = baseline
    assert code == 0
    document = json.loads(paths["json"].read_text())
    groups = {check["group"] for check in document["checks"]}
    assert groups == {"proofs", "decisions", "hostile-input", "timers", "fifo", "step-contract", "boundaries", "memo", "exhaustive", "mutants", "fuzz", "twins", "corpus"}
    assert document["passed"] and len(document["spec_digest"]) == 64 and len(document["rules_digest"]) == 64
    exhaustive = {c["name"]: c for c in document["checks"] if c["group"] == "exhaustive"}
    assert exhaustive["honest n=4 v<=1"]["observed"]["distinct_states"] == 222
    assert all(c["passed"] for c in document["checks"] if c["group"] == "mutants")
    suites = ET.fromstring(paths["xml"].read_text())
    assert int(suites.get("tests")) == len(document["checks"]) and suites.get("failures") == "0"
    assert paths["md"].read_text().startswith("## hotswarm audit (quick): ✅ audit passed")


def test_an_audit_of_a_mutated_rules_fails_naming_the_property(baseline, tmp_path, capsys):
    report = tmp_path / "mutant.json"
    junit = tmp_path / "mutant.xml"
    assert main(["audit", "--quiet", "--rules", "quorum-2f", "--out", str(tmp_path), "--json", str(report), "--junit", str(junit)]) == 1
    failed = [c for c in json.loads(report.read_text())["checks"] if not c["passed"]]
    assert any(c["group"] == "exhaustive" and "VIOLATED QuorumIntegrity" in c["message"] for c in failed)
    messages = [f.get("message") for f in ET.fromstring(junit.read_text()).iter("failure")]
    assert any("QuorumIntegrity" in m and "counterexample:" in m for m in messages)
    assert "FAIL" in capsys.readouterr().out


def test_a_refactor_passes_the_baseline_diff_and_says_so(baseline, rules_module, tmp_path, capsys):
    _, paths, _ = baseline
    code = main(["audit", "--quiet", "--rules", f"{rules_module}:REFACTORED", "--baseline", str(paths["json"]), "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "Refactor: the spec or rules digest changed, the reachable behaviour is identical." in out


def test_a_behaviour_change_fails_the_diff_and_shows_what_changed(baseline, rules_module, tmp_path, capsys):
    _, paths, _ = baseline
    markdown = tmp_path / "diff.md"
    code = main(["audit", "--quiet", "--rules", f"{rules_module}:NO_RESENT_VOTES", "--baseline", str(paths["json"]),
                 "--out", str(tmp_path), "--markdown", str(markdown)])
    out = capsys.readouterr().out
    assert code == 1
    assert "Reachable behaviour changed" in out
    assert "exhaustive/liveness, crashed leader n=4 horizon 8: outcomes" in out and "gone:" in out
    assert "### Behaviour compared with the baseline" in markdown.read_text()
    accepted = main(["audit", "--quiet", "--rules", f"{rules_module}:NO_RESENT_VOTES", "--baseline", str(paths["json"]),
                     "--out", str(tmp_path), "--accept-changes"])
    assert accepted == 1  # accepting the change does not excuse the liveness failure it causes


def test_bad_input_exits_2(tmp_path, capsys):
    assert main(["audit", "--rules", "no-such-rules"]) == 2
    assert "unknown rules 'no-such-rules'" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("{}")
    assert main(["audit", "--baseline", str(tmp_path / "bad.json")]) == 2
    assert "not a hotswarm audit JSON report" in capsys.readouterr().err
    assert main(["audit", "--rules", "json:dumps"]) == 2


def test_fail_fast_exits_1_after_the_first_failed_check(tmp_path, capsys):
    report = tmp_path / "fail-fast.json"
    assert main(["audit", "--quiet", "--fail-fast", "--rules", "quorum-2f", "--out", str(tmp_path), "--json", str(report)]) == 1
    checks = json.loads(report.read_text())["checks"]
    assert len(checks) == 1 and not checks[0]["passed"]
