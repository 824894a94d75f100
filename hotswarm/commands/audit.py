"""`hotswarm audit`: audit a consensus change — proofs, checks, mutants, fuzz, Twins, corpus, diff."""

from __future__ import annotations

import argparse
from pathlib import Path

from infrastructure.stopping import Stopped, on_stop
from model_check.audit import MEASURED_SECONDS, PROFILES, AuditInputError, run_audit
from model_check.audit_reports import (
    behavioural_diff,
    json_report,
    junit_xml,
    markdown,
    terminal_footer,
    terminal_header,
    terminal_row,
    terminal_table,
)

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from ..progress import Meter, add_progress_arguments, progress_wanted
from ..reports import write_atomically


def register(subparsers) -> None:
    parser = subparsers.add_parser("audit", help="audit the consensus rules: proofs, bounded checks, mutants, fuzz, Twins, corpus")
    parser.add_argument("--profile", choices=sorted(PROFILES), default="quick", help="how much to check (default quick)")
    parser.add_argument("--rules", default="hotstuff", help="rules under audit: hotstuff, two-chain, reputation, two-chain-reputation, a mutant name, or package.module:ATTRIBUTE")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fuzz campaign and the Twins sample (default 0)")
    parser.add_argument("--out", default="audit-out", help="directory for counterexample schedules (default audit-out)")
    parser.add_argument("--junit", metavar="FILE", help="write a JUnit XML report (one test case per check)")
    parser.add_argument("--markdown", metavar="FILE", help="write a Markdown report (pull-request comment, job summary)")
    parser.add_argument("--json", metavar="FILE", help="write every figure as JSON (the input of a later --baseline)")
    parser.add_argument("--baseline", metavar="FILE", help="a previous audit's JSON: fail if reachable behaviour changed")
    parser.add_argument("--accept-changes", action="store_true", help="report behaviour changes against --baseline without failing")
    add_progress_arguments(parser, "print the table of checks at the end, not row by row as they finish, and no progress on stderr")
    parser.add_argument("--fail-fast", action="store_true",
                        help="stop at the first failed check and exit 1 (checks run cheapest first; what `hotswarm mutation` uses)")
    parser.set_defaults(handler=handle)


def _load_baseline(path: str) -> dict:
    from infrastructure.json_files import read_json

    document = read_json(path, "baseline", UsageError)
    if not isinstance(document, dict) or not isinstance(document.get("checks"), list):
        raise UsageError(f"baseline {path} is not a hotswarm audit JSON report")
    return document


def print_stopped_audit(stop: Stopped) -> None:
    """The partial summary of an audit stopped by a signal: the checks finished (their rows are
    printed already unless --quiet), and no report file."""
    finished = stop.partial if isinstance(stop.partial, list) else []
    failed = sum(not o.passed for o in finished)
    print(f"STOPPED by {stop.name} after {len(finished)} checks ({failed} failed): not a verdict; no report written",
          flush=True)


def handle(args: argparse.Namespace) -> int:
    baseline = _load_baseline(args.baseline) if args.baseline else None

    meter = Meter(progress_wanted(args), "checks")
    expected = MEASURED_SECONDS.get(args.profile, {})  # per unit of checks: the share of the run each one takes
    finished: set[str] = set()
    checks = 0

    def progress(outcome) -> None:  # each check is printed once: as it finishes, or (--quiet) in the final table
        nonlocal checks
        if not args.quiet:
            print(terminal_row(outcome), flush=True)
        checks += 1
        finished.update(unit for unit in expected if outcome.key.startswith(unit) or outcome.group == unit)
        meter.update(checks, fraction=sum(expected[unit] for unit in finished) / (sum(expected.values()) or 1))

    if not args.quiet:
        print(terminal_header(), flush=True)
    try:
        with on_stop(print_stopped_audit):
            outcomes, summary = run_audit(args.profile, args.rules, Path(args.out), args.seed, progress,
                                          fail_fast=args.fail_fast)
    except AuditInputError as error:
        raise UsageError(str(error)) from None
    changes = None
    if baseline is not None:
        changes = behavioural_diff(baseline, outcomes)
        same_code = baseline.get("spec_digest") == summary["spec_digest"] and baseline.get("rules_digest") == summary["rules_digest"]
        if not changes:
            summary["diff_verdict"] = ("No change: same code, same reachable behaviour." if same_code else
                                       "Refactor: the spec or rules digest changed, the reachable behaviour is identical.")
        else:
            summary["diff_verdict"] = (f"Reachable behaviour changed in {len({c.key for c in changes})} checks"
                                       + (" (accepted with --accept-changes)." if args.accept_changes else "."))
        summary["behaviour_changed"] = bool(changes)
        summary["changes_accepted"] = bool(changes) and args.accept_changes
    print(terminal_table(outcomes) if args.quiet else terminal_footer(outcomes))
    if changes is not None:
        print(summary["diff_verdict"])
        for change in changes:
            print(f"  {change.key}: {change.what} {change.before} -> {change.after} {change.detail}".rstrip())
    if args.junit:
        write_atomically(args.junit, junit_xml(outcomes))
    if args.markdown:
        write_atomically(args.markdown, markdown(outcomes, changes, summary))
    if args.json:
        write_atomically(args.json, json_report(outcomes, changes, summary))
    failed = not summary["passed"] or (bool(changes) and not args.accept_changes)
    return EXIT_VIOLATION if failed else EXIT_OK
