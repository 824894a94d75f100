"""`hotswarm trials`: the paper's experiment: environments × situations × seeded trials, tables and Fig. 3."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from infrastructure.executors import add_executor_arguments
from infrastructure.stopping import Stopped, on_stop

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from ..outputs import OUTPUT_ROOT, add_force_argument, refuse_to_overwrite, varied
from ..progress import add_progress_arguments, progress_wanted
from ._figures import add_figure_arguments
from ._mavlink_flags import add_mavlink_arguments, wants_mavlink
from .common import executor_of, input_errors_as_usage, integers

SWARM_DEFAULTS = {"n": 4, "grid": "20x20", "density": 0.2}
DEFAULT_SITUATIONS = "A,A-f,B,C"  # the paper's A, B, C and the control A-f
# The swarm flags that change a run, and their short labels in default output names.
SWARM_NAME_LABELS = {"n": "n", "byzantine": "k", "grid": "grid", "density": "density", "map": "map", "start": "start",
                     "target": "target", "radio_range": "radio", "strategy": "", "rules": "", "lies": "lies",
                     "lie_rate": "lierate", "exploration": "", "vouched_by": "vouched", "max_rounds": "max"}


def add_swarm_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags shared by `trials` and `explore`: the swarm, the world, the radio and the adversary."""
    from swarm.byzantine import LIES

    parser.add_argument("--n", type=int, default=SWARM_DEFAULTS["n"], help="number of agents (default 4)")
    parser.add_argument("--byzantine", type=int, default=None, metavar="K",
                        help="Byzantine agents in situations B and C (default (n-1)//3; needs n >= 3K+1)")
    parser.add_argument("--grid", default=SWARM_DEFAULTS["grid"], metavar="WxH", help="grid size in 1 m cells (default 20x20)")
    parser.add_argument("--seed", type=int, default=0, help="master seed (default 0); printed, and reproduces the run exactly")
    parser.add_argument("--density", type=float, default=SWARM_DEFAULTS["density"],
                        help="obstacle density of the obstacles environment (default 0.2)")
    parser.add_argument("--map", metavar="FILE", help="map file for the obstacles environment (. free, # obstacle, S start, T target)")
    parser.add_argument("--start", default="0,0", metavar="ROW,COL", help="start cell when the map does not name one (default 0,0)")
    parser.add_argument("--target", default=None, metavar="ROW,COL", help="fixed target cell (default: seeded, per trial)")
    parser.add_argument("--radio-range", type=float, default=None, metavar="CELLS",
                        help="radio range in cells with multi-hop relay (default: fully connected)")
    parser.add_argument("--strategy", default="silent", metavar="NAME",
                        help="consensus strategy of Byzantine agents, from adversaries.registry (default silent)")
    parser.add_argument("--rules", default="hotstuff", metavar="REF",
                        help="Rules of honest replicas: hotstuff, any name adversaries.mutants.resolve_rules knows (a variant "
                             "or a mutant, to see the monitors catch it) or package.module:ATTRIBUTE; `trials` takes a "
                             "comma-separated list and runs the campaign under each, on the same seeds")
    parser.add_argument("--lies", default=",".join(LIES), metavar="LIST",
                        help=f"map lies of Byzantine agents, comma-separated, or 'none' (default {','.join(LIES)})")
    parser.add_argument("--lie-rate", type=float, default=0.1, metavar="P",
                        help="per-round probability of a false target claim / false marks (default 0.1)")
    parser.add_argument("--exploration", choices=("random", "frontier"), default="random",
                        help="when every neighbour is marked: move at random (c-marking, default) or head for the nearest unmarked cell")
    parser.add_argument("--vouched-by", type=int, default=1, metavar="V",
                        help="before that fallback, prefer cells fewer than V distinct agents stood on (f+1: distrust lone 'nothing here'); default 1 = off")
    parser.add_argument("--max-rounds", type=int, default=None, metavar="R",
                        help="failure bound in rounds (default: 2 x the cells reachable from the start)")
    parser.set_defaults(swarm_defaults={dest: parser.get_default(dest) for dest in SWARM_NAME_LABELS})


def swarm_name_parts(args: argparse.Namespace) -> list[str]:
    """The swarm flags given away from their defaults, as parts of a default output name."""
    return varied(args, args.swarm_defaults, SWARM_NAME_LABELS)


def emit_mavlink(args: argparse.Namespace, flights: list, names: list[str]) -> None:
    """Print what the MAVLink flags wrote or sent (nothing when none was given)."""
    if not wants_mavlink(args):
        return
    from .mavlink import emit_flights

    summary = emit_flights(args, flights, names)
    if summary:
        print(summary)


def base_spec(args: argparse.Namespace):
    """A validated TrialSpec template from the shared flags; UsageError names what is wrong."""
    from swarm.byzantine import LIES
    from swarm.trial import TrialError, TrialSpec
    from swarm.world import WorldError, build_world, parse_grid, read_map

    try:
        width, height = parse_grid(args.grid)
        start = _cell(args.start, "--start")
        target = _cell(args.target, "--target") if args.target is not None else None
        map_text = None
        if args.map is not None:
            map_file = read_map(args.map)
            width, height = map_file.width, map_file.height
            build_world(seed=args.seed, start=start, target=target, map_file=map_file)  # checks start and target now
            map_text = Path(args.map).read_text()
            if map_file.start is not None:
                start = map_file.start
        lies = () if args.lies.strip().lower() in ("", "none") else tuple(x.strip() for x in args.lies.split(","))
        unknown = [x for x in lies if x not in LIES]
        if unknown:
            raise UsageError(f"unknown lies {unknown}; known: {', '.join(LIES)}")
        if args.max_rounds is not None and args.max_rounds < 1:
            raise UsageError(f"--max-rounds must be at least 1, got {args.max_rounds}")
        if not 0.0 <= args.density < 1.0:
            raise UsageError(f"--density must be in [0, 1), got {args.density}")
        spec = TrialSpec(
            n=args.n, byzantine=args.byzantine, width=width, height=height, obstacle_density=args.density,
            map_text=map_text, start=start, target=target, radio_range=args.radio_range, strategy=args.strategy, lies=lies,
            lie_rate=args.lie_rate, max_rounds=args.max_rounds, rules=rules_names(args)[0], exploration=args.exploration,
            vouched_by=args.vouched_by,
        )
        for situation in ("A", "B"):
            _replace(spec, situation=situation).validate()
        build_world(width, height, 0.0, args.seed, start, target)  # start and target inside the grid
    except (WorldError, TrialError) as error:
        raise UsageError(str(error)) from None
    from adversaries.mutants import resolve_rules
    from adversaries.registry import BEHAVIOURS

    if args.strategy not in BEHAVIOURS:
        raise UsageError(f"unknown strategy {args.strategy!r}; known: {', '.join(sorted(BEHAVIOURS))}")
    with input_errors_as_usage():
        for name in rules_names(args):
            resolve_rules(name)
    return spec


def rules_names(args: argparse.Namespace) -> list[str]:
    """The protocols --rules names, in order, each once (`trials` runs under each; `explore` takes one)."""
    names = list(dict.fromkeys(x.strip() for x in args.rules.split(",") if x.strip()))
    if not names:
        raise UsageError(f"--rules names no rules: {args.rules!r}")
    return names


def _replace(spec, **changes):
    from dataclasses import replace

    return replace(spec, **changes)


def _cell(text: str, flag: str) -> tuple[int, int]:
    row, col = integers(text, ",", f"{flag} expects ROW,COL, got {text!r}", count=2)
    if row < 0 or col < 0:
        raise UsageError(f"{flag} must not be negative, got {text!r}")
    return row, col


def _names(text: str, known: tuple[str, ...], flag: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    unknown = [x for x in names if x not in known]
    if not names or unknown:
        raise UsageError(f"{flag} takes a comma-separated subset of {','.join(known)}, got {text!r}")
    return list(dict.fromkeys(names))


def register(subparsers) -> None:
    from swarm.columns import COLUMN_LEGEND

    parser = subparsers.add_parser(
        "trials", help="run the swarm experiment (environments x situations x trials), write results and the box plot",
        description="Situations: A no Byzantine agent; A-f B's regular agents alone (n-k honest agents, the control "
                    "that isolates what consensus costs); B k Byzantine agents with consensus (hotstuff_spec); "
                    "C k Byzantine agents without consensus. Prints the summary and the paper's comparisons (B against "
                    "A, B against A-f); writes results.json, results.csv, summary.txt and rounds.png "
                    "(rounds.svg or rounds.pdf with --format).",
        epilog=COLUMN_LEGEND, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=30, help="trials per environment and situation (default 30)")
    parser.add_argument("--envs", default="open,obstacles", help="environments, comma-separated (default open,obstacles)")
    parser.add_argument("--situations", default=DEFAULT_SITUATIONS, help=f"situations, comma-separated (default {DEFAULT_SITUATIONS})")
    add_executor_arguments(parser)
    parser.add_argument("--out", default=None, metavar="DIR",
                        help=f"output directory (default {OUTPUT_ROOT}/trials-seed<S>, plus every other flag given "
                             "away from its default, e.g. trials-seed0-n7-grid40x40)")
    add_force_argument(parser)
    add_progress_arguments(parser, "no progress bar on stderr")
    parser.add_argument("--no-progress", dest="quiet", action="store_true", help="deprecated alias of --quiet")
    add_figure_arguments(parser)
    add_swarm_arguments(parser)
    add_mavlink_arguments(parser)
    parser.set_defaults(handler=handle)


def file_label(rules: str) -> str:
    """A rules name or reference as a file or folder name."""
    return rules.replace("/", "_").replace(":", "_")


def violations_folder(rules: str, protocols: list[str]) -> Path:
    """Where a trial's violation schedule goes: violations/, or violations/RULES when several protocols run."""
    return Path("violations") if len(protocols) == 1 else Path("violations") / file_label(rules)


def print_stopped_trials(stop: Stopped, total: int, out: Path, seconds: float) -> None:
    """The partial summary of a campaign stopped by a signal: the table of the trials done (the
    first ones, in campaign order); --out is left as it was."""
    from swarm.campaign import format_table, summarize

    done = stop.partial if isinstance(stop.partial, list) else []
    if done:
        print(format_table(summarize(done)))
    violations = sum(1 for r in done if r.violation)
    print(f"STOPPED by {stop.name} after {len(done)} of {total} trials in {seconds:.1f} s"
          + (f", {violations} with a safety violation" if violations else "") + f"; nothing written to {out}", flush=True)


def handle(args: argparse.Namespace) -> int:
    from infrastructure.figures import pyplot
    from swarm.campaign import (
        OutputDirectory,
        comparisons,
        format_comparisons,
        format_table,
        run_trials,
        summarize,
        trial_specs,
        write_results,
    )
    from swarm.plots import box_plot
    from swarm.trial import ENVIRONMENTS, SITUATIONS

    if args.trials < 1:
        raise UsageError(f"--trials must be at least 1, got {args.trials}")
    environments = _names(args.envs, ENVIRONMENTS, "--envs")
    situations = _names(args.situations, SITUATIONS, "--situations")
    base = base_spec(args)
    protocols = rules_names(args)
    out = Path(args.out) if args.out else OUTPUT_ROOT / "-".join(
        [f"trials-seed{args.seed}", *swarm_name_parts(args),
         *varied(args, {"trials": 30, "envs": "open,obstacles", "situations": DEFAULT_SITUATIONS},
                 {"trials": "trials", "envs": "", "situations": "sit"})])
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} exists and is not a directory")
    refuse_to_overwrite(out, args.force)
    under = f" x {len(protocols)} protocols" if len(protocols) > 1 else ""
    print(f"seed {args.seed}: {args.trials} trials x {len(environments)} environments x {len(situations)} situations{under}, "
          f"n={base.n}, k={_replace(base, situation='B').k}, grid {base.width}x{base.height}, rules {','.join(protocols)}",
          flush=True)
    parameters = {
        "seed": args.seed, "trials": args.trials, "environments": environments, "situations": situations,
        "n": base.n, "k": _replace(base, situation="B").k, "grid": f"{base.width}x{base.height}", "density": base.obstacle_density,
        "map": args.map, "start": list(base.start), "target": list(base.target) if base.target else None, "radio_range": base.radio_range, "strategy": base.strategy,
        "lies": list(base.lies), "lie_rate": base.lie_rate, "max_rounds": base.max_rounds,
        "rules": protocols[0] if len(protocols) == 1 else protocols, "exploration": base.exploration, "vouched_by": base.vouched_by,
    }
    executor = executor_of(args)
    started = time.perf_counter()
    total = args.trials * len(environments) * len(situations) * len(protocols)
    with on_stop(lambda stop: print_stopped_trials(stop, total, out, time.perf_counter() - started)), executor, \
            OutputDirectory(out) as directory:
        # Violation schedules are written by the workers into the temporary directory, then moved with it.
        specs = [_replace(spec, schedule_dir=str(directory / violations_folder(spec.rules, protocols)))
                 for spec in trial_specs(base, args.trials, environments, situations, args.seed, protocols)]
        results = run_trials(specs, progress=progress_wanted(args), executor=executor, meanwhile=pyplot)
        summary = summarize(results)
        write_results(directory, results, summary, parameters)
        table = format_table(summary)
        compared = format_comparisons(comparisons(results))
        (directory / "summary.txt").write_text(format_table(summary, legend=True) + "\n" + (f"\n{compared}\n" if compared else ""))
        figure = box_plot(results, directory / f"rounds.{args.format or 'png'}", format=args.format, dpi=args.dpi,
                          title=f"n={base.n}, k={parameters['k']}, {parameters['grid']}, {args.trials} trials, seed {args.seed}")
        flights = [r.to_flight() for r in results]
        names = [("" if len(protocols) == 1 else f"{file_label(r.rules)}-") + f"{r.environment}-{r.situation}-{r.index:03d}"
                 for r in results]
    elapsed = time.perf_counter() - started
    print(table)
    if compared:
        print(compared)
    print("(the columns are explained in summary.txt and `hotswarm trials --help`)")
    print(f"{len(results)} trials in {elapsed:.1f} s; wrote {out}/results.json, results.csv, summary.txt, {figure.name}")
    violations = [r for r in results if r.violation]
    for r in violations:
        print(f"VIOLATION of {r.violation} in {r.environment}/{r.situation}/{r.index}{'' if len(protocols) == 1 else ' under ' + r.rules}: "
              f"schedule {out / violations_folder(r.rules, protocols) / str(r.schedule)}", file=sys.stderr)
    emit_mavlink(args, flights, names)
    return EXIT_VIOLATION if violations else EXIT_OK
