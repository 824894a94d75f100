"""`hotswarm check`: exhaustive bounded model checking of the spec (or a mutant) within bounds."""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
from pathlib import Path

from infrastructure.executors import add_executor_arguments
from infrastructure.figures import figure_path
from infrastructure.stopping import Stopped, on_stop

from ..exits import EXIT_NO_VERDICT, EXIT_OK, EXIT_VIOLATION, UsageError
from ..outputs import OUTPUT_ROOT, add_force_argument, publish, varied
from ..progress import add_progress_arguments, progress_wanted
from ._figures import add_figure_arguments
from .common import executor_of, input_errors_as_usage, integers, write_json
from .render import chart_legend

NETWORKS = ("reliable", "lossy", "duplicating", "reordering", "fifo")


def register(subparsers) -> None:
    parser = subparsers.add_parser("check", help="model-check safety (and liveness) of the spec or a mutant within bounds")
    parser.add_argument("--n", type=int, default=None, help="replicas (default 4, or the mutant's corpus scenario)")
    parser.add_argument("--f", type=int, default=None, help="Byzantine replicas tolerated (default (n-1)//3)")
    parser.add_argument("--views", type=int, default=None,
                        help=f"view bound: states past it are not expanded (default 2; a first commit needs {FIRST_COMMIT_VIEWS})")
    parser.add_argument("--byzantine", metavar="STRATEGY", help="behaviour of one faulty replica (see the adversaries registry)")
    parser.add_argument("--byzantine-replica", type=int, default=None, metavar="R", help="which replica is Byzantine (default n-1)")
    parser.add_argument("--twins", type=int, action="append", default=None, metavar="R", help="add a twin node for replica R (repeatable)")
    parser.add_argument("--leaders", metavar="L,L,...", help="explicit leaders of views 1.., then round-robin")
    parser.add_argument("--rules", "--mutant", dest="rules", metavar="REF",
                        help="rules to check: hotstuff (default), two-chain, reputation, two-chain-reputation, a mutant (alone: its corpus scenario; `hotswarm mutants` "
                             "lists them) or package.module:ATTRIBUTE; --mutant is an alias")
    parser.add_argument("--network", metavar="KIND[,KIND]", help=f"network semantics, any of {', '.join(NETWORKS)} (default reliable,reordering)")
    parser.add_argument("--timeouts", choices=("always", "when_idle", "never"), help="when timers may fire (default when_idle)")
    parser.add_argument("--max-in-flight", type=int, default=None, help="do not expand states with more messages in flight")
    parser.add_argument("--depth", type=int, default=None, help="depth bound (the result is then incomplete)")
    parser.add_argument("--max-states", type=int, default=None, help="state bound (the result is then incomplete)")
    parser.add_argument("--max-memory", type=float, default=None, metavar="MB",
                        help="stop, incomplete, when the checker's memory passes MB (default: 80%% of physical memory)")
    parser.add_argument("--fingerprint", choices=("exact", "64"), default="exact",
                        help="exact (default): the visited set keeps states; 64: 64-bit fingerprints of the states, "
                             "about 14 bytes per state plus the queue, with TLC's collision probability estimate "
                             "printed (BFS safety checks)")
    add_spill_arguments(parser)
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="processes for the BFS safety check, states partitioned by fingerprint, the same result as one "
                             "(bfs, safety; not with --reduce symmetry, --dask, --spill-at/--spill-dir or a fifo network). "
                             "Default 1, this process; on idle cores 2 workers are faster (relab #249: 2:25 against 3:05) but "
                             "take over twice the memory (docs/model-check.md)")
    parser.add_argument("--liveness", action="store_true", help="also check CommitsInWindow (every honest replica commits within the premise window after GST) on fair lassos")
    parser.add_argument("--gst", type=int, default=None, help="with --liveness: the step from which the network is timely (default 0); --views then counts views from the view at GST")
    parser.add_argument("--reduce", choices=("none", "symmetry", "por", "all"), default="none",
                        help="state-space reduction: symmetry (twin pairs), por (dead deliveries first; safety only), "
                             "all (both); default none")
    parser.add_argument("--strategy", choices=("bfs", "dfs"), default="bfs", help="search order (bfs gives shortest counterexamples)")
    parser.add_argument("--out", metavar="FILE",
                        help=f"where to write the counterexample schedule (default {OUTPUT_ROOT}/check/counterexample-RULES.json, "
                             "plus every scenario flag given, e.g. counterexample-hotstuff-views3-byzantinesilent.json)")
    add_force_argument(parser, published=True)
    parser.add_argument("--figure", metavar="FILE",
                        help="also draw the counterexample's message-sequence chart into FILE (format: --format, else FILE's suffix)")
    parser.add_argument("--svg", metavar="FILE", help="the same as --figure FILE --format svg")
    add_figure_arguments(parser)
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON")
    add_progress_arguments(parser)
    add_executor_arguments(parser)  # --dask: partition the BFS across a Dask cluster's workers
    parser.set_defaults(handler=handle)


SPILL_SHARE = 0.75  # of --max-memory: past it the queue goes to disk, leaving room for the visited set to grow


def spill_threshold(args: argparse.Namespace, max_memory: float | None) -> float | None:
    """The memory (MB) past which the BFS queue spills to disk; None where it never does (exact
    mode or DFS: there the queue holds what the visited set or the stack keeps anyway)."""
    if args.spill_at is not None and args.spill_at < 0:
        raise UsageError(f"--spill-at must not be negative, got {args.spill_at:g}")
    if args.spill_dir is not None and not Path(args.spill_dir).is_dir():
        raise UsageError(f"--spill-dir: {args.spill_dir} is not a folder")
    if args.fingerprint != "64" or args.strategy != "bfs":
        return None
    if args.spill_at is not None:
        return args.spill_at
    return None if max_memory is None else SPILL_SHARE * max_memory


def collision_line(result) -> str:
    if result.collision_probability is None:
        return "fingerprints: exact (states are compared, so no two distinct states are merged)"
    estimates = result.collision_probability
    actual = estimates["actual_fingerprints"]
    return ("fingerprint collision probability: calculated (optimistic) {:.2g}, based on the actual fingerprints {}".format(
        estimates["optimistic"], "n/a" if actual is None else f"{actual:.2g}"))


def add_spill_arguments(parser) -> None:
    """--spill-at and --spill-dir, the disk-backed queue of fingerprint mode (here and in `hotswarm model-check`)."""
    parser.add_argument("--spill-at", type=float, default=None, metavar="MB",
                        help="fingerprint mode, bfs: once the checker's memory passes MB, the queue of states still to "
                             "expand goes to disk in chunks and is read back in order (default: 75%% of --max-memory; "
                             "0: from the start)")
    parser.add_argument("--spill-dir", default=None, metavar="DIR",
                        help="where the spilled queue goes: a temporary folder inside DIR, removed when the search ends "
                             "(default: the system's temporary folder, $TMPDIR)")


FIRST_COMMIT_VIEWS = 3  # the smallest --views at which `hotswarm check` finds a commit (a three-chain)
# The scenario flags, by dest, and their labels in the default counterexample name.
SCENARIO_NAME_LABELS = {"n": "n", "f": "f", "views": "views", "byzantine": "byzantine", "byzantine_replica": "replica",
                        "twins": "twins", "leaders": "leaders", "network": "", "timeouts": "timeouts", "max_in_flight": "inflight",
                        "liveness": "liveness", "gst": "gst"}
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


def print_stopped_search(stop: Stopped, scenario) -> None:
    """The partial summary of a search stopped by a signal: what it had explored and found."""
    from model_check.engine import CheckResult

    result = stop.partial
    if not isinstance(result, CheckResult):  # stopped before the search began, or in a Dask search
        print(f"STOPPED by {stop.name} before a count of the states explored was made; no verdict")
        return
    print(f"STOPPED by {stop.name} after {result.distinct_states:,} distinct states, {result.transitions:,} transitions, "
          f"{result.boundary_states:,} at the bound, depth {result.max_depth}, {result.seconds:.2f} s")
    for name, trace in result.witnesses.items():
        print(f"witness {name}: " + ("none so far" if trace is None else f"found in {len(trace)} steps"))
    print("no violation in the states explored before the stop; no verdict, and nothing written", flush=True)


def bounds_in_words(bounds) -> str:
    """'views up to 2, any number of messages in flight', plus the depth, state and Byzantine limits when set."""
    parts = [f"views up to {bounds.max_view}",
             "any number of messages in flight" if bounds.max_in_flight is None else f"at most {bounds.max_in_flight} messages in flight"]
    if bounds.max_depth is not None:
        parts.append(f"depth up to {bounds.max_depth}")
    if bounds.max_states is not None:
        parts.append(f"at most {bounds.max_states:,} states")
    if bounds.byzantine_budget is not None:
        parts.append(f"at most {bounds.byzantine_budget} faulty identities")
    return ", ".join(parts)


def scenario_in_words(scenario) -> str:
    """'n=4, f=1, 5 nodes (replicas 0..3 and twin 3'), Byzantine: 2 (silent), network reliable, reordering,
    timers fire when nothing is deliverable', and leaders or a network adversary when the scenario has them."""
    from hotstuff_spec.system import NetworkSemantics

    nodes = scenario.nodes
    identities = [node.identity for node in nodes] if nodes else list(range(scenario.n))
    twins = [f"{identity}'" for index, identity in enumerate(identities) if identity in identities[:index]]
    parts = [f"n={scenario.n}", f"f={scenario.f}",
             f"{len(identities)} nodes (replicas 0..{scenario.n - 1}" + (f" and twin{'s' if len(twins) > 1 else ''} {', '.join(twins)}" if twins else "") + ")"]
    faulty = [f"{node.identity} ({node.strategy})" for node in nodes if node.strategy != "honest"]
    if faulty:
        parts.append("Byzantine: " + ", ".join(faulty))
    if scenario.leaders:
        parts.append("leaders of views 1.. " + ",".join(map(str, scenario.leaders)) + " then round-robin")
    network = NetworkSemantics(**{k: v for k, v in scenario.network.items() if k in NetworkSemantics.__dataclass_fields__})
    kinds = ["lossy" if network.lossy else "reliable", "fifo" if network.ordered else "reordering"]
    if network.duplicating:
        kinds.append("duplicating")
    timers = {"when_idle": "timers fire when nothing is deliverable", "always": "timers may fire at any step",
              "never": "timers never fire"}.get(network.timeouts, f"timeouts {network.timeouts}")
    parts.append(f"network {', '.join(kinds)}, {timers}")
    adversary = scenario.adversary or {}
    if adversary.get("name") == "gst":
        parts.append(f"liveness after GST at step {adversary.get('params', {}).get('gst', 0)}")
    elif adversary:
        parts.append(f"network adversary {adversary['name']}")
    return ", ".join(parts)


def counterexample_path(args: argparse.Namespace, rules: str) -> Path:
    """--out, or hotswarm-out/check/counterexample-RULES[-FLAGS].json naming every scenario flag given."""
    if args.out:
        return Path(args.out)
    parts = [f"counterexample-{rules}".replace(":", "_"), *varied(args, {}, SCENARIO_NAME_LABELS)]
    return OUTPUT_ROOT / "check" / ("-".join(parts) + ".json")


def no_witness_reason(result, bounds, scenario) -> str:
    """Why a witness was not found: which bound stopped the runs before it, and what to raise."""
    if not result.complete:
        return f"the search stopped early ({INCOMPLETE.get(result.stopped, 'a bound was hit')})"
    if result.boundary_states:
        which = f"--views {bounds.max_view}" + ("" if bounds.max_in_flight is None else f" or --max-in-flight {bounds.max_in_flight}")
        # Chained HotStuff commits a block once three consecutive views certify it: --views 3 at least.
        hint = f"raise --views to {max(bounds.max_view + 1, FIRST_COMMIT_VIEWS)}"
        if scenario.network.get("timeouts", "when_idle") != "never":  # timer interleavings dominate the larger space
            hint += " (with --timeouts never as well, that search stays small)"
        return f"{result.boundary_states:,} states reached the bound ({which}) and were not expanded; {hint}"
    return "no run within the bounds reaches one"


def workers_for(args: argparse.Namespace, scenario, liveness: bool) -> int:
    """How many processes search: --workers N where the partitioned search applies (else a usage
    error naming what is in the way); 1 by default (two workers spend 1.7 times one's CPU and 3.5
    times its memory on #249: docs/model-check.md)."""
    from model_check.packed import packable

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    obstacles = [flag for flag, present in (("--liveness", liveness), ("--strategy dfs", args.strategy != "bfs"),
                                             (f"--reduce {args.reduce}", args.reduce in ("symmetry", "all")),
                                             ("--dask", bool(args.dask)),
                                             ("--spill-at/--spill-dir", args.spill_at is not None or args.spill_dir is not None),
                                             ("the fifo network", not packable(scenario))) if present]
    if args.workers is not None:
        if args.workers > 1 and obstacles:
            raise UsageError(f"--workers {args.workers} runs the BFS safety check on packed states: drop {', '.join(obstacles)} "
                             "or use --workers 1")
        return args.workers
    return 1


def handle(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from model_check.checking import check_hotstuff
    from model_check.hotstuff import liveness_scenario
    from model_check.render import chart_figure, sequence_chart

    with input_errors_as_usage():  # a figure name that contradicts --format fails before the search
        figures = [figure_path(args.figure, args.format)] if args.figure else []
        figures += [figure_path(args.svg, "svg")] if args.svg else []
    scenario, bounds, liveness, note = scenario_and_bounds(args)
    bounds = replace(bounds, max_depth=args.depth if args.depth is not None else bounds.max_depth,
                     max_states=args.max_states if args.max_states is not None else bounds.max_states)
    if liveness and (scenario.adversary is None or scenario.adversary.get("name") != "gst"):
        gst = args.gst or 0
        scenario = liveness_scenario(scenario, horizon=bounds.max_view, gst=gst)
        # the horizon counts --views from the view at GST, which the gst steps before it can raise by gst
        bounds = replace(bounds, max_view=bounds.max_view + gst + 1)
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
    if args.fingerprint == "64" and (liveness or args.dask or args.strategy != "bfs"):
        raise UsageError("--fingerprint 64 runs the BFS safety check in this process: drop --liveness, --dask and --strategy dfs")
    if args.fingerprint == "exact" and (args.spill_at is not None or args.spill_dir is not None):
        raise UsageError("--spill-at and --spill-dir spill the queue of --fingerprint 64; add it")
    max_memory = memory_limit(args.max_memory)
    workers = workers_for(args, scenario, liveness)
    # the same disk-backed queue as `hotswarm model-check`, the one-process search's (workers keep theirs in memory)
    spill_mb = spill_threshold(args, max_memory) if workers == 1 else None
    cluster = executor_of(args) if args.dask else None
    # what is checked, first: the search may run long, and a stop prints its partial summary under these lines
    print(f"rules {scenario.rules}: {scenario_in_words(scenario)}")
    print(f"bounds: {bounds_in_words(bounds)}", flush=True)
    if workers > 1:
        print(f"search: {workers} worker processes, the states partitioned by fingerprint", flush=True)
    with on_stop(lambda stop: print_stopped_search(stop, scenario)), input_errors_as_usage(), cluster or contextlib.nullcontext():
        report = check_hotstuff(scenario, bounds, liveness=liveness, strategy=args.strategy, quiet=not progress_wanted(args),
                                symmetry=args.reduce in ("symmetry", "all"), por=por,
                                cluster=cluster, max_memory_mb=max_memory, fingerprint=args.fingerprint,
                                spill_mb=spill_mb, spill_dir=args.spill_dir, workers=workers, **extra)
    summary = report.to_json()
    result = report.result
    print(f"{result.distinct_states:,} distinct states, {result.transitions:,} transitions, {result.boundary_states:,} at the bound, "
          f"depth {result.max_depth}, {result.seconds:.2f} s ({summary['states_per_second'] or 0:,} states/s)"
          + ("" if result.complete else f"  [INCOMPLETE: {INCOMPLETE.get(result.stopped, 'depth or state bound hit')}]"))
    for name, trace in result.witnesses.items():
        print(f"witness {name}: " + (f"none within the bounds: {no_witness_reason(result, bounds, scenario)}" if trace is None
                                     else f"found in {len(trace)} steps"))
    if result.fingerprint == "64":
        print(collision_line(result) + (f"; {result.spilled_states:,} queued states went to disk" if result.spilled_states else ""))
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
        with input_errors_as_usage(), tempfile.TemporaryDirectory(prefix=".hotswarm-check-") as scratch:
            saved = report.schedule.save(Path(scratch) / "counterexample.json")  # ScenarioError: an --out that cannot be written
            out, note = publish(saved, counterexample_path(args, scenario.rules), args.force)
        lasso = violation.trace.lasso_start
        shape = f"lasso: stem {lasso}, cycle {len(violation.trace) - lasso}" if lasso is not None else f"{len(violation.trace)} steps"
        print(f"VIOLATED {violation.property.name}: {violation.reason}")
        print(f"counterexample ({shape}) written to {out}{note}; re-run it with `hotswarm replay {out}`")
        step = len(violation.trace) if lasso is None else None  # a safety counterexample ends at the violating state
        print(sequence_chart(report.scenario.model(), violation.trace, violated=violation.property.name, step=step))
        print(chart_legend(report.scenario.model()))
        for figure in figures:
            chart_figure(report.scenario.model(), violation.trace, figure, title=f"{scenario.rules}: {violation.property.name}",
                         violated=violation.property.name, step=step, dpi=args.dpi)
            print(f"chart: {figure}")
        status = EXIT_VIOLATION
    if args.json:
        write_json(args.json, summary)
    sys.stdout.flush()
    return status
