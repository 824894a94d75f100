"""Audit reports as text: terminal table, JUnit XML, Markdown, JSON, and the behavioural diff to a baseline."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field


@dataclass
class CheckOutcome:
    """One audit check. `observed` holds what the behavioural diff compares (state counts,
    reachable outcome signatures, counterexample lengths); `figures` everything else worth showing."""

    group: str
    name: str
    passed: bool
    seconds: float
    message: str
    figures: dict = field(default_factory=dict)
    observed: dict = field(default_factory=dict)
    counterexample: str | None = None

    @property
    def key(self) -> str:
        return f"{self.group}/{self.name}"


@dataclass
class Change:
    """How one check's observed behaviour differs from the baseline's."""

    key: str
    what: str  # "distinct_states", "outcomes", "counterexample_length", "check added", "check removed", ...
    before: object
    after: object
    detail: str = ""


def terminal_table(outcomes: list[CheckOutcome]) -> str:
    width = max([len(o.key) for o in outcomes] + [10])
    lines = [f"{'check':<{width}}  result  seconds  detail", f"{'-' * width}  ------  -------  ------"]
    for outcome in outcomes:
        verdict = "pass" if outcome.passed else "FAIL"
        lines.append(f"{outcome.key:<{width}}  {verdict:<6}  {outcome.seconds:>7.2f}  {outcome.message}")
    failed = sum(not o.passed for o in outcomes)
    lines.append(f"audit: {len(outcomes) - failed} passed, {failed} failed")
    return "\n".join(lines)


def junit_xml(outcomes: list[CheckOutcome], suite: str = "hotswarm-audit") -> str:
    failures = sum(not o.passed for o in outcomes)
    root = ET.Element("testsuites", name=suite, tests=str(len(outcomes)), failures=str(failures))
    groups: dict[str, list[CheckOutcome]] = {}
    for outcome in outcomes:
        groups.setdefault(outcome.group, []).append(outcome)
    for group, members in groups.items():
        element = ET.SubElement(
            root, "testsuite", name=f"{suite}.{group}", tests=str(len(members)),
            failures=str(sum(not o.passed for o in members)), time=f"{sum(o.seconds for o in members):.3f}",
        )
        for outcome in members:
            case = ET.SubElement(element, "testcase", classname=f"{suite}.{group}", name=outcome.name, time=f"{outcome.seconds:.3f}")
            if not outcome.passed:
                message = outcome.message + (f" (counterexample: {outcome.counterexample})" if outcome.counterexample else "")
                failure = ET.SubElement(case, "failure", message=message, type="PropertyViolation")
                failure.text = json.dumps(outcome.figures, indent=1, default=str)
            elif outcome.figures:
                ET.SubElement(case, "system-out").text = json.dumps(outcome.figures, default=str)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def markdown(outcomes: list[CheckOutcome], changes: list[Change] | None, summary: dict) -> str:
    failed = [o for o in outcomes if not o.passed]
    head = "✅ audit passed" if not failed else f"❌ audit failed: {len(failed)} of {len(outcomes)} checks"
    lines = [f"## hotswarm audit ({summary.get('profile')}): {head}", ""]
    lines.append(f"spec digest `{summary.get('spec_digest', '')[:16]}`, rules digest `{summary.get('rules_digest', '')[:16]}`, "
                 f"{summary.get('seconds', 0):.1f} s")
    lines += ["", "| check | result | seconds | detail |", "|---|---|---|---|"]
    for outcome in outcomes:
        detail = outcome.message.replace("|", "\\|")
        if outcome.counterexample:
            detail += f" — `{outcome.counterexample}`"
        lines.append(f"| `{outcome.key}` | {'pass' if outcome.passed else '**FAIL**'} | {outcome.seconds:.2f} | {detail} |")
    if changes is not None:
        lines += ["", "### Behaviour compared with the baseline", ""]
        if not changes:
            lines.append(summary.get("diff_verdict", "No change in reachable behaviour."))
        else:
            lines.append(summary.get("diff_verdict", ""))
            lines += ["", "| check | what | before | after | detail |", "|---|---|---|---|---|"]
            for change in changes:
                lines.append(f"| `{change.key}` | {change.what} | {change.before} | {change.after} | {change.detail} |")
    return "\n".join(lines) + "\n"


def json_report(outcomes: list[CheckOutcome], changes: list[Change] | None, summary: dict) -> str:
    document = {
        **summary,
        "checks": [asdict(o) | {"key": o.key} for o in outcomes],
        "changes": None if changes is None else [asdict(c) for c in changes],
    }
    return json.dumps(document, indent=1, sort_keys=True, default=str) + "\n"


def _sample(items: set, limit: int = 2) -> str:
    return ", ".join(sorted(map(str, items))[:limit]) + (" …" if len(items) > limit else "")


def behavioural_diff(baseline: dict, outcomes: list[CheckOutcome]) -> list[Change]:
    """Compare each check's `observed` figures with the baseline audit's (same keys)."""
    before = {c["key"]: c.get("observed", {}) for c in baseline.get("checks", [])}
    after = {o.key: o.observed for o in outcomes}
    changes: list[Change] = []
    for key in sorted(set(before) | set(after)):
        if key not in after:
            if before[key]:
                changes.append(Change(key, "check removed", "present", "absent"))
            continue
        if key not in before:
            if after[key]:
                changes.append(Change(key, "check added", "absent", "present"))
            continue
        old, new = before[key], after[key]
        for what in sorted(set(old) | set(new)):
            a, b = old.get(what), new.get(what)
            if isinstance(a, list) or isinstance(b, list):
                gone, added = set(map(str, a or [])) - set(map(str, b or [])), set(map(str, b or [])) - set(map(str, a or []))
                if gone or added:
                    detail = "; ".join(part for part in (
                        f"new: {_sample(added)}" if added else "", f"gone: {_sample(gone)}" if gone else "") if part)
                    changes.append(Change(key, what, f"{len(a or [])} items", f"{len(b or [])} items", detail))
            elif a != b:
                detail = f"{b - a:+d} ({(b - a) / a:+.1%})" if isinstance(a, int) and isinstance(b, int) and a else ""
                changes.append(Change(key, what, a, b, detail))
    return changes
