"""Mutation benchmark: the audit's mutation score over the spec; prints JSON lines, never asserts.

    python benchmarks/mutation.py [--rules NAME] [--profiles quick ci] [--modules PATH ...] [--sample N --seed S] [--jobs J]

One line per (profile, module): generated, killed, survived, timed out, equivalent, score, seconds
per mutant, the clean audit's seconds and the commit the spec was at (`hotswarm mutation --json`
has every survivor too). The default is the full run: every in-scope mutant of safety_rules.py,
replica.py, validation.py and system.py, under quick and ci: hours on 2 cores, so sample with
--sample. With --rules NAME (a protocol variant) the audit runs under NAME and the default modules
are the variant's (model_check.mutation.DEFAULT_MODULES). Needs the `mutation` extra (Cosmic Ray).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model_check.mutation import DEFAULT_MODULES, DEFAULT_RULES, SPEC_MODULES, run_mutation  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rules", choices=list(DEFAULT_MODULES), default=DEFAULT_RULES)
    parser.add_argument("--profiles", nargs="+", default=["quick", "ci"])
    parser.add_argument("--modules", nargs="+", help="default: hotstuff's four spec files, or the variant's modules")
    parser.add_argument("--sample", type=int, help="mutants per module, drawn with --seed (default: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    modules = args.modules or list(SPEC_MODULES if args.rules == DEFAULT_RULES else DEFAULT_MODULES[args.rules])
    for profile in args.profiles:
        for module in modules:
            with tempfile.TemporaryDirectory(prefix="mutation-bench-") as out:
                report = run_mutation(profile, [module], args.sample, args.seed, args.jobs, Path(out), rules=args.rules)
            figures = report.to_json()
            print(json.dumps({"benchmark": "mutation", "rules": args.rules, "profile": profile, "module": module, "commit": report.commit,
                              "sample": args.sample, "seed": args.seed, "jobs": args.jobs,
                              **{key: figures[key] for key in ("generated", "killed", "survived", "timed_out", "equivalent",
                                                                "errors", "score", "seconds_per_mutant", "baseline_seconds")},
                              "survivors": [s["name"] for s in report.survivors if not s.get("why")]}), flush=True)


if __name__ == "__main__":
    main()
