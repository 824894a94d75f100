"""Every README example run as documented, one JSON line each: command, exit code, expected, wall seconds, ok.

The table and the runner are tests/test_readme_examples.py's: the test runs the fast examples, this script the slow
ones (and, with --all, the fast ones too, to print every example's wall time). Each runs in a fresh temporary folder,
so nothing lands in the repository. The load average before and after each run is printed beside it: the machine may
be shared, and wall time on a loaded machine is an upper bound.

Usage: python benchmarks/readme_examples.py [--all] [--only SUBSTRING ... [--exact]] [--timeout SECONDS]
(--only runs the named examples, fast or slow.)
Exit 0 when every example ran as documented (an expected failure, `xfail`, counts as ok when it still fails), else 1.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

TABLE = Path(__file__).resolve().parents[1] / "tests" / "test_readme_examples.py"


def load_table():
    spec = importlib.util.spec_from_file_location("readme_examples_table", TABLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the class is built
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--all", action="store_true", help="also the fast examples (the test runs them)")
    parser.add_argument("--only", nargs="+", default=(), metavar="SUBSTRING", help="only commands containing one of these")
    parser.add_argument("--exact", action="store_true", help="--only names whole commands")
    parser.add_argument("--timeout", type=float, default=None, help="seconds per example (default: none)")
    args = parser.parse_args(argv)

    table = load_table()
    # Baseline, measured in the same run: starting the CLI at all (interpreter and imports), which the load slows
    # as much as it slows the examples; each example's wall time is also printed as a multiple of it.
    with tempfile.TemporaryDirectory(prefix="readme-example-") as workdir:
        baseline = table.run_example(table.Example("hotswarm --version", 0, "hotswarm", fast=True), Path(workdir))
    print(json.dumps({
        "benchmark": "readme-example-baseline", "command": "hotswarm --version", "exit_code": baseline.exit_code,
        "wall_seconds": round(baseline.seconds, 2), "cpu_seconds": round(baseline.cpu_seconds, 2),
        "load": round(os.getloadavg()[0], 2),
    }), flush=True)
    all_ok = True
    for line, example in table.all_examples():
        named = any(part == example.command if args.exact else part in example.command for part in args.only)
        if (example.fast and not args.all and not args.only) or (args.only and not named):
            continue
        load_before = os.getloadavg()[0]
        with tempfile.TemporaryDirectory(prefix="readme-example-") as workdir:
            try:
                run = table.run_example(example, Path(workdir), timeout=args.timeout)
            except subprocess.TimeoutExpired:
                run = table.Run(exit_code=None, output="", seconds=args.timeout, cpu_seconds=None)
        documented = run.exit_code == example.exit_code and table.shows_output(example, run.output)
        # An xfail row documents the right behaviour the code does not have yet: ok while it still differs.
        ok = documented != bool(example.xfail)
        all_ok &= ok
        print(json.dumps({
            "benchmark": "readme-example", "command": example.command, "readme": line,
            "exit_code": run.exit_code, "expected": {"exit_code": example.exit_code, "output": example.output},
            "documented": documented, "xfail": example.xfail or None, "ok": ok, "fast": example.fast,
            "wall_seconds": round(run.seconds, 2), "x_startup": round(run.seconds / baseline.seconds, 1),
            "cpu_seconds": None if run.cpu_seconds is None else round(run.cpu_seconds, 2), "cpus": os.cpu_count(),
            "load_before": round(load_before, 2), "load_after": round(os.getloadavg()[0], 2),
            **({} if documented else {"output_tail": run.output[-1500:]}),
        }), flush=True)
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
