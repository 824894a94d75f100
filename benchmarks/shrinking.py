"""Shrinking benchmark: the shrink table, one JSON line per counterexample, never asserts.

    python benchmarks/shrinking.py [--seed S] [--mutant NAME ...] [--budget SECONDS] [--no-twins]
    python benchmarks/shrinking.py --rules package.module:ATTR [--bfs-shortest N]   (a mutant outside the corpus)

For every corpus mutant: the raw counterexample `hotswarm fuzz --seed S --mutant NAME` finds (its
own campaign, every kind), its size after delta debugging alone on the fuzz's own scenario
(`simplify=False, max_states=0`, the in-run baseline), after scenario simplification (a beam
search) and delta debugging, and final (after the bounded BFS over the simplified scenario's model too:
`adversaries.fuzz.shrink`); the model checker's BFS-shortest (model_check/corpus.py: for liveness
its lasso, stem + cycle); the final/BFS-shortest ratio; the CPU seconds of the baseline and of the
shrinker, and the shrinker's re-executions (`evaluations`, bounded by `max_evaluations`); the
simplifications made. For commit-no-consecutive-check also the Twins path (the first
counterexample of `hotswarm twins --views 7 --restrict forks`). Each final schedule is checked to
replay (`shows_violation`).

What is counted: the events the replay executes. A safety schedule's events, all of them; a
liveness schedule's scripted prefix (`prefix`, the stem the file records) plus the synchronous
continuation the replay regenerates from it (the loop, judged over the plan's `sync_views` window),
as the model checker counts a lasso's stem and cycle.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adversaries.fuzz import (  # noqa: E402
    CAMPAIGNS,
    Plan,
    campaign,
    execute_plan,
    reproduce,
    schedule_of,
    shows_violation,
    shrink,
)
from hotstuff_spec.system import event_key  # noqa: E402
from model_check.corpus import CORPUS  # noqa: E402


def emit(**figures) -> None:
    print(json.dumps(figures), flush=True)


def table_row(path: str, mutant: str, plan: Plan, events: list, verdict: str, budget: float, bfs_shortest: int | None) -> dict:
    started = time.process_time()
    old = shrink(plan, events, verdict, budget_seconds=budget, max_states=0, simplify=False)
    old_seconds = time.process_time() - started
    started = time.process_time()
    final = shrink(plan, events, verdict, budget_seconds=budget)
    new_seconds = time.process_time() - started
    replays, how = shows_violation(schedule_of(final.plan, final.events, verdict, {"tool": "benchmarks/shrinking.py"}))
    ratio = round(final.replayed / bfs_shortest, 2) if bfs_shortest else None
    return {"mutant": mutant, "path": path, "property": verdict, "raw": len(events), "old_delta_debugged": old.replayed,
            "delta_debugged": final.delta_debugged, "final": final.replayed, "prefix": len(final.events),
            "sync_views": final.plan.sync_views, "bfs_shortest": bfs_shortest, "ratio": ratio, "old_cpu_s": round(old_seconds, 2),
            "cpu_s": round(new_seconds, 2), "evaluations": final.evaluations, "replays": replays, "simplified": list(final.simplified)}


def twins_counterexample(mutant: str, views: int = 7):
    """The first counterexample of `hotswarm twins --views V --restrict forks --mutant M`, as a plan and its events."""
    from adversaries.twins import TwinsSpace, execute

    space = TwinsSpace(4, 1, 2, restrict="forks")
    for scenario in space.enumerate_classes(views):
        result = execute(space, scenario, mutant, 10)
        if result.safety is not None:
            found = execute(space, scenario, mutant, 10, keep_events=True)
            plan = Plan(space.scenario(scenario, mutant, 10), len(scenario), "sync", 10)
            confirmed = execute_plan(plan, script=[event_key(e) for e in found.events])
            return plan, confirmed, scenario
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--mutant", action="append", default=None, help="only these mutants (repeatable)")
    parser.add_argument("--budget", type=float, default=1000.0,
                        help="wall-clock seconds per shrink (default 1000: the evaluation budget binds, not the load)")
    parser.add_argument("--no-twins", action="store_true", help="skip the Twins path")
    parser.add_argument("--rules", help="rules outside the corpus (package.module:ATTR, imported from the working directory)")
    parser.add_argument("--bfs-shortest", type=int, default=None, help="with --rules: its BFS-shortest, for the ratio")
    args = parser.parse_args()
    if args.rules:
        sys.path.insert(0, ".")
    mutants = [args.rules] if args.rules else args.mutant or sorted(CORPUS)
    for mutant in mutants:
        bfs_shortest = CORPUS[mutant].trace_length if mutant in CORPUS else args.bfs_shortest
        start = time.monotonic()
        report = campaign(list(CAMPAIGNS), mutant, args.seed, runs=100_000, budget=300.0)
        if report.violation is None:
            emit(mutant=mutant, path="fuzz", found=False, seconds=round(time.monotonic() - start, 1))
            continue
        plan, result = reproduce(report.violation, mutant, args.seed)
        row = table_row(f"fuzz {report.violation['campaign']} run {report.violation['index']}", mutant, plan,
                        result.events, result.verdict, args.budget, bfs_shortest)
        emit(**row)
    if not args.no_twins and "commit-no-consecutive-check" in mutants:
        found = twins_counterexample("commit-no-consecutive-check")
        if found is not None:
            plan, confirmed, scenario = found
            row = table_row(f"twins {'.'.join(map(str, scenario))}", "commit-no-consecutive-check", plan,
                            confirmed.events, confirmed.verdict, args.budget, CORPUS["commit-no-consecutive-check"].trace_length)
            emit(**row)


if __name__ == "__main__":
    main()
