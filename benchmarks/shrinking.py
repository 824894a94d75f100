"""Shrinking benchmark: the shrink table, one JSON line per counterexample, never asserts.

    python benchmarks/shrinking.py [--seed S] [--mutant NAME ...] [--budget SECONDS] [--no-twins]
    python benchmarks/shrinking.py --rules package.module:ATTR [--bfs-shortest N]   (a mutant outside the corpus)
    python benchmarks/shrinking.py --mutant NAME --like-with-like [--bfs-states N]   (the BFS columns for the same property)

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

The shrinker keeps the shortest schedule that violates any safety property the run checks (the
saved file records which: `property`, beside the run's `raw_property`), while the corpus's
BFS-shortest is for the property its own search reports first (`bfs_property`). With
`--like-with-like` a row also measures like with like, by the model checker's BFS for the shrunk
schedule's property alone: on the corpus scenario and bounds (`bfs_same_property`, when it differs
from `bfs_property`; else the pinned length; views raised by one, at most twice, while a complete
search finds none), and on the shrinker's own simplified scenario, with
views bounded by the last view the shrunk schedule reaches (`bfs_simplified`). Each of these
searches stops at `--bfs-states` states (default 2,000,000): an incomplete one reports no length,
and its `*_search` record says how far it got (a search that finds nothing below depth d is a
lower bound: no counterexample shorter than d).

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
    LIVENESS,
    Plan,
    _views_reached,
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


def table_row(path: str, mutant: str, plan: Plan, events: list, verdict: str, budget: float, bfs_shortest: int | None,
              like_with_like: bool = False, bfs_states: int = 2_000_000) -> dict:
    started = time.process_time()
    old = shrink(plan, events, verdict, budget_seconds=budget, max_states=0, simplify=False)
    old_seconds = time.process_time() - started
    started = time.process_time()
    final = shrink(plan, events, verdict, budget_seconds=budget)
    new_seconds = time.process_time() - started
    schedule = schedule_of(final.plan, final.events, final.verdict, {"tool": "benchmarks/shrinking.py"})
    replays, how = shows_violation(schedule)
    ratio = round(final.replayed / bfs_shortest, 2) if bfs_shortest else None
    row = {"mutant": mutant, "path": path, "raw_property": verdict, "property": final.verdict, "raw": len(events),
           "old_delta_debugged": old.replayed, "delta_debugged": final.delta_debugged, "final": final.replayed,
           "prefix": len(final.events), "sync_views": final.plan.sync_views, "bfs_shortest": bfs_shortest,
           "bfs_property": CORPUS[mutant].caught_by if mutant in CORPUS else None, "ratio": ratio,
           "old_cpu_s": round(old_seconds, 2), "cpu_s": round(new_seconds, 2), "evaluations": final.evaluations,
           "replays": replays, "simplified": list(final.simplified)}
    if like_with_like and final.verdict != LIVENESS:
        row |= like_with_like_columns(mutant, final, bfs_states)
    return row


def bfs_for(scenario, bounds, prop: str, por: bool = False) -> dict:
    """The model checker's BFS for one safety property alone: its shortest counterexample's length
    (None if there is none within the bounds, or the search stopped first) and how far it got."""
    from hotstuff_spec.properties import SAFETY
    from model_check.checking import check_hotstuff

    started = time.process_time()
    report = check_hotstuff(scenario, bounds, properties=[p for p in SAFETY if p.name == prop], por=por)
    result = report.result
    found = report.violation is not None and report.violation.property.name == prop
    return {"length": len(report.schedule.events) if found and report.schedule is not None else None,
            "states": result.distinct_states, "depth": result.max_depth, "max_view": bounds.max_view,
            "complete": result.complete or found, "stopped": None if found else result.stopped,
            "cpu_s": round(time.process_time() - started, 1)}


def like_with_like_columns(mutant: str, final, bfs_states: int) -> dict:
    """BFS-shortest for the shrunk schedule's own property: on the corpus scenario (the pinned
    length when the corpus's search reports that property first) and on the simplified scenario."""
    from dataclasses import replace as replaced

    from model_check.hotstuff import Bounds

    columns = {}
    entry = CORPUS.get(mutant)
    if entry is not None and not entry.liveness:
        if entry.caught_by == final.verdict:
            columns["bfs_same_property"] = entry.trace_length
        else:
            # the corpus's view bound was chosen for its own property: raise it a view at a time
            # (at most two) while a complete search finds no violation of this one
            searches = []
            for extra in range(3):
                bounds = replaced(entry.bounds, max_view=entry.bounds.max_view + extra, max_states=bfs_states)
                searches.append(bfs_for(entry.scenario, bounds, final.verdict, entry.por))
                if searches[-1]["length"] is not None or not searches[-1]["complete"]:
                    break
            columns |= {"bfs_same_property": searches[-1]["length"], "bfs_same_property_search": searches}
    views = _views_reached(final.plan.scenario.model(), final.events)  # the shrunk schedule's own reach
    search = bfs_for(final.plan.scenario, Bounds(max_view=views, max_states=bfs_states), final.verdict)
    columns |= {"bfs_simplified": search["length"], "bfs_simplified_search": search}
    for name in ("bfs_same_property", "bfs_simplified"):
        if columns.get(name):
            columns[f"ratio_{name}"] = round(final.replayed / columns[name], 2)
    return columns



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
    parser.add_argument("--like-with-like", action="store_true",
                        help="also the model checker's BFS for the shrunk schedule's own property (corpus and simplified scenario)")
    parser.add_argument("--bfs-states", type=int, default=2_000_000, help="state budget of each --like-with-like search")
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
                        result.events, result.verdict, args.budget, bfs_shortest, args.like_with_like, args.bfs_states)
        emit(**row)
    if not args.no_twins and "commit-no-consecutive-check" in mutants:
        found = twins_counterexample("commit-no-consecutive-check")
        if found is not None:
            plan, confirmed, scenario = found
            row = table_row(f"twins {'.'.join(map(str, scenario))}", "commit-no-consecutive-check", plan,
                            confirmed.events, confirmed.verdict, args.budget, CORPUS["commit-no-consecutive-check"].trace_length,
                            args.like_with_like, args.bfs_states)
            emit(**row)


if __name__ == "__main__":
    main()
