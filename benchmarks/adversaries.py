"""Adversaries benchmark: prints JSON lines (one figure each), never asserts.

    python benchmarks/adversaries.py [--seconds S] [--jobs J]

- fuzz schedules/s per campaign kind (walk, byzzfuzz, twins) on the unmutated spec;
- Twins scenarios/s, n=4, one twin, two partitions, 8 views (sampled classes), on one core and
  with J worker processes, by `execute` from scratch and by the kernel (adversaries/twins_kernel.py);
  wall-clock and per CPU-second figures (the machine may be shared);
- Twins shared execution against execution from scratch, in the same process and interleaved
  (the machine may be shared): `TwinsExecutor` (the question trie, remembered node steps,
  incremental event choice) against `execute`, on uniform samples, samples biased toward forking
  twins, and classes enumerated in order below random 6-view prefixes, n=4, one twin, two
  partitions, 8 views; per CPU-second figures, their ratio, and whether every result was equal;
- Twins class enumeration rate without execution (V=4) and the Burnside count time (V=8).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adversaries.fuzz import FuzzTask, run_batch  # noqa: E402
from adversaries.twins import TwinsExecutor, TwinsSpace, execute  # noqa: E402
from adversaries.twins_kernel import KernelTwinsRunner  # noqa: E402
from infrastructure.executors import make_executor  # noqa: E402


def emit(**figures) -> None:
    print(json.dumps(figures), flush=True)


def _twins_chunk(task: tuple[str, int, int, int]) -> dict:
    executor, views, count, seed = task
    space = TwinsSpace(4, 1, 2)
    scenarios = list(space.sample(views, count, seed))
    cpu = time.process_time()
    if executor == "kernel":
        results = KernelTwinsRunner(space).run_all(scenarios)
    else:
        results = [execute(space, s) for s in scenarios]
    return {"scenarios": len(results), "cpu": time.process_time() - cpu, "steps": sum(r.steps for r in results),
            "unsafe": sum(r.safety is not None for r in results), "not_live": sum(not r.live for r in results)}


def _workload_chunks(workload: str, space: TwinsSpace, views: int):
    """Endless chunks of scenarios, each as `run_batch` would order it (lexicographically)."""
    import itertools
    import random

    rng = random.Random(2026)
    for seed in itertools.count():
        if workload == "uniform samples":
            yield sorted(space.sample(views, 64, seed))
        elif workload == "fork samples":
            yield sorted(space.sample_forks(views, 64, seed))
        else:
            prefix = space.canonical(tuple(rng.randrange(len(space.elements)) for _ in range(views - 2)))
            yield list(itertools.islice(space.enumerate_classes(views, prefix), 256))


def _shared_against_scratch(workload: str, seconds: float, views: int = 8) -> None:
    space = TwinsSpace(4, 1, 2)
    shared = TwinsExecutor(space, remember_steps=workload == "enumerated in order")  # as the CLI chooses
    cpu = {"scratch": 0.0, "shared": 0.0}
    scenarios = steps = 0
    identical = True
    wall = time.monotonic()
    for chunk in _workload_chunks(workload, space, views):
        # Both executors run every chunk, alternately, so that a changing load hits both alike.
        start = time.process_time()
        expected = [execute(space, s) for s in chunk]
        cpu["scratch"] += time.process_time() - start
        start = time.process_time()
        got = [shared.run(s) for s in chunk]
        cpu["shared"] += time.process_time() - start
        identical &= [r.to_json() for r in got] == [r.to_json() for r in expected]
        scenarios += len(chunk)
        steps += sum(r.steps for r in expected)
        if time.monotonic() - wall >= 2 * seconds:
            break
    emit(figure="twins_shared_execution", workload=workload, n=4, twins=1, partitions=2, views=views, scenarios=scenarios,
         steps_per_scenario=round(steps / scenarios, 1), resumed_step_fraction=round(shared.resumed_steps / steps, 3), reused_results=shared.reused_results,
         scratch_per_cpu_second=round(scenarios / cpu["scratch"], 1), shared_per_cpu_second=round(scenarios / cpu["shared"], 1),
         ratio=round(cpu["scratch"] / cpu["shared"], 2), cpu_seconds=round(cpu["scratch"] + cpu["shared"], 2),
         wall_seconds=round(time.monotonic() - wall, 2), identical_results=identical, load_average=os.getloadavg()[0])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=10.0, help="rough time per figure (default 10)")
    parser.add_argument("--jobs", type=int, default=len(os.sched_getaffinity(0)))
    args = parser.parse_args()

    for kind in ("walk", "byzzfuzz", "twins"):
        runs = steps = 0
        wall, cpu = time.monotonic(), time.process_time()
        index = 0
        while time.monotonic() - wall < args.seconds:
            result = run_batch(FuzzTask(kind, "hotstuff", 2026, index, 16))
            index += 16
            runs += result["runs"]
            steps += result["steps"]
            assert result["violation"] is None, result
        wall, cpu = time.monotonic() - wall, time.process_time() - cpu
        emit(figure="fuzz_schedules_per_second", campaign=kind, rules="hotstuff", runs=runs, steps=steps,
             wall_seconds=round(wall, 2), per_wall_second=round(runs / wall, 1), per_cpu_second=round(runs / cpu, 1))

    per_chunk = 100
    for executor in ("execute (from scratch)", "kernel"):
        for jobs in sorted({1, args.jobs}):
            wall = time.monotonic()
            done = []
            seed = 0
            while time.monotonic() - wall < args.seconds:
                batch = [(executor, 8, per_chunk, seed + i) for i in range(jobs)]
                seed += jobs
                done.extend(make_executor(jobs).map(_twins_chunk, batch))
            wall = time.monotonic() - wall
            scenarios = sum(d["scenarios"] for d in done)
            cpu = sum(d["cpu"] for d in done)
            emit(figure="twins_scenarios_per_second", executor=executor, sampler="uniform", n=4, twins=1,
                 partitions=2, views=8, jobs=jobs, scenarios=scenarios,
                 steps_per_scenario=round(sum(d["steps"] for d in done) / scenarios, 1), wall_seconds=round(wall, 2),
                 per_wall_second=round(scenarios / wall, 1), per_cpu_second=round(scenarios / cpu, 1),
                 unsafe=sum(d["unsafe"] for d in done), not_live=sum(d["not_live"] for d in done))

    for workload in ("uniform samples", "fork samples", "enumerated in order"):
        _shared_against_scratch(workload, args.seconds)

    space = TwinsSpace(4, 1, 2)
    wall = time.monotonic()
    count = sum(1 for _ in space.enumerate_classes(4))
    wall = time.monotonic() - wall
    emit(figure="twins_enumeration", views=4, classes=count, seconds=round(wall, 2), classes_per_second=round(count / wall))
    wall = time.monotonic()
    classes = space.count_classes(8)
    emit(figure="twins_burnside_count", views=8, classes=classes, raw=space.count_raw(8), seconds=round(time.monotonic() - wall, 4))
    emit(figure="load_average", one_minute=os.getloadavg()[0], cores=len(os.sched_getaffinity(0)))


if __name__ == "__main__":
    main()
