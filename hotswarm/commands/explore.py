"""`hotswarm explore`: one seeded trial, its figures, and a PNG of the map and every trajectory."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from infrastructure.figures import figure_path

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from ._figures import add_figure_arguments
from .common import input_errors_as_usage
from .mavlink import add_mavlink_arguments
from .trials import add_swarm_arguments, base_spec, emit_mavlink


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "explore", help="run one swarm trial and draw its map (obstacles, marks, target, trajectories)",
        description="Trial INDEX of `hotswarm trials --seed S` for the chosen environment, run alone and drawn.")
    parser.add_argument("--env", default="obstacles", help="open or obstacles (default obstacles)")
    parser.add_argument("--situation", default="A", help="A, B or C (default A)")
    parser.add_argument("--trial", type=int, default=0, metavar="INDEX", help="trial index within the seed's campaign (default 0)")
    parser.add_argument("--out", default=None, metavar="FILE",
                        help="map image; its suffix sets the format unless --format does (default explore-<env>-<situation>-seed<S>.png)")
    parser.add_argument("--schedules", default=".", metavar="DIR", help="where a violation's schedule is saved (default .)")
    add_figure_arguments(parser)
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
    spec = replace(
        base_spec(args), environment=args.env, situation=args.situation, index=args.trial,
        world_seed=derive_seed(args.seed, "world", args.env, args.trial),
        agent_seed=derive_seed(args.seed, "agents", args.env, args.trial), schedule_dir=args.schedules,
    )
    with input_errors_as_usage():  # a contradictory --out and --format is reported before the trial runs
        out = figure_path(args.out or f"explore-{spec.environment}-{spec.situation}-seed{args.seed}.{args.format or 'png'}", args.format)
    try:
        world = spec.validate().world()
    except (WorldError, TrialError) as error:
        raise UsageError(str(error)) from None
    print(f"seed {args.seed}: trial {args.trial}, environment {spec.environment}, situation {spec.situation}, "
          f"n={spec.n}, k={spec.k}, grid {world.width}x{world.height}, start {world.start}, target {world.target}")
    result = Trial(spec, world).run()
    outcome = "done" if result.success else "FAILED" if result.failed_at_bound else "not done"
    print(f"{outcome} in {result.rounds} rounds (lower bound {result.lower_bound}, ratio {result.ratio:.2f}, "
          f"failure bound {result.bound}); Byzantine agents {result.byzantine_agents}; false completions {result.false_completions}")
    latency = "-" if result.consensus_latency is None else f"{result.consensus_latency:.1f} rounds"
    print(f"consensus steps {result.consensus_steps}, sighting-to-commit latency {latency}, rejected reports {result.rejected_reports}, "
          f"messages per agent {sum(result.messages_per_agent) / result.n:.0f}, bytes per agent {sum(result.bytes_per_agent) / result.n:.0f}")
    for round_, vehicle, kind, text in result.events:
        if kind != "target_sighted" or vehicle is not None:
            print(f"  round {round_:>4}  {kind:<25} {text}")
    map_plot(result, world, out, format=args.format, dpi=args.dpi)
    print(f"map: {out}")
    if result.violation:
        print(f"VIOLATION of {result.violation}: schedule {Path(args.schedules) / result.schedule if result.schedule else '-'}")
    emit_mavlink(args, [result.to_flight()], [f"{spec.environment}-{spec.situation}-seed{args.seed}"])
    return EXIT_VIOLATION if result.violation else EXIT_OK
