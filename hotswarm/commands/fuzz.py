"""`hotswarm fuzz`: seeded randomized campaigns (random walk, ByzzFuzz, Twins samples) against the
spec or a mutant; a violation is shrunk and saved as a replayable schedule."""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from infrastructure.executors import add_executor_arguments
from infrastructure.stopping import Stopped, on_stop

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from ..outputs import add_corpus_arguments, add_force_argument, output_folder, publish
from ..progress import Meter, add_progress_arguments, progress_wanted
from .common import executor_of, input_errors_as_usage, write_json


def register(subparsers) -> None:
    parser = subparsers.add_parser("fuzz", help="randomized schedules (random walk, ByzzFuzz, Twins samples) with shrinking")
    parser.add_argument("--seed", type=int, default=None, help="master seed (default: drawn from the clock, and printed)")
    limit = parser.add_mutually_exclusive_group()
    limit.add_argument("--budget", type=float, default=None, metavar="SECONDS", help="stop after this long (default 60 s)")
    limit.add_argument("--runs", type=int, default=None, metavar="N", help="stop after N runs (reproducible output)")
    parser.add_argument("--rules", "--mutant", dest="rules", default="hotstuff", metavar="REF",
                        help="rules to fuzz: hotstuff (default), two-chain, reputation, two-chain-reputation, a mutant name or package.module:ATTRIBUTE; --mutant is an alias")
    parser.add_argument("--strategy", action="append", default=None, metavar="NAME",
                        help="Byzantine strategy a walk may draw (repeatable; 'none' and 'twin' included by default)")
    parser.add_argument("--campaign", default="walk,byzzfuzz,twins,rotation",
                        help="comma-separated kinds: walk, byzzfuzz, twins, rotation (default all)")
    add_executor_arguments(parser)
    add_corpus_arguments(parser, "fuzz")
    add_force_argument(parser, published=True)
    parser.add_argument("--shrink-budget", type=float, default=30.0, metavar="SECONDS", help="time allowed for shrinking (default 30 s)")
    parser.add_argument("--json", metavar="FILE", help="also write the summary as JSON")
    add_progress_arguments(parser)
    parser.set_defaults(handler=handle)


def _check(args) -> tuple[list[str], list[str]]:
    from adversaries.fuzz import CAMPAIGNS, DEFAULT_STRATEGIES
    from adversaries.mutants import resolve_rules

    with input_errors_as_usage():
        resolve_rules(args.rules)
    campaigns = [c.strip() for c in args.campaign.split(",") if c.strip()]
    unknown = [c for c in campaigns if c not in CAMPAIGNS]
    if unknown or not campaigns:
        raise UsageError(f"unknown campaign {', '.join(unknown) or '(none)'}; known: {', '.join(CAMPAIGNS)}")
    strategies = list(args.strategy) if args.strategy else list(DEFAULT_STRATEGIES)
    bad = [s for s in strategies if s not in DEFAULT_STRATEGIES]
    if bad:
        raise UsageError(f"unknown strategy {', '.join(bad)}; known: {', '.join(DEFAULT_STRATEGIES)}")
    if args.runs is not None and args.runs < 1:
        raise UsageError(f"--runs must be at least 1, got {args.runs}")
    if args.budget is not None and args.budget <= 0:
        raise UsageError(f"--budget must be positive, got {args.budget}")
    return campaigns, strategies


def print_stopped_campaign(stop: Stopped) -> None:
    """The partial summary of a campaign stopped by a signal: the runs done and what they found."""
    from adversaries.fuzz import CampaignReport

    report = stop.partial
    if not isinstance(report, CampaignReport):
        print(f"STOPPED by {stop.name} before the first run; nothing written", flush=True)
        return
    print(f"STOPPED by {stop.name} after {report.runs} runs ({report.steps} steps) in {report.seconds:.2f} s: "
          f"{report.runs_per_second:.1f} schedules/s, {report.undecided} undecided")
    found = report.violation
    print("no violation in the runs done" if found is None else
          f"VIOLATION {found['property']} in {found['campaign']} run #{found['index']} ({found['label']}), not shrunk "
          "or saved: re-run with the same --seed to save it", flush=True)


def handle(args: argparse.Namespace) -> int:
    campaigns, strategies = _check(args)
    from adversaries.fuzz import LIVENESS, campaign, save_campaign_counterexample

    executor = executor_of(args)

    seed = args.seed if args.seed is not None else int(time.time() * 1000) % 1_000_000
    budget = args.budget if args.runs is None and args.budget is not None else (60.0 if args.runs is None else None)
    limit = f"{args.runs} runs" if args.runs is not None else f"budget {budget:g} s"
    print(f"hotswarm fuzz: seed {seed}, rules {args.rules}, campaigns {','.join(campaigns)}, {limit}")
    meter = Meter(progress_wanted(args), "runs", total=args.runs)

    def progress(report) -> None:  # a share of --runs, or of the time budget
        meter.update(report.runs, fraction=None if budget is None else (time.monotonic() - meter.start) / budget)

    with on_stop(print_stopped_campaign), executor:
        report = campaign(campaigns, args.rules, seed, runs=args.runs, budget=budget, strategies=strategies,
                          executor=executor, progress=progress)
    print(f"runs {report.runs} ({report.steps} steps) in {report.seconds:.2f} s: {report.runs_per_second:.1f} schedules/s, "
          f"{report.undecided} undecided")
    summary = {"seed": seed, "rules": args.rules, "campaigns": campaigns, "runs": report.runs, "steps": report.steps,
               "seconds": round(report.seconds, 3), "schedules_per_second": round(report.runs_per_second, 1),
               "undecided": report.undecided, "violation": None}
    status = EXIT_OK
    if report.violation is not None:
        status = EXIT_VIOLATION
        v = report.violation
        verdict = v["property"]  # what the campaign's run showed; the re-run reproduces it
        name = f"{args.rules}-{verdict}-{v['campaign']}-s{seed}-r{v['index']}.json"
        folder = output_folder(args, "fuzz")
        with tempfile.TemporaryDirectory(prefix=".hotswarm-fuzz-") as scratch, \
                on_stop(lambda stop: print(f"VIOLATION {verdict} found after {report.runs} runs ({v['campaign']} run "
                                           f"#{v['index']}); STOPPED by {stop.name} while shrinking it, nothing saved: "
                                           f"re-run with --seed {seed} to save it", flush=True)):
            saved, shrunk = save_campaign_counterexample(v, args.rules, seed, os.path.join(scratch, name), "hotswarm fuzz",
                                                         strategies, shrink_budget=args.shrink_budget)
            path, note = publish(Path(saved), folder / name, args.force)
        print(f"VIOLATION {verdict} found after {report.runs} runs, {report.seconds:.2f} s "
              f"({v['campaign']} run #{v['index']}, {v['label']}): {v['reason']}")
        continuation = " plus the synchronous continuation the replay regenerates" if verdict == LIVENESS else ""
        if shrunk.verdict != verdict:
            continuation += f" showing {shrunk.verdict}, a shorter safety violation"
        print(f"schedule of {shrunk.raw_length} events shrunk to {len(shrunk.events)}{continuation} "
              f"({shrunk.evaluations} replays, {shrunk.seconds:.1f} s): {path}{note}")
        print(f"replay with: hotswarm replay {path}")
        summary["violation"] = {"property": verdict, "reason": v["reason"], "campaign": v["campaign"], "run": v["index"],
                                "label": v["label"], "raw_length": shrunk.raw_length, "shrunk_length": len(shrunk.events),
                                "shrunk_property": shrunk.verdict,
                                "shrink_seconds": round(shrunk.seconds, 3), "file": str(path),
                                "seconds_to_find": round(report.seconds, 3)}
    else:
        print("no violation found")
    if args.json:
        write_json(args.json, summary)
    return status
