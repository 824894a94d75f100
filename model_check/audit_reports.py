"""Audit reports as text: terminal table, JUnit XML, Markdown, JSON, and the behavioural diff to a baseline."""

from __future__ import annotations

import json
import os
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
    counterexample: str | None = None  # the saved schedule: `hotswarm replay` it
    evidence: dict = field(default_factory=dict)  # a failure's counterexample: property, length, explanation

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


KEY_WIDTH = 48  # of the check column when rows are printed as the checks finish


def replay_command(path: str) -> str:
    return f"hotswarm replay {path}"


def terminal_header(width: int = KEY_WIDTH) -> str:
    return f"{'check':<{width}}  result  seconds  detail\n{'-' * width}  ------  -------  ------"


def terminal_row(outcome: CheckOutcome, width: int = KEY_WIDTH) -> str:
    """One check's line; a failure's evidence (what happened, how to replay it) indented below it."""
    verdict = "pass" if outcome.passed else "FAIL"
    lines = [f"{outcome.key:<{width}}  {verdict:<6}  {outcome.seconds:>7.2f}  {outcome.message}"]
    if not outcome.passed:
        if outcome.evidence.get("explanation"):
            lines.append(f"    {outcome.evidence['explanation']}")
        if outcome.counterexample:
            lines.append(f"    replay with: {replay_command(outcome.counterexample)}")
    return "\n".join(lines)


def terminal_footer(outcomes: list[CheckOutcome]) -> str:
    failed = sum(not o.passed for o in outcomes)
    return f"audit: {len(outcomes) - failed} passed, {failed} failed"


def terminal_table(outcomes: list[CheckOutcome]) -> str:
    width = max([len(o.key) for o in outcomes] + [10])
    return "\n".join([terminal_header(width), *(terminal_row(o, width) for o in outcomes), terminal_footer(outcomes)])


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
                message = outcome.message
                if outcome.counterexample:
                    message += f" (counterexample: {outcome.counterexample}; replay with: {replay_command(outcome.counterexample)})"
                failure = ET.SubElement(case, "failure", message=message, type="PropertyViolation")
                explanation = outcome.evidence.get("explanation")
                failure.text = (f"{explanation}\n" if explanation else "") + json.dumps(outcome.figures, indent=1, default=str)
            elif outcome.figures:
                ET.SubElement(case, "system-out").text = json.dumps(outcome.figures, default=str)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def _relative(path: str, out: str | None) -> str:
    """`path` relative to the audit's output folder when it lies inside it (the folder CI uploads)."""
    if out is None:
        return path
    relative = os.path.relpath(path, out)
    return path if relative.startswith("..") else relative


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown(outcomes: list[CheckOutcome], changes: list[Change] | None, summary: dict) -> str:
    """Ready for a pull request: the failures first, each with its evidence and replay command
    (paths relative to the output folder); the passing checks collapsed under <details>."""
    failed = [o for o in outcomes if not o.passed]
    passed = [o for o in outcomes if o.passed]
    out = summary.get("out")
    changed = len({c.key for c in changes or ()})
    if failed:
        head = f"❌ audit failed: {len(failed)} of {len(outcomes)} checks"
    elif changed and not summary.get("changes_accepted"):  # the run fails on it (exit 1), so must its headline
        head = f"❌ reachable behaviour changed against the baseline in {changed} checks (all {len(outcomes)} checks pass)"
    else:
        head = "✅ audit passed" + (f"; behaviour changed in {changed} checks, accepted" if changed else "")
    lines = [f"## hotswarm audit ({summary.get('profile')}): {head}", ""]
    lines.append(f"spec digest `{summary.get('spec_digest', '')[:16]}`, rules digest `{summary.get('rules_digest', '')[:16]}`, "
                 f"{summary.get('seconds', 0):.1f} s")
    if failed:
        lines += ["", "### Failures", ""]
        if any(o.counterexample for o in failed):
            lines += ["Replay commands name files in the audit's output folder"
                      + (f" (`{out}`)" if out else "") + ": run them from there.", ""]
    for outcome in failed:
        evidence = outcome.evidence
        title = f"#### ❌ `{outcome.key}`"
        if evidence.get("property"):
            title += f": {evidence['property']}"
            if evidence.get("length") is not None:
                title += f", counterexample of {evidence['length']} steps"
        lines += [title, "", outcome.message, ""]
        if evidence.get("explanation"):
            lines += [evidence["explanation"], ""]
        if outcome.counterexample:
            lines += ["```", replay_command(_relative(outcome.counterexample, out)), "```", ""]
    if passed:
        lines += ["", f"<details><summary>{len(passed)} passing checks</summary>", "",
                  "| check | result | seconds | detail |", "|---|---|---|---|"]
        for outcome in passed:
            detail = _cell(outcome.message)
            if outcome.counterexample:
                detail += f" — `{_relative(outcome.counterexample, out)}`"
            lines.append(f"| `{outcome.key}` | pass | {outcome.seconds:.2f} | {detail} |")
        lines += ["", "</details>"]
    if changes is not None:
        lines += ["", "### Behaviour compared with the baseline", ""]
        if not changes:
            lines.append(summary.get("diff_verdict", "No change in reachable behaviour."))
        else:
            lines.append(summary.get("diff_verdict", ""))
            lines += ["", "| check | what | before | after | detail |", "|---|---|---|---|---|"]
            for change in changes:
                lines.append(f"| `{change.key}` | {_cell(change.what)} | {_cell(str(change.before))} | {_cell(str(change.after))} "
                             f"| {_cell(change.detail)} |")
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
