"""`hotswarm serve`: the browser explorer of saved counterexamples, audits, trials and live models."""

from __future__ import annotations

import argparse

from ..exits import EXIT_OK, UsageError
from .common import input_errors_as_usage


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "serve", help="open saved counterexamples, audits, trials and a live model in the browser",
        description="Starts a local web app. PATH is a saved schedule (a counterexample of check, fuzz, twins or "
                    "a swarm monitor), an audit output folder, or a trials output folder; with one PATH, / opens "
                    "it. The interactive explorer walks --model, --scenario, or by default the 4-replica HotStuff "
                    "scenario, step by step with the spec's own apply.")
    parser.add_argument("paths", nargs="*", metavar="PATH", help="schedules and output folders to serve")
    parser.add_argument("--model", metavar="package.module:ATTR",
                        help="a Model of model_check.engine (or a zero-argument callable returning one) to explore")
    parser.add_argument("--scenario", metavar="FILE",
                        help="explore the scenario of this schedule or scenario JSON file (default: 4 honest replicas)")
    parser.add_argument("--rules", default=None, metavar="REF", help="Rules of the explored default scenario (default hotstuff)")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    parser.add_argument("--port", type=int, default=8765, help="port (default 8765; 0 picks a free one)")
    parser.add_argument("--allow-remote", action="store_true", help="allow binding a non-loopback address")
    parser.add_argument("--quiet", action="store_true", help="no request log on stderr")
    parser.set_defaults(handler=handle)


def _walk(args: argparse.Namespace):
    from adversaries.scenario import Scenario, ScenarioError, Schedule
    from infrastructure.json_files import read_json

    from ..web.views import Walk

    if args.model and (args.scenario or args.rules):
        raise UsageError("--model explores a model of its own: drop --scenario and --rules")
    if args.model:
        from model_check.user_models import load_model

        with input_errors_as_usage():
            return Walk(load_model(args.model), args.model)
    with input_errors_as_usage():
        if args.scenario:
            data = read_json(args.scenario, "scenario", ScenarioError)
            scenario = Schedule.load(args.scenario).scenario if isinstance(data, dict) and "events" in data \
                else Scenario.from_json(data)
            label = args.scenario
        else:
            scenario = Scenario.make(4, rules=args.rules or "hotstuff")
            label = f"HotStuff n=4, rules {args.rules or 'hotstuff'}"
        return Walk(scenario.model(), label)


def handle(args: argparse.Namespace) -> int:
    from ..web.server import Explorer, SourceError, is_loopback, make_server

    if not is_loopback(args.host) and not args.allow_remote:
        raise UsageError(f"--host {args.host} is not a loopback address; add --allow-remote to serve other machines")
    if not 0 <= args.port < 65536:
        raise UsageError(f"--port must be 0..65535, got {args.port}")
    try:
        explorer = Explorer.from_paths(args.paths, _walk(args))
    except SourceError as error:
        raise UsageError(str(error)) from None
    try:
        server = make_server(explorer, args.host, args.port, quiet=args.quiet)
    except OSError as error:
        raise UsageError(f"cannot listen on {args.host}:{args.port}: {error.strerror or error}") from None
    host, port = server.server_address[:2]
    print(f"hotswarm serve: {len(explorer.sources)} source(s); open http://{host}:{port}/ (Ctrl-C stops)", flush=True)
    try:
        server.serve_forever(poll_interval=0.2)
    finally:
        server.server_close()
    return EXIT_OK
