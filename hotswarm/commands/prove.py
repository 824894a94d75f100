"""`hotswarm prove`: z3 proofs of quorum intersection (unbounded n, f) and bounded rule safety."""

from __future__ import annotations

import argparse

from ..exits import EXIT_OK, EXIT_VIOLATION, UsageError
from .common import integers, write_json


def register(subparsers) -> None:
    parser = subparsers.add_parser("prove", help="z3: quorum intersection for all n >= 3f+1, bounded safety of the rules")
    parser.add_argument("--views", type=int, default=5, help="views of the symbolic block tree (default 5)")
    parser.add_argument("--config", action="append", metavar="N,F", help="configurations for bounded safety (default 4,1 7,2 10,3)")
    parser.add_argument("--samples", type=int, default=2000, help="differential samples: SMT rules vs executable Rules (default 2000)")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON")
    parser.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    import time

    from model_check.proofs import differential_check, prove_bounded_safety, prove_quorum_intersection, quorum_countermodel

    if args.views < 1:
        raise UsageError(f"--views must be at least 1, got {args.views}")
    configs = []
    for text in args.config or ["4,1", "7,2", "10,3"]:
        n, f = integers(text, ",", f"--config wants N,F, got {text!r}", count=2)
        if f < 0 or n < 3 * f + 1:
            raise UsageError(f"--config {text}: needs n >= 3f+1")
        configs.append((n, f))
    results = [prove_quorum_intersection(), quorum_countermodel(1), quorum_countermodel(2)]
    results += [prove_bounded_safety(n, f, args.views) for n, f in configs]
    status = EXIT_OK
    for result in results:
        mark = "PROVEN " if result.proven else "FAILED "
        if result.name.startswith("QuorumCountermodel"):
            mark = "FOUND  " if result.proven else "MISSING"
        print(f"{mark} {result.name}  [{result.seconds:.2f} s]  {result.detail}")
        if not result.proven:
            status = EXIT_VIOLATION
    started = time.perf_counter()
    try:
        agreed = differential_check(args.samples)
        print(f"AGREES  SMT encoding vs executable Rules on {args.samples} sampled inputs per rule "
              f"({', '.join(agreed)})  [{time.perf_counter() - started:.2f} s]")
    except AssertionError as error:
        print(f"DIFFERS SMT encoding vs executable Rules: {error}")
        status = EXIT_VIOLATION
    if args.json:
        write_json(args.json, [{"name": r.name, "proven": r.proven, "seconds": round(r.seconds, 3), "detail": r.detail,
                                "countermodel": r.countermodel} for r in results])
    return status
