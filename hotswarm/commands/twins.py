"""`hotswarm twins`: count, enumerate (one scenario per equivalence class), shard or sample the Twins
scenario space of docs/twins.md, and run each scenario on the spec for safety and liveness."""

from __future__ import annotations

import argparse
import contextlib
import itertools
import tempfile
import time
from pathlib import Path

from infrastructure.executors import add_executor_arguments
from infrastructure.stopping import Stopped, on_stop

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from ..outputs import add_corpus_arguments, add_force_argument, output_folder, publish
from ..progress import Meter, add_progress_arguments, progress_wanted
from .common import executor_of, input_errors_as_usage, integers, write_json


def register(subparsers) -> None:
    parser = subparsers.add_parser("twins", help="Twins scenarios: count, enumerate by class, shard, sample, run")
    parser.add_argument("--n", type=int, default=4, help="replicas (default 4)")
    parser.add_argument("--twins", type=int, default=1, help="twinned replicas (default 1)")
    parser.add_argument("--partitions", type=int, default=2, help="at most this many blocks per view's partition (default 2)")
    parser.add_argument("--views", type=int, default=4, help="views per scenario (default 4)")
    parser.add_argument("--count", action="store_true", help="print the number of scenarios (classes, or raw with --no-symmetry) and exit")
    parser.add_argument("--no-symmetry", action="store_true", help="all raw scenarios instead of one per equivalence class")
    parser.add_argument("--restrict", choices=("all", "twin-leads", "forks"), default="all",
                        help="only views led by a twinned replica (twin-leads), or those whose partition also splits "
                             "its two nodes (forks), in every position: a pruned space, as the Twins paper prunes "
                             "(default all)")
    parser.add_argument("--shard", default="0/1", metavar="I/K", help="run only shard I of K (0 <= I < K; disjoint, together complete)")
    parser.add_argument("--sample", type=int, default=None, metavar="N", help="run N scenarios sampled with --seed instead of enumerating")
    parser.add_argument("--seed", type=int, default=0, help="seed for --sample (default 0)")
    parser.add_argument("--sampler", choices=("uniform", "forks"), default="uniform",
                        help="--sample draws: uniform over raw scenarios (default), or biased toward forking twins "
                             "(a twinned leader whose two nodes are split, in a fraction --fork-rate of views); "
                             "the space is the same")
    parser.add_argument("--fork-rate", type=float, default=0.7, metavar="P",
                        help="with --sampler forks: probability that a view is a fork view (default 0.7)")
    parser.add_argument("--limit", type=int, default=None, metavar="N", help="run at most N scenarios")
    parser.add_argument("--budget", type=float, default=None, metavar="SECONDS", help="stop after this long")
    parser.add_argument("--rules", "--mutant", dest="rules", default="hotstuff", metavar="REF",
                        help="rules: hotstuff (default), two-chain, reputation, two-chain-reputation, a mutant name or package.module:ATTRIBUTE; --mutant is an alias")
    parser.add_argument("--sync-views", type=int, default=10, help="synchronous views after the scenario for liveness (default 10)")
    parser.add_argument("--all", action="store_true", help="keep going after the first safety violation")
    parser.add_argument("--stepping", choices=STEPPINGS, default="auto",
                        help="how scenarios run: kernel (adversaries.twins_kernel: the hotstuff handlers on "
                             "numbers, each scenario from scratch), packed (model_check.twins_packed: node steps "
                             "remembered across scenarios, shared prefixes resumed), trie (adversaries.twins_shared's "
                             "question trie), or auto: the kernel when it covers the rules, else packed for "
                             "enumeration when it covers them, else the trie (default auto); the results are the same")
    add_corpus_arguments(parser, "twins")
    add_force_argument(parser, published=True)
    parser.add_argument("--json", metavar="FILE", help="also write the summary as JSON")
    add_progress_arguments(parser)
    add_executor_arguments(parser)
    parser.set_defaults(handler=handle)


STEPPINGS = ("auto", "kernel", "packed", "trie")


def _shard(text: str) -> tuple[int, int]:
    i, k = integers(text, "/", f"--shard must be I/K, got {text!r}", count=2)
    if k < 1 or not 0 <= i < k:
        raise UsageError(f"--shard I/K needs 0 <= I < K, got {text!r}")
    return i, k


def scenario_in_words(space, scenario: tuple[int, ...]) -> str:
    """'view 1: leader 0, partition {0 1 2} {3 0'}; view 2: ...', a twin named by its replica and a prime."""
    def name(node: int) -> str:
        return str(node) if node < space.n else f"{node - space.n}'"

    views = []
    for number, view in enumerate(space.describe(scenario), 1):
        blocks = " ".join("{" + " ".join(map(name, block)) + "}" for block in view["partition"])
        views.append(f"view {number}: leader {view['leader']}, partition {blocks}")
    return "; ".join(views)


def handle(args: argparse.Namespace) -> int:
    from adversaries.mutants import resolve_rules
    from adversaries.twins import TwinsSpace

    if args.views < 1:
        raise UsageError(f"--views must be at least 1, got {args.views}")
    with input_errors_as_usage():
        space = TwinsSpace(args.n, args.twins, args.partitions, args.restrict)
    shard = _shard(args.shard)
    if args.count:
        print(space.shard_size(args.views, shard, not args.no_symmetry))
        return EXIT_OK
    with input_errors_as_usage():
        resolve_rules(args.rules)
    if args.sample is not None and args.sample < 1:
        raise UsageError(f"--sample must be at least 1, got {args.sample}")
    if args.sampler != "uniform" and args.sample is None:
        raise UsageError("--sampler needs --sample N")
    if args.sampler == "forks" and (not 0.0 <= args.fork_rate <= 1.0 or not space.fork_elements):
        raise UsageError(f"--sampler forks needs twins and --fork-rate in [0, 1], got twins={space.twins}, "
                         f"--fork-rate {args.fork_rate}")
    return _run(args, space, shard)


def _stepping(args, space) -> tuple:
    """(batch function, batch size, name, why). The kernel when asked for or (auto) when it covers
    the rules: it is the fastest on samples and on enumeration (benchmarks/twins_packed.py); else
    packed stepping when asked for or (auto) for enumeration when it covers the rules and
    scenarios; the question trie otherwise. Uniform and fork samples share few node steps, and
    there the trie is faster than packed stepping."""
    from adversaries.twins import run_batch
    from adversaries.twins_kernel import run_kernel_batch
    from adversaries.twins_kernel import unsupported as kernel_unsupported
    from model_check.twins_packed import run_packed_batch, unsupported

    if args.stepping == "trie":
        return run_batch, 64, "trie", "as asked"
    kernel_reason = None
    if args.stepping in ("auto", "kernel"):
        kernel_reason = kernel_unsupported(space, args.rules, args.sync_views)
        if kernel_reason is None:
            return run_kernel_batch, 256, "kernel", "as asked" if args.stepping == "kernel" else \
                "the hotstuff handlers on numbers"
        if args.stepping == "kernel":
            raise UsageError(f"--stepping kernel does not cover this: {kernel_reason}")
    if args.stepping == "auto" and args.sample is not None:
        return run_batch, 64, "trie", f"the kernel does not cover this: {kernel_reason}; samples share few steps"
    reason = unsupported(space, args.rules, args.sync_views)
    if reason is not None:
        if args.stepping == "packed":
            raise UsageError(f"--stepping packed does not cover this: {reason}")
        return run_batch, 64, "trie", f"packed stepping does not cover this: {reason}"
    # Larger batches of samples: sorted together, more of them share their first views.
    return run_packed_batch, 64 if args.sample is None else 512, "packed", "node steps remembered across scenarios"


def _run(args, space, shard) -> int:
    from adversaries.fuzz import save_counterexample
    from adversaries.twins import batches

    executor = executor_of(args)
    run, batch_size, stepping, why = _stepping(args, space)

    symmetry = not args.no_symmetry
    if args.sample is not None and args.sampler == "forks":
        source = space.sample_forks(args.views, args.sample, args.seed, args.fork_rate, symmetry)
        what = f"{args.sample} scenarios sampled toward forking twins (fork rate {args.fork_rate}, seed {args.seed})"
    elif args.sample is not None:
        source = space.sample(args.views, args.sample, args.seed, symmetry)
        what = f"{args.sample} sampled scenarios (seed {args.seed})"
    else:
        source = space.scenarios(args.views, symmetry, shard)
        total = space.count_classes(args.views) if symmetry else space.count_raw(args.views)
        what = f"{'classes' if symmetry else 'raw scenarios'} of {total}, shard {shard[0]}/{shard[1]}"
    planned = args.sample if args.sample is not None else space.shard_size(args.views, shard, symmetry)
    if args.limit is not None:
        planned = min(planned, args.limit)
    restricted = "" if space.restrict == "all" else f" ({space.restrict} views only)"
    print(f"hotswarm twins: n={space.n}, twins={space.twins}, partitions<={space.partitions}, views={args.views}{restricted}, "
          f"rules {args.rules}: {what}")
    print(f"stepping: {stepping} ({why})")
    meter = Meter(progress_wanted(args), "scenarios", total=planned)
    start = meter.start
    runs = steps = unsafe = not_live = 0
    first = None
    first_live = None
    if args.limit is not None:
        source = itertools.islice(source, args.limit)
    # Batches come back in scenario order, so the first unsafe scenario and every count are the
    # same whatever the executor; leaving the loop early cancels what is still queued.
    def print_stopped(stop: Stopped) -> None:  # the partial summary, from the counters so far
        seconds = time.monotonic() - start
        print(f"STOPPED by {stop.name} after {runs} scenarios ({what}) in {seconds:.2f} s: "
              f"{runs / seconds if seconds > 0 else 0.0:.0f} scenarios/s; unsafe {unsafe}, not live {not_live}")
        if shown := first or first_live:
            print(f"first violation: {shown.safety or 'EveryHonestCommits'} in scenario "
                  f"{scenario_in_words(space, shown.scenario)}, not shrunk or saved")
        print("nothing written", flush=True)

    work = batches(space, source, args.rules, args.sync_views, batch_size, remember_steps=args.sample is None)
    # the map is closed by the with on a break, not later by the collector, where a stop landing
    # in its pool's shutdown would be ignored rather than raised
    with on_stop(print_stopped), executor, contextlib.closing(executor.map(run, work)) as mapped:
        for result in (r for batch in mapped for r in batch):
            if args.budget is not None and time.monotonic() - start >= args.budget:
                break
            runs += 1
            steps += result.steps
            if result.safety is not None:
                unsafe += 1
                first = first or result
                if not args.all:
                    break
            elif not result.live:
                not_live += 1
                first_live = first_live or result
            spent = None if args.budget is None else (time.monotonic() - start) / args.budget
            meter.update(runs, fraction=None if spent is None else max(spent, runs / planned),
                         extra=f"{unsafe} unsafe, {not_live} not live")
    seconds = time.monotonic() - start
    rate = runs / seconds if seconds > 0 else 0.0
    print(f"scenarios {runs} in {seconds:.2f} s: {rate:.0f} scenarios/s; unsafe {unsafe}, not live {not_live}")
    summary = {"n": space.n, "twins": space.twins, "partitions": space.partitions, "views": args.views, "rules": args.rules,
               "symmetry": symmetry, "shard": list(shard), "sample": args.sample, "seed": args.seed,
               "restrict": space.restrict, "stepping": stepping, "sampler": args.sampler, "fork_rate": args.fork_rate if args.sampler == "forks" else None, "scenarios": runs,
               "seconds": round(seconds, 3), "scenarios_per_second": round(rate, 1), "unsafe": unsafe, "not_live": not_live,
               "violation": None}
    status = EXIT_OK
    shown = first or first_live
    if shown is not None:
        status = EXIT_VIOLATION
        with tempfile.TemporaryDirectory(prefix=".hotswarm-twins-") as scratch, \
                on_stop(lambda stop: print(f"VIOLATION {shown.safety or 'EveryHonestCommits'} in scenario "
                                           f"{scenario_in_words(space, shown.scenario)} after {runs} scenarios; STOPPED by "
                                           f"{stop.name} while shrinking it, nothing saved", flush=True)):
            saved = save_counterexample(space, shown.scenario, args.rules, args.sync_views, scratch)
            if saved is not None:
                path, note = publish(Path(saved[0]), output_folder(args, "twins") / Path(saved[0]).name, args.force)
                saved = (path, *saved[1:])
        kind = shown.safety or "EveryHonestCommits"
        print(f"VIOLATION {kind}: {shown.reason or 'an honest replica committed nothing after the scenario'}")
        print(f"scenario: {scenario_in_words(space, shown.scenario)}")
        if saved is not None:
            path, raw, shrunk, shown_property = saved
            shows = "" if shown_property == kind else f" (showing {shown_property}, a shorter safety violation)"
            print(f"schedule of {raw} events shrunk to {shrunk}{shows}: {path}{note}")
            print(f"replay with: hotswarm replay {path}")
        summary["violation"] = {"property": kind, "reason": shown.reason, "scenario": list(shown.scenario),
                                "views": space.describe(shown.scenario),
                                "file": str(saved[0]) if saved else None, "raw_length": saved[1] if saved else None,
                                "shrunk_length": saved[2] if saved else None, "shrunk_property": saved[3] if saved else None}
    if args.json:
        write_json(args.json, summary)
    return status
