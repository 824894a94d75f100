"""`hotswarm replay FILE`: re-execute a schedule (from the model checker or a fuzzer) on the spec."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from infrastructure.figures import figure_path

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from ._figures import add_figure_arguments
from .common import input_errors_as_usage
from .render import chart_legend


def register(subparsers) -> None:
    parser = subparsers.add_parser("replay", help="re-execute a hotswarm-schedule/1 file and report the violation it shows")
    parser.add_argument("file", metavar="FILE", help="schedule written by `hotswarm check` or a fuzzer")
    parser.add_argument("--rules", metavar="REF", default=None,
                        help="replay with these rules instead of the schedule's: hotstuff, two-chain, reputation, two-chain-reputation, a mutant name or package.module:ATTRIBUTE")
    parser.add_argument("--chart", action="store_true", help="print the message-sequence chart")
    parser.add_argument("--figure", metavar="FILE", help="draw the message-sequence chart into FILE (format: --format, else FILE's suffix)")
    parser.add_argument("--svg", metavar="FILE", help="the same as --figure FILE --format svg")
    add_figure_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="only the verdict")
    parser.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from adversaries.scenario import ReplayError, ScenarioError, Schedule
    from model_check.explain import explain
    from model_check.render import chart_figure, sequence_chart
    from model_check.replaying import replay_schedule

    with input_errors_as_usage():  # a figure name that contradicts --format fails before the replay
        figures = [figure_path(args.figure, args.format)] if args.figure else []
        figures += [figure_path(args.svg, "svg")] if args.svg else []
    try:
        schedule = Schedule.load(args.file)
        recorded = schedule.scenario.rules
        if args.rules is not None:
            schedule = replace(schedule, scenario=replace(schedule.scenario, rules=args.rules))
        verdict = replay_schedule(schedule)
    except ReplayError as error:
        if args.rules is None or args.rules == recorded:
            raise UsageError(str(error)) from None
        # Other rules (another leader election, say) send other messages: the recorded run no longer
        # applies, which is the answer to "does it still happen under these rules?"
        print(f"schedule {args.file}: recorded under rules {recorded}; under rules {args.rules} the run diverges "
              f"({error}): the counterexample does not reproduce")
        return EXIT_OK
    except ScenarioError as error:
        raise UsageError(str(error)) from None
    if not args.quiet:
        origin = ", ".join(f"{k}={v}" for k, v in schedule.origin.items()) or "unknown origin"
        print(f"schedule {args.file}: rules {schedule.scenario.rules}, n={schedule.scenario.n}, {len(schedule.events)} events ({origin})")
        for index, line in enumerate(verdict.lines, 1):
            print(f"  {index:>4}  {line}")
    if args.chart:
        print(sequence_chart(verdict.model, verdict.trace, violated=verdict.property, step=verdict.step))
        print(chart_legend(verdict.model))
    for figure in figures:
        chart_figure(verdict.model, verdict.trace, figure, title=f"{Path(args.file).name}: {verdict.property or 'no violation'}",
                     violated=verdict.property, step=verdict.step, dpi=args.dpi)
        print(f"chart: {figure}")
    print(verdict.summary)
    if verdict.property is not None:
        print(explain(schedule, verdict))
    return EXIT_VIOLATION if verdict.property is not None else EXIT_OK
