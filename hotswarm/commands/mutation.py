"""`hotswarm mutation`: the audit's mutation score over the spec (Cosmic Ray; opt-in, `pip install hotswarm[mutation]`)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from infrastructure.executors import default_jobs
from model_check.audit import PROFILES
from model_check.mutation import DEFAULT_MODULES, DEFAULT_RULES, SPEC_MODULES, MutationInputError, MutationRunError

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from ..progress import add_progress_arguments, progress_wanted


def register(subparsers) -> None:
    parser = subparsers.add_parser("mutation", help="mutation score: run an audit profile against every first-order mutant of the spec")
    parser.add_argument("--profile", choices=sorted(PROFILES), default="quick", help="audit profile used as the kill command (default quick)")
    parser.add_argument("--rules", choices=list(DEFAULT_MODULES), default=None,
                        help="the protocol audited: the kill command is `hotswarm audit --rules NAME` (default hotstuff; "
                             "--retally and --rerun-survivors take the finished run's)")
    parser.add_argument("--modules", nargs="+", default=None, metavar="PATH",
                        help="spec files to mutate, relative to the repository (default: hotstuff's safety_rules.py; a "
                             "variant's own module plus safety_rules.py, replica.py, validation.py; all four of hotstuff: "
                             f"{' '.join(SPEC_MODULES)})")
    parser.add_argument("--sample", type=int, help="run only N mutants, drawn with --seed (default: all)")
    parser.add_argument("--seed", type=int, default=0, help="seed of --sample (default 0)")
    parser.add_argument("--jobs", type=int, default=None, metavar="N",
                        help=f"worker processes, each in its own copy of the repository (default: one per core, {default_jobs()} here)")
    parser.add_argument("--out", default="mutation-out", help="directory for the session, log and report.json (default mutation-out)")
    parser.add_argument("--timeout", type=float, help="seconds per mutant before it counts as timed out (default 4x the clean audit, at least 60)")
    parser.add_argument("--skip-clean-check", action="store_true",
                        help="do not first run the audit on the unmutated copy (only when it is known to pass: else every mutant counts as killed)")
    parser.add_argument("--skip-listed-equivalents", action="store_true",
                        help="count the sampled mutants docs/mutation-equivalent.toml lists as equivalent without running them "
                             "(each would survive a full audit; only a run that executes them checks the listing)")
    parser.add_argument("--retally", action="store_true",
                        help="run nothing: recount the finished run in --out with the current docs/mutation-equivalent.toml")
    parser.add_argument("--rerun-survivors", action="store_true",
                        help="run the survivors and timed-out mutants of the finished run in --out again, against the audit as it "
                             "is now (after adding a check for them), and recount")
    parser.add_argument("--json", action="store_true", help="print the report as JSON instead of a table")
    add_progress_arguments(parser, "no progress messages on stderr")
    parser.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    try:
        import cosmic_ray  # noqa: F401
    except ImportError:
        raise UsageError("Cosmic Ray is not installed: pip install 'hotswarm[mutation]'") from None
    from model_check.mutation import rerun_survivors, retally, run_mutation

    jobs = default_jobs() if args.jobs is None else args.jobs
    say = (lambda message: print(message, file=sys.stderr, flush=True)) if progress_wanted(args) else None
    try:
        if args.retally and args.rerun_survivors:
            raise UsageError("--retally runs nothing; --rerun-survivors runs the survivors: choose one")
        if args.retally or args.rerun_survivors:
            finished = retally(Path(args.out))
            if args.rules not in (None, finished.rules):
                raise UsageError(f"the run in {args.out} audited --rules {finished.rules}, not {args.rules}")
            report = rerun_survivors(Path(args.out), jobs, args.timeout, progress=say) if args.rerun_survivors else finished
        else:
            report = run_mutation(args.profile, args.modules, args.sample, args.seed, jobs, Path(args.out), args.timeout,
                                  progress=say, check_clean=not args.skip_clean_check,
                                  run_listed_equivalents=not args.skip_listed_equivalents, rules=args.rules or DEFAULT_RULES)
    except MutationInputError as error:
        raise UsageError(str(error)) from None
    except MutationRunError as error:  # nothing measured: the clean spec fails its own audit, or Cosmic Ray did
        print(f"hotswarm mutation: {error}", file=sys.stderr)
        return EXIT_VIOLATION
    print(json.dumps(report.to_json(), indent=1) if args.json else report.table())
    return EXIT_OK
