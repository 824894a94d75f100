"""`hotswarm explore`: one seeded trial, its figures, and a PNG of the map and every trajectory; exit 1 if it misses its goal."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from infrastructure.figures import figure_path

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from ..outputs import OUTPUT_ROOT, add_force_argument, refuse_to_overwrite
from ..progress import Meter, add_progress_arguments, progress_wanted
from ._figures import add_figure_arguments
from ._mavlink_flags import add_mavlink_arguments
from .common import input_errors_as_usage
from .trials import add_swarm_arguments, base_spec, emit_mavlink, rules_names, swarm_name_parts


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "explore", help="run one swarm trial and draw its map (obstacles, marks, target, trajectories)",
        description="Trial INDEX of `hotswarm trials --seed S` for the chosen environment, run alone and drawn.",
        epilog="Exit 0 when the swarm reaches its goal, 1 when it fails it (still searching at the failure bound, or a "
               "false target confirmed) or a consensus property is violated, 2 on bad input.")
    parser.add_argument("--env", default="obstacles", help="open or obstacles (default obstacles)")
    parser.add_argument("--situation", default="A", help="A, A-f, B or C (default A)")
    parser.add_argument("--trial", type=int, default=0, metavar="INDEX", help="trial index within the seed's campaign (default 0)")
    parser.add_argument("--out", default=None, metavar="FILE",
                        help=f"map image; its suffix sets the format unless --format does (default {OUTPUT_ROOT}/explore-<env>-"
                             "<situation>-seed<S>-trial<INDEX>.png, plus every other flag given away from its default, e.g. "
                             "...-trial0-n7-grid40x40.png)")
    parser.add_argument("--schedules", default=str(OUTPUT_ROOT), metavar="DIR",
                        help=f"where a violation's schedule is saved (default {OUTPUT_ROOT})")
    add_figure_arguments(parser)
    add_force_argument(parser)
    add_progress_arguments(parser)
    add_swarm_arguments(parser)
    add_mavlink_arguments(parser)
    parser.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from swarm.plots import map_plot
    from swarm.trial import ENVIRONMENTS, SITUATIONS, Trial, TrialError, derive_seed
    from swarm.world import WorldError

    if args.env not in ENVIRONMENTS:
        raise UsageError(f"--env must be one of {', '.join(ENVIRONMENTS)}, got {args.env!r}")
    if args.situation not in SITUATIONS:
        raise UsageError(f"--situation must be one of {', '.join(SITUATIONS)}, got {args.situation!r}")
    if args.trial < 0:
        raise UsageError(f"--trial must not be negative, got {args.trial}")
    if len(rules_names(args)) > 1:
        raise UsageError(f"explore runs one trial under one protocol: --rules takes one name, got {args.rules!r}")
    spec = replace(
        base_spec(args), environment=args.env, situation=args.situation, index=args.trial,
        world_seed=derive_seed(args.seed, "world", args.env, args.trial),
        agent_seed=derive_seed(args.seed, "agents", args.env, args.trial), schedule_dir=args.schedules,
    )
    default_name = OUTPUT_ROOT / ("-".join([f"explore-{spec.environment}-{spec.situation}-seed{args.seed}-trial{args.trial}",
                                            *swarm_name_parts(args)]) + f".{args.format or 'png'}")
    with input_errors_as_usage():  # a contradictory --out and --format is reported before the trial runs
        out = figure_path(args.out or default_name, args.format)
    try:
        world = spec.validate().world()
    except (WorldError, TrialError) as error:
        raise UsageError(str(error)) from None
    refuse_to_overwrite(out, args.force)
    print(f"seed {args.seed}: trial {args.trial}, environment {spec.environment}, situation {spec.situation}, "
          f"n={spec.n}, k={spec.k}, grid {world.width}x{world.height}, start {world.start}, target {world.target}, rules {spec.rules}")
    meter = Meter(progress_wanted(args), "rounds of the failure bound (the goal usually comes sooner)")

    def on_round(round_: int, bound: int) -> None:
        meter.total = bound
        meter.update(round_)

    result = Trial(spec, world).run(on_round=on_round)
    outcome = "done" if result.success else "FAILED" if result.failed_at_bound else "not done"
    print(f"{outcome} in {result.rounds} rounds (lower bound {result.lower_bound}, ratio {result.ratio:.2f}, "
          f"failure bound {result.bound}); Byzantine agents {result.byzantine_agents}; false completions {result.false_completions}")
    latency = "-" if result.consensus_latency is None else f"{result.consensus_latency:.1f} rounds"
    print(f"consensus steps {result.consensus_steps}, sighting-to-commit latency {latency}, rejected reports {result.rejected_reports}, "
          f"messages per agent {sum(result.messages_per_agent) / result.n:.0f}, bytes per agent {sum(result.bytes_per_agent) / result.n:.0f}")
    for round_, vehicle, kind, text in result.events:
        if kind != "target_sighted" or vehicle is not None:
            print(f"  round {round_:>4}  {kind:<25} {text}")
    out.parent.mkdir(parents=True, exist_ok=True)
    map_plot(result, world, out, format=args.format, dpi=args.dpi)
    print(f"map: {out}")
    if result.violation:
        print(f"VIOLATION of {result.violation}: schedule {Path(args.schedules) / result.schedule if result.schedule else '-'}")
    emit_mavlink(args, [result.to_flight()], [f"{spec.environment}-{spec.situation}-seed{args.seed}"])
    return EXIT_VIOLATION if result.violation or not result.success else EXIT_OK
