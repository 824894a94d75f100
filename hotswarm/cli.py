"""Entry point of `hotswarm`: parses the subcommand and maps outcomes to exit codes 0/1/2/3/130/143."""

from __future__ import annotations

import argparse
import contextlib
import difflib
import os
import sys
from collections.abc import Sequence

from infrastructure.stopping import as_stopped, end_descendants, requested, stop_on_signals

from .commands import COMMAND_NAMES, load
from .exits import EXIT_USAGE, UsageError


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The whole parser; or, when `argv` names a subcommand, the parser with that subcommand alone
    registered in full (the others by name only, so a typo still lists them): a command line then
    imports only the module of its own subcommand."""
    chosen = _chosen_command(argv)
    parser = argparse.ArgumentParser(
        prog="hotswarm",
        description="Formally-checked Chained HotStuff: specification, model checking, adversaries, UAV swarm.",
        epilog="Exit codes: 0 = every checked property holds, 1 = a property was violated, 2 = bad input or usage, "
               "3 = no verdict (an incomplete search or inconclusive liveness), 130 = stopped by Ctrl-C (SIGINT), "
               "143 = stopped by SIGTERM (both print what was done so far and write no output file).",
    )
    parser.add_argument("--version", action="version", version=f"hotswarm {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_NAMES:
        if chosen is None or name == chosen:
            load(name).register(subparsers)
        else:
            subparsers.add_parser(name, add_help=False)
    return parser


def _chosen_command(argv: Sequence[str] | None) -> str | None:
    """The subcommand `argv` names (its first word that is not an option), if it is one of ours."""
    if argv is None:
        return None
    first = next((word for word in argv if not word.startswith("-")), None)
    return first if first in COMMAND_NAMES else None


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version  # only for --version: a slow import

    try:
        return version("hotswarm")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def _parse(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> argparse.Namespace:
    """parse_args, except that an unknown option of a subcommand is reported with that subcommand's
    usage and the closest option it does have (argparse would print the top-level usage)."""
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        command = next(a for a in parser._subparsers._group_actions if isinstance(a, argparse._SubParsersAction))
        sub = command.choices[args.command]
        options = [o for action in sub._actions for o in action.option_strings]
        hints = []
        for word in unknown:
            close = difflib.get_close_matches(word.split("=")[0], options, n=1)
            hints.append(f"{word} (did you mean {close[0]}?)" if close and word.startswith("-") else word)
        sub.error(f"unrecognized arguments: {' '.join(hints)}")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line `argv` (default: this process's own arguments) and return its exit code.
    Run as the program (argv None), a stopped command ends the process as soon as it has cleaned up
    and flushed its output: the interpreter's teardown (a second or more once Dask, numpy and
    matplotlib are loaded) would delay the exit past what a user waits after Ctrl-C."""
    parser = build_parser(sys.argv[1:] if argv is None else argv)
    args = _parse(parser, argv)
    with stop_on_signals():  # SIGINT and SIGTERM raise Stopped; a second one, while it is handled, ends at once
        code = _run(args)
        if argv is None and requested() is not None:
            with contextlib.suppress(OSError, ValueError):  # a closed stream
                sys.stdout.flush()
                sys.stderr.flush()
            os._exit(code)
    return code


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.handler(args))
    except UsageError as error:
        print(f"hotswarm {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into `head` and closed early: not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as interrupt:  # the command has printed what it had done, and written nothing half-done
        stop = as_stopped(interrupt)
        end_descendants()  # whatever the command started and did not end itself
        with contextlib.suppress(OSError):
            sys.stdout.flush()
            print(f"hotswarm {args.command}: {stop}", file=sys.stderr, flush=True)
        return stop.exit_code

if __name__ == "__main__":
    sys.exit(main())
