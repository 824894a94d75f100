"""Speed-up of the Dask executors over the serial one, per kind of work, printed as JSON lines.

For trials, a fuzz campaign, a Twins shard set and a model check: seconds (best of --repeat)
serially, then on a LocalCluster of 1 and of 2 single-threaded worker processes (cluster
start-up excluded, reported separately), the speed-up over serial, and whether the results are
identical; then the overhead per task of a no-op map. Wall-clock speed-ups mean little when other
work holds the cores, so each line also gives the CPU seconds spent (this process plus the
workers) and `cpu_efficiency`, serial CPU over distributed CPU: with N idle cores, expect a
speed-up of about N times that. The load average is printed too.
Usage: python benchmarks/scale.py [--quick] [--workers 1,2] [--repeat R]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

# this directory holds benchmarks/adversaries.py, which would shadow the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from infrastructure.executors import DaskExecutor, SerialExecutor  # noqa: E402


def _noop(task):
    return task


def _twins_shard(task: tuple) -> list[dict]:
    from adversaries.twins import TwinsSpace, execute

    n, twins, partitions, views, sync_views, shard = task
    space = TwinsSpace(n, twins, partitions)
    return [execute(space, scenario, "hotstuff", sync_views).to_json() for scenario in space.scenarios(views, True, shard)]


def _trial_row(spec) -> dict:
    from swarm.trial import run_trial

    return run_trial(spec).row()


def workloads(quick: bool) -> dict:
    """kind -> (size description, function(executor) -> comparable result)."""
    from adversaries.fuzz import campaign
    from adversaries.scenario import Scenario
    from model_check.distributed import distributed_check
    from model_check.engine import check
    from model_check.hotstuff import Bounds, HotStuffModel
    from swarm.campaign import trial_specs
    from swarm.trial import TrialSpec

    grid = 10 if quick else 16
    specs = trial_specs(TrialSpec(width=grid, height=grid), 2 if quick else 4, ["open", "obstacles"], ["A", "B"], seed=3)
    runs = 48 if quick else 200
    shards = [(4, 1, 2, 2, 4, (i, 16)) for i in range(16)]
    bounds = Bounds(max_view=2, max_in_flight=4 if quick else 5)
    model = HotStuffModel(Scenario.make(n=4), bounds)

    def fuzz(executor):
        report = campaign(["walk", "byzzfuzz"], "hotstuff", seed=5, runs=runs, batch=4, executor=executor)
        return report.runs, report.steps, report.undecided, report.violation

    def model_check(executor):
        result = check(model) if isinstance(executor, SerialExecutor) else distributed_check(model, executor)
        return result.distinct_states, result.transitions, result.ok, result.complete

    return {
        "trials": (f"{len(specs)} trials, {grid}x{grid}", lambda executor: list(executor.map(_trial_row, specs))),
        "fuzz": (f"{runs} runs in batches of 4", fuzz),
        "twins": ("n=4, 1 twin, 2 views, 16 shards", lambda executor: list(executor.map(_twins_shard, shards))),
        "model_check": (f"HotStuff n=4, max_view=2, max_in_flight={bounds.max_in_flight}", model_check),
    }


def timed(function, *args):
    start = time.perf_counter()
    value = function(*args)
    return time.perf_counter() - start, value


def _cpu() -> float:
    return time.process_time()


def measured(run, executor, repeat: int) -> tuple[float, float, object]:
    """(best wall seconds, CPU seconds of that run here and on the workers, result)."""
    best = None
    for _ in range(repeat):
        workers_before = executor.client.run(_cpu) if isinstance(executor, DaskExecutor) else {}
        cpu_before = time.process_time()
        seconds, value = timed(run, executor)
        cpu = time.process_time() - cpu_before
        if workers_before:
            workers_after = executor.client.run(_cpu)
            cpu += sum(workers_after[w] - workers_before[w] for w in workers_before if w in workers_after)
        if best is None or seconds < best[0]:
            best = (seconds, cpu, value)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="smaller workloads (a smoke run)")
    parser.add_argument("--workers", default="1,2", help="Dask LocalCluster sizes to compare (default 1,2)")
    parser.add_argument("--noop-tasks", type=int, default=400, help="tasks in the overhead measurement (default 400)")
    parser.add_argument("--repeat", type=int, default=2, help="runs per measurement, the fastest is kept (default 2)")
    args = parser.parse_args()
    sizes = [int(x) for x in args.workers.split(",")]
    work = workloads(args.quick)

    serial: dict = {}
    for kind, (size, run) in work.items():
        seconds, cpu, value = measured(run, SerialExecutor(), args.repeat)
        serial[kind] = (seconds, cpu, value)
        print(json.dumps({"bench": kind, "size": size, "executor": "serial", "seconds": round(seconds, 3), "speedup": 1.0,
                          "cpu_seconds": round(cpu, 3), "load": round(os.getloadavg()[0], 2)}), flush=True)
    noop_serial, _ = timed(lambda: list(SerialExecutor().map(_noop, range(args.noop_tasks))))

    for workers in sizes:
        started, executor = timed(DaskExecutor.local, workers)
        with executor:
            print(json.dumps({"bench": "cluster_start", "executor": f"dask-{workers}", "seconds": round(started, 3)}), flush=True)
            for kind, (size, run) in work.items():
                seconds, cpu, value = measured(run, executor, args.repeat)
                base, base_cpu, expected = serial[kind]
                print(json.dumps({"bench": kind, "size": size, "executor": f"dask-{workers}", "seconds": round(seconds, 3),
                                  "speedup": round(base / seconds, 2), "cpu_seconds": round(cpu, 3),
                                  "cpu_efficiency": round(base_cpu / cpu, 2), "identical": value == expected,
                                  "load": round(os.getloadavg()[0], 2)}), flush=True)
            for chunksize in (1, None):
                seconds, values = timed(lambda e=executor, c=chunksize: list(e.map(_noop, range(args.noop_tasks), chunksize=c)))
                assert values == list(range(args.noop_tasks))
                print(json.dumps({"bench": "overhead", "executor": f"dask-{workers}", "tasks": args.noop_tasks,
                                  "chunksize": chunksize or "auto", "seconds": round(seconds, 3),
                                  "ms_per_task": round(1000 * (seconds - noop_serial) / args.noop_tasks, 3)}), flush=True)


if __name__ == "__main__":
    main()
