"""`hotswarm check`: exhaustive bounded model checking of the spec (or a mutant) within bounds."""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from infrastructure.executors import add_executor_arguments

from ..exits import EXIT_NO_VERDICT, EXIT_OK, EXIT_VIOLATION, UsageError
from .common import executor_of, input_errors_as_usage, integers, write_json

NETWORKS = ("reliable", "lossy", "duplicating", "reordering", "fifo")


def register(subparsers) -> None:
    parser = subparsers.add_parser("check", help="model-check safety (and liveness) of the spec or a mutant within bounds")
    parser.add_argument("--n", type=int, default=None, help="replicas (default 4, or the mutant's corpus scenario)")
    parser.add_argument("--f", type=int, default=None, help="Byzantine replicas tolerated (default (n-1)//3)")
    parser.add_argument("--views", type=int, default=None, help="view bound: states past it are not expanded (default 2)")
    parser.add_argument("--byzantine", metavar="STRATEGY", help="behaviour of one faulty replica (see the adversaries registry)")
    parser.add_argument("--byzantine-replica", type=int, default=None, metavar="R", help="which replica is Byzantine (default n-1)")
    parser.add_argument("--twins", type=int, action="append", default=None, metavar="R", help="add a twin node for replica R (repeatable)")
    parser.add_argument("--leaders", metavar="L,L,...", help="explicit leaders of views 1.., then round-robin")
    parser.add_argument("--rules", "--mutant", dest="rules", metavar="REF",
                        help="rules to check: hotstuff (default), a mutant (alone: its corpus scenario; `hotswarm mutants` "
                             "lists them) or package.module:ATTRIBUTE; --mutant is an alias")
    parser.add_argument("--network", metavar="KIND[,KIND]", help=f"network semantics, any of {', '.join(NETWORKS)} (default reliable,reordering)")
    parser.add_argument("--timeouts", choices=("always", "when_idle", "never"), help="when timers may fire (default when_idle)")
    parser.add_argument("--max-in-flight", type=int, default=None, help="do not expand states with more messages in flight")
    parser.add_argument("--depth", type=int, default=None, help="depth bound (the result is then incomplete)")
    parser.add_argument("--max-states", type=int, default=None, help="state bound (the result is then incomplete)")
    parser.add_argument("--max-memory", type=float, default=None, metavar="MB",
                        help="stop, incomplete, when the checker's memory passes MB (default: 80%% of physical memory)")
    parser.add_argument("--liveness", action="store_true", help="also check CommitsInWindow (every honest replica commits within the premise window after GST) on fair lassos")
    parser.add_argument("--gst", type=int, default=None, help="with --liveness: the step from which the network is timely (default 0)")
    parser.add_argument("--reduce", choices=("none", "symmetry", "por", "all"), default="none",
                        help="state-space reduction: symmetry (twin pairs), por (dead deliveries first; safety only), "
                             "all (both); default none")
    parser.add_argument("--strategy", choices=("bfs", "dfs"), default="bfs", help="search order (bfs gives shortest counterexamples)")
    parser.add_argument("--out", metavar="FILE", help="where to write the counterexample schedule (default counterexample-RULES.json)")
    parser.add_argument("--svg", metavar="FILE", help="also draw the counterexample as an SVG message-sequence chart")
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_executor_arguments(parser, jobs=1)  # --dask: partition the BFS across a Dask cluster's workers
    parser.set_defaults(handler=handle)


INCOMPLETE = {"max_states": "the --max-states bound was hit", "max_depth": "states at the --depth bound were not expanded",
              "memory": "the --max-memory limit was reached; raise it or tighten the bounds",
              "violation": "the search stopped at its first violation"}


def memory_limit(requested: float | None) -> float | None:
    from model_check.engine import default_memory_limit_mb

    if requested is not None and requested <= 0:
        raise UsageError(f"--max-memory must be a positive number of MB, got {requested:g}")
    return requested if requested is not None else default_memory_limit_mb()


def network_fields(text: str | None, timeouts: str | None) -> dict:
    fields: dict = {}
    for kind in (text.split(",") if text else []):
        kind = kind.strip()
        if kind not in NETWORKS:
            raise UsageError(f"--network: unknown kind {kind!r}; choose from {', '.join(NETWORKS)}")
        if kind == "lossy":
            fields["lossy"] = True
        elif kind == "duplicating":
            fields["duplicating"] = True
        elif kind == "fifo":
            fields["ordered"] = True
    if timeouts:
        fields["timeouts"] = timeouts
    return fields


def scenario_and_bounds(args: argparse.Namespace):
    """The corpus entry of a mutant's --rules when no scenario flag is given, else a scenario from flags."""
    from adversaries.mutants import MUTANTS, resolve_rules
    from adversaries.scenario import Scenario
    from model_check.corpus import CORPUS, NOT_CAUGHT
    from model_check.hotstuff import Bounds

    with input_errors_as_usage():
        resolve_rules(args.rules or "hotstuff")
    flags = (args.n, args.f, args.views, args.byzantine, args.twins, args.leaders, args.network, args.timeouts, args.max_in_flight)
    rules = args.rules or "hotstuff"
    if rules in MUTANTS and all(flag is None for flag in flags):
        if rules not in CORPUS:
            raise UsageError(f"{rules} has no bounded check scenario: {NOT_CAUGHT[rules]}; give the "
                             "scenario flags (--views, --twins, ...) to check it anyway")
        entry = CORPUS[rules]
        liveness = args.liveness or entry.liveness
        return entry.scenario, entry.bounds, liveness, f"corpus scenario for {rules}: {entry.summary}"
    n = 4 if args.n is None else args.n
    f = (n - 1) // 3 if args.f is None else args.f
    byzantine = None
    if args.byzantine is not None:
        replica = n - 1 if args.byzantine_replica is None else args.byzantine_replica
        if not 0 <= replica < n:
            raise UsageError(f"--byzantine-replica {replica} is not a replica of n={n}")
        byzantine = {replica: args.byzantine}
    leaders = ()
    if args.leaders:
        leaders = integers(args.leaders, ",", f"--leaders must be comma-separated replica ids, got {args.leaders!r}")
    views = 2 if args.views is None else args.views
    if views < 1:
        raise UsageError(f"--views must be at least 1, got {views}")
    scenario = Scenario.make(n, f, rules=rules, byzantine=byzantine, twins=tuple(args.twins or ()), leaders=leaders,
                             network=network_fields(args.network, args.timeouts))
    bounds = Bounds(max_view=views, max_in_flight=args.max_in_flight)
    return scenario, bounds, args.liveness, None


def handle(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from model_check.checking import check_hotstuff
    from model_check.hotstuff import liveness_scenario
    from model_check.render import sequence_chart, write_svg

    scenario, bounds, liveness, note = scenario_and_bounds(args)
    bounds = replace(bounds, max_depth=args.depth if args.depth is not None else bounds.max_depth,
                     max_states=args.max_states if args.max_states is not None else bounds.max_states)
    if liveness and (scenario.adversary is None or scenario.adversary.get("name") != "gst"):
        scenario = liveness_scenario(scenario, horizon=bounds.max_view, gst=args.gst or 0)
        bounds = replace(bounds, max_view=bounds.max_view + 1)
    if note:
        print(note)
    por = args.reduce in ("por", "all")
    extra = {}
    if note is not None:  # the mutant's corpus entry: use the reduction and liveness property it was checked with
        from model_check.corpus import CORPUS

        por = por or CORPUS[args.rules].por
        extra["eventual"] = CORPUS[args.rules].eventual
    if args.dask and (liveness or args.strategy != "bfs" or args.reduce != "none"):
        raise UsageError("--dask runs the BFS safety check only: drop --liveness, --strategy dfs and --reduce")
    cluster = executor_of(args) if args.dask else None
    with input_errors_as_usage(), cluster or contextlib.nullcontext():
        report = check_hotstuff(scenario, bounds, liveness=liveness, strategy=args.strategy, quiet=args.quiet,
                                symmetry=args.reduce in ("symmetry", "all"), por=por,
                                cluster=cluster, max_memory_mb=memory_limit(args.max_memory), **extra)
    summary = report.to_json()
    result = report.result
    print(f"rules {scenario.rules}: n={scenario.n}, f={scenario.f}, nodes {len(scenario.nodes) or scenario.n}, bounds {bounds.to_json()}")
    print(f"{result.distinct_states:,} distinct states, {result.transitions:,} transitions, {result.boundary_states:,} at the bound, "
          f"depth {result.max_depth}, {result.seconds:.2f} s ({summary['states_per_second'] or 0:,} states/s)"
          + ("" if result.complete else f"  [INCOMPLETE: {INCOMPLETE.get(result.stopped, 'depth or state bound hit')}]"))
    for name, trace in result.witnesses.items():
        print(f"witness {name}: " + ("none within the bounds" if trace is None else f"found in {len(trace)} steps"))
    for kind, count in result.pruned.items():
        what = ("successors replaced by their twin-swapped representative" if kind == "symmetric"
                else "events deferred behind a dead delivery (partial-order reduction)")
        print(f"{kind} reduction: {count:,} {what}")
    status = EXIT_OK
    if report.violation is None:
        if not result.complete:
            print("no violation in the states explored; the search is INCOMPLETE, so this is not a verdict on the bounds")
            status = EXIT_NO_VERDICT
        elif report.inconclusive is not None:
            print("safety holds; liveness inconclusive: " + report.inconclusive)
            status = EXIT_NO_VERDICT
        else:
            print("all checked properties hold" + (" (safety and liveness)" if liveness else ""))
    else:
        violation = report.violation
        out = Path(args.out or f"counterexample-{scenario.rules}.json")
        with input_errors_as_usage():  # an --out that cannot be written
            report.schedule.save(out)
        lasso = violation.trace.lasso_start
        shape = f"lasso: stem {lasso}, cycle {len(violation.trace) - lasso}" if lasso is not None else f"{len(violation.trace)} steps"
        print(f"VIOLATED {violation.property.name}: {violation.reason}")
        print(f"counterexample ({shape}) written to {out}; re-run it with `hotswarm replay {out}`")
        print(sequence_chart(report.scenario.model(), violation.trace))
        if args.svg:
            write_svg(report.scenario.model(), violation.trace, args.svg, title=f"{scenario.rules}: {violation.property.name}")
        status = EXIT_VIOLATION
    if args.json:
        write_json(args.json, summary)
    sys.stdout.flush()
    return status
