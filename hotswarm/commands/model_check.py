"""`hotswarm model-check package.module:ATTR`: the generic engine on any model, with TLC-style progress and a readable trace."""

from __future__ import annotations

import argparse
import sys

from infrastructure.stopping import Stopped, on_stop

from ..exits import EXIT_NO_VERDICT, EXIT_OK, EXIT_VIOLATION, UsageError
from .check import add_spill_arguments, collision_line, memory_limit, spill_threshold
from .common import input_errors_as_usage, positive, write_json

STOPPED = {"max_states": "the --max-states bound was hit", "max_depth": "states at the --max-depth bound were not expanded",
           "memory": "the --max-memory limit was reached; raise it, tighten the bounds or try --fingerprint 64",
           "violation": "the search stopped at its first violation"}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "model-check", help="model-check any model: package.module:ATTR (a Model, or a zero-argument callable returning one)",
        description="Explore every reachable state of a model (initial_states(), actions(state), next_state(state, action), "
                    "properties(); optional within_bounds, is_terminal, canonical, decode, decode_action), checking its "
                    "always properties and deadlocks, as TLC does for a TLA+ spec.")
    parser.add_argument("model", metavar="REF", help="package.module:ATTR or path/to/file.py:ATTR (modules beside you import)")
    parser.add_argument("--strategy", choices=("bfs", "dfs"), default="bfs", help="search order (bfs, the default, gives shortest counterexamples)")
    parser.add_argument("--fingerprint", choices=("exact", "64"), default="exact",
                        help="exact (default): the visited set keeps states; 64: 64-bit fingerprints, about 15 bytes per "
                             "state, with TLC's collision probability estimate printed")
    parser.add_argument("--max-states", type=int, default=None, metavar="N", help="state bound (the result is then incomplete)")
    parser.add_argument("--max-depth", type=int, default=None, metavar="N", help="depth bound (the result is then incomplete)")
    parser.add_argument("--max-memory", type=float, default=None, metavar="MB",
                        help="stop, incomplete, when the checker's memory passes MB (default: 80%% of physical memory)")
    add_spill_arguments(parser)
    parser.add_argument("--no-deadlock", action="store_true",
                        help="do not report states without successors (a model's is_terminal(state) marks the legitimate ones)")
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON (the keys of `hotswarm check --json`, and more)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="BFS in N worker processes, states partitioned by fingerprint, with the result of one process "
                             "(default: all cores; 1: this process alone; DFS runs in one process)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument("--progress-every", type=float, default=3.0, metavar="SECONDS", help="seconds between progress lines (default 3)")
    parser.set_defaults(handler=handle)


def result_json(reference: str, args: argparse.Namespace, result, checked_canonical: int | None) -> dict:
    violation = result.violations[0] if result.violations else None
    verdict = "violation" if violation is not None else "ok" if result.complete else "inconclusive"
    return {
        "result": verdict,
        "property": None if violation is None else violation.property.name,
        "reason": None if violation is None else violation.reason,
        "distinct_states": result.distinct_states,
        "transitions": result.transitions,
        "boundary_states": result.boundary_states,
        "max_depth": result.max_depth,
        "complete": result.complete,
        "stopped": result.stopped,
        "seconds": round(result.seconds, 3),
        "states_per_second": round(result.states_per_second) if result.seconds > 0 else None,
        "trace_length": None if violation is None else len(violation.trace),
        "lasso_start": None if violation is None else violation.trace.lasso_start,
        "witnesses": {name: (None if trace is None else len(trace)) for name, trace in result.witnesses.items()},
        "pruned": dict(result.pruned),
        "bounds": {"max_states": args.max_states, "max_depth": args.max_depth, "max_memory_mb": args.max_memory},
        "liveness": False,
        "scenario": {"model": reference},
        "generated": result.generated,
        "left_on_queue": result.queue,
        "strategy": args.strategy,
        "deadlock_check": not args.no_deadlock,
        "fingerprint": result.fingerprint,
        "collision_probability": result.collision_probability,
        "canonical_checked_on": checked_canonical,
        "spilled_states": result.spilled_states,
    }


def workers_for(args: argparse.Namespace, model) -> tuple[int, str | None]:
    """How many worker processes, and why one when more were the default (None: as asked).
    --workers N asks for N (a model that cannot run in parallel is then an error); without it,
    BFS uses every core when the model can run in parallel, else this process."""
    from model_check.parallel import check_parallel_ready, default_workers

    spilling = args.spill_at is not None or args.spill_dir is not None
    if args.workers is not None:
        positive("--workers", args.workers)
        if args.workers > 1 and args.strategy != "bfs":
            raise UsageError("--workers runs the BFS: drop --strategy dfs or use --workers 1")
        if args.workers > 1 and spilling:
            raise UsageError("--spill-at and --spill-dir are the one-process search's: drop them or use --workers 1")
        if args.workers > 1:
            with input_errors_as_usage():
                check_parallel_ready(model, args.model)
        return args.workers, None
    workers = default_workers() if args.strategy == "bfs" else 1
    if workers > 1 and spilling:  # asked for the disk-backed queue, which only the one-process search has
        return 1, "--spill-at and --spill-dir are the one-process search's"
    if workers > 1:
        try:
            check_parallel_ready(model, args.model)
        except ValueError as error:  # ModelError: say why, and search in this process
            return 1, str(error)
    return workers, None


def print_stopped(stop: Stopped) -> None:
    """The partial summary of a search stopped by a signal."""
    from model_check.engine import CheckResult, progress_line

    result = stop.partial
    if not isinstance(result, CheckResult):
        print(f"STOPPED by {stop.name} before a count of the states explored was made; no verdict", flush=True)
        return
    print(f"STOPPED by {stop.name}; no violation in the states explored, and no verdict")
    print(progress_line(result.generated, result.distinct_states, result.queue, result.max_depth, result.states_per_second,
                        lead=f"stopped after {result.seconds:.2f} s: {result.transitions:,} transitions, ") + "  [INCOMPLETE]",
          flush=True)


def handle(args: argparse.Namespace) -> int:
    from model_check.engine import ProgressLines, check, progress_line
    from model_check.fingerprints import seed_dependent
    from model_check.parallel import parallel_check
    from model_check.trace_view import concrete_trace, render_trace
    from model_check.user_models import check_canonical, load_model

    for name in ("max_states", "max_depth"):
        if getattr(args, name) is not None:
            positive("--" + name.replace("_", "-"), getattr(args, name))
    if args.workers is not None:
        positive("--workers", args.workers)
    if args.progress_every < 0:
        raise UsageError(f"--progress-every must not be negative, got {args.progress_every:g}")
    max_memory = memory_limit(args.max_memory)
    spill_mb = spill_threshold(args, max_memory)
    with input_errors_as_usage():
        model = load_model(args.model)
        canonical = getattr(model, "canonical", None)
        checked = check_canonical(model, canonical) if canonical is not None else None
    workers, serial_because = workers_for(args, model)
    eventual = [p.name for p in model.properties() if p.expectation == "eventually"]
    print(f"model {args.model}: {_short(model)}")
    print(f"strategy {args.strategy}, fingerprints {args.fingerprint}, deadlock check {'off' if args.no_deadlock else 'on'}"
          + ("" if checked is None else f", canonical checked on {checked} states")
          + f", {workers} worker{'s' if workers > 1 else ''}"
          # the disk-backed queue is the one-process search's (model_check/frontier.py); workers keep theirs in memory
          + ("" if spill_mb is None or workers > 1 else f", the queue spills to disk past {spill_mb:,.0f} MB"))
    if serial_because:
        print(f"note: one process: {serial_because}")
    if eventual:
        print(f"not checked here (eventually properties need the liveness pass): {', '.join(eventual)}")
    sys.stdout.flush()
    progress = ProgressLines(args.quiet, interval=args.progress_every)
    with on_stop(print_stopped), input_errors_as_usage():
        if workers > 1:
            result = parallel_check(args.model, workers, model=model, max_depth=args.max_depth, max_states=args.max_states,
                                    max_memory_mb=max_memory, deadlock=not args.no_deadlock, fingerprint=args.fingerprint,
                                    canonical=canonical is not None, progress=progress)
        else:
            result = check(model, strategy=args.strategy, max_depth=args.max_depth, max_states=args.max_states,
                           quiet=args.quiet, canonical=canonical, max_memory_mb=max_memory, deadlock=not args.no_deadlock,
                           fingerprint=args.fingerprint, progress=progress, spill_mb=spill_mb, spill_dir=args.spill_dir)
    decode, decode_action = getattr(model, "decode", None), getattr(model, "decode_action", None)
    status = EXIT_OK
    if result.violations:
        violation = result.violations[0]
        trace = violation.trace if canonical is None else concrete_trace(model, violation.trace, canonical)
        print(f"VIOLATED {violation.property.name}: {violation.reason}")
        print(f"counterexample, {len(trace)} steps:")
        print(render_trace(trace, decode, decode_action))
        status = EXIT_VIOLATION
    elif not result.complete:
        print(f"no violation in the states explored; the search is INCOMPLETE ({STOPPED.get(result.stopped, 'a bound was hit')}), "
              "so this is not a verdict")
        status = EXIT_NO_VERDICT
    else:
        print("all checked properties hold" + ("" if args.no_deadlock else ", and no deadlock"))
    for name, trace in result.witnesses.items():
        print(f"witness {name}: " + ("none found" if trace is None else f"found in {len(trace)} steps"))
    if result.pruned.get("symmetric"):
        print(f"symmetry: {result.pruned['symmetric']:,} successors replaced by their canonical representative")
    print(progress_line(result.generated, result.distinct_states, result.queue, result.max_depth, result.states_per_second,
                        lead=f"finished in {result.seconds:.2f} s: {result.transitions:,} transitions, ")
          + ("" if result.complete else "  [INCOMPLETE]"))
    print(collision_line(result))
    if result.spilled_states:
        print(f"queue on disk: {result.spilled_states:,} states went to disk and were read back in order (--spill-at)")
    if result.fingerprint == "64" and seed_dependent(model):
        print("note: these states hold strings, whose hash varies with PYTHONHASHSEED: the estimate (and, only through a "
              "collision, the counts) can differ between runs; set PYTHONHASHSEED=0 for identical output")
    if args.json:
        write_json(args.json, result_json(args.model, args, result, checked))
    sys.stdout.flush()
    return status


def _short(model) -> str:
    text = repr(model)
    return text if len(text) <= 120 else text[:117] + "..."
