"""Shrinking benchmark: the shrink table, as JSON lines (one per counterexample), never asserts.

    python benchmarks/shrinking.py [--seed S] [--mutant NAME ...] [--budget SECONDS] [--no-twins]

For every corpus mutant: the raw counterexample `hotswarm fuzz --seed S --mutant NAME` finds (its
own campaign, every kind), its length after delta debugging alone, after the breadth-first search
too (the final `adversaries.fuzz.shrink`), the model checker's BFS-shortest (model_check/corpus.py),
the final/BFS-shortest ratio, and how far the breadth-first search over the delta-debugged
schedule's events went (states, liveness judgements, whether it covered everything below the
delta-debugged length, i.e. no shorter schedule over those events exists); for commit-no-consecutive-check also the Twins path (the first
counterexample of `hotswarm twins --views 7 --restrict forks`). Each final schedule is checked to
replay (`shows_violation`). Note that a fuzz counterexample's length counts the synchronous
continuation that decides a liveness verdict, and its scenario is the fuzz's, not the checker's.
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
    _live,
    campaign,
    execute_plan,
    reproduce,
    schedule_of,
    shows_violation,
    shrink,
)
from adversaries.shrinking import Search, shortest_schedule  # noqa: E402
from hotstuff_spec.system import event_key  # noqa: E402
from model_check.corpus import CORPUS  # noqa: E402


def emit(**figures) -> None:
    print(json.dumps(figures), flush=True)


def closure_search(plan: Plan, schedule: list, verdict: str) -> Search:
    """The breadth-first search `shrink` runs after delta debugging, on its own (for its figures)."""
    model = plan.scenario.model()

    def judge(keys: list) -> list | None:
        result = execute_plan(plan, script=keys, model=model)
        return [event_key(e) for e in result.events] if result.verdict == verdict else None

    return shortest_schedule(model, schedule, verdict, judge, lambda state: _live(model, state, plan.adversarial_views, plan.progress),
                             liveness=verdict == LIVENESS)


def scenario_shortest(plan: Plan, verdict: str, max_view: int, max_states: int) -> dict:
    """The model checker's BFS on the fuzz plan's own scenario (safety only): how short a
    counterexample this scenario allows at all, or the depth below which it has none."""
    from model_check.hotstuff import Bounds, check_hotstuff

    report = check_hotstuff(plan.scenario, Bounds(max_view=max_view, max_states=max_states))
    found = report.violation
    return {"scenario_violation": getattr(found.property, "name", str(found.property)) if found else None,
            "scenario_shortest": len(report.schedule.events) if report.schedule is not None else None,
            "scenario_states": report.result.distinct_states, "scenario_depth": report.result.max_depth,
            "scenario_complete": report.result.complete}


def judged_prefix(plan: Plan, events: list, verdict: str) -> int:
    """The fewest leading events of a liveness counterexample after which the synchronous
    continuation alone still stalls: the rest is what the bounded-liveness judgement itself runs."""
    keys = [event_key(e) for e in events]
    model = plan.scenario.model()
    for length in range(len(keys) + 1):
        if execute_plan(plan, script=keys[:length], model=model).verdict == verdict:
            return length
    return len(keys)


def table_row(path: str, mutant: str, plan: Plan, events: list, verdict: str, budget: float, bfs_shortest: int | None) -> dict:
    delta_debugged = shrink(plan, events, verdict, budget_seconds=budget, max_states=0, max_judgements=0)
    final = shrink(plan, events, verdict, budget_seconds=budget)
    search = closure_search(plan, delta_debugged.events, verdict)
    replays = shows_violation(schedule_of(plan, final.events, verdict, {"tool": "benchmarks/shrinking.py"}))[0]
    ratio = round(len(final.events) / bfs_shortest, 2) if bfs_shortest else None
    prefix = {"judged_prefix": judged_prefix(plan, final.events, verdict)} if verdict == LIVENESS else {}
    return {"mutant": mutant, "path": path, "property": verdict, "raw": len(events),
            "delta_debugged": len(delta_debugged.events), "final": len(final.events), "bfs_shortest": bfs_shortest,
            "ratio": ratio, "shrink_seconds": round(final.seconds, 2), "replays": replays,
            "closure_states": search.states, "closure_judgements": search.judgements, "closure_complete": search.complete,
            **prefix}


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
    parser.add_argument("--budget", type=float, default=60.0, help="seconds per shrink (default 60)")
    parser.add_argument("--no-twins", action="store_true", help="skip the Twins path")
    parser.add_argument("--scenario-shortest", type=int, default=0, metavar="STATES",
                        help="also run the model checker's BFS (at most STATES states, views <= --max-view) on each "
                             "safety counterexample's own fuzz scenario (slow)")
    parser.add_argument("--max-view", type=int, default=4, help="view bound for --scenario-shortest (default 4)")
    args = parser.parse_args()
    mutants = args.mutant or sorted(CORPUS)
    for mutant in mutants:
        entry = CORPUS[mutant]
        start = time.monotonic()
        report = campaign(list(CAMPAIGNS), mutant, args.seed, runs=100_000, budget=300.0)
        if report.violation is None:
            emit(mutant=mutant, path="fuzz", found=False, seconds=round(time.monotonic() - start, 1))
            continue
        plan, result = reproduce(report.violation, mutant, args.seed)
        row = table_row(f"fuzz {report.violation['campaign']} run {report.violation['index']}", mutant, plan,
                        result.events, result.verdict, args.budget, entry.trace_length)
        if args.scenario_shortest and result.verdict != LIVENESS:
            row.update(scenario_shortest(plan, result.verdict, args.max_view, args.scenario_shortest))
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
