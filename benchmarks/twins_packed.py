"""Twins on the kernel and on packed stepping against the plain runners: prints JSON lines (one figure each), never asserts.

    python benchmarks/twins_packed.py [--seconds S] [--full-space [--stepping kernel|packed]]

n=4, one twin, two partitions. For each workload (uniform samples and samples biased toward
forking twins at 8 views, sorted in chunks of 512 as `hotswarm twins --sample` runs them; classes
enumerated in order at 4 views, below random 2-view prefixes), four runners take every chunk in
turn, in the same process, so that a changing load hits all alike:

- `execute`, each scenario from scratch: the baseline;
- `TwinsExecutor`, the question trie (remembering node steps only for enumeration, as the CLI
  chose before packed stepping);
- `PackedTwinsRunner.run_sorted`, packed stepping;
- `KernelTwinsRunner.run_all`, the HotStuff handlers on numbers (adversaries/twins_kernel.py).

Per CPU-second figures (the machine may be shared), their ratios, and whether every result was
equal. `--full-space` then runs all 1,502,936 classes of 4 views on the kernel (or `--stepping
packed`) in this one process and gives its CPU and wall time (minutes: a benchmark, not a test).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adversaries.twins import TwinsExecutor, TwinsSpace, execute  # noqa: E402
from adversaries.twins_kernel import KernelTwinsRunner  # noqa: E402
from model_check.twins_packed import PackedTwinsRunner  # noqa: E402

SPACE = TwinsSpace(4, 1, 2)


def emit(**figures) -> None:
    print(json.dumps(figures), flush=True)


def _chunks(workload: str):
    """Endless chunks of scenarios of the workload; (views, chunks)."""
    rng = random.Random(2026)
    for seed in itertools.count():
        if workload == "uniform samples":
            yield list(SPACE.sample(8, 512, seed))
        elif workload == "fork samples":
            yield list(SPACE.sample_forks(8, 512, seed))
        else:
            prefix = SPACE.canonical(tuple(rng.randrange(len(SPACE.elements)) for _ in range(2)))
            yield list(itertools.islice(SPACE.enumerate_classes(4, prefix), 512))


def compare(workload: str, seconds: float) -> None:
    trie = TwinsExecutor(SPACE, remember_steps=workload == "enumerated in order")
    packed = PackedTwinsRunner(SPACE)
    kernel = KernelTwinsRunner(SPACE)
    cpu = {"plain": 0.0, "trie": 0.0, "packed": 0.0, "kernel": 0.0}
    scenarios = steps = 0
    identical = True
    wall = time.monotonic()
    for chunk in _chunks(workload):
        start = time.process_time()
        expected = [execute(SPACE, s) for s in chunk]
        cpu["plain"] += time.process_time() - start
        start = time.process_time()
        by_trie = [trie.run(s) for s in sorted(chunk)]
        cpu["trie"] += time.process_time() - start
        start = time.process_time()
        by_packed = packed.run_sorted(chunk)
        cpu["packed"] += time.process_time() - start
        start = time.process_time()
        by_kernel = kernel.run_all(chunk)
        cpu["kernel"] += time.process_time() - start
        wanted = [r.to_json() for r in expected]
        identical &= [r.to_json() for r in by_packed] == wanted
        identical &= [r.to_json() for r in by_kernel] == wanted
        identical &= sorted(map(json.dumps, (r.to_json() for r in by_trie))) == sorted(map(json.dumps, wanted))
        scenarios += len(chunk)
        steps += sum(r.steps for r in expected)
        if sum(cpu.values()) >= 4 * seconds:
            break
    rate = {name: round(scenarios / spent, 1) for name, spent in cpu.items()}
    emit(figure="twins_packed_stepping", workload=workload, n=4, twins=1, partitions=2,
         views=8 if "samples" in workload else 4, scenarios=scenarios, steps_per_scenario=round(steps / scenarios, 1),
         plain_per_cpu_second=rate["plain"], trie_per_cpu_second=rate["trie"], packed_per_cpu_second=rate["packed"],
         kernel_per_cpu_second=rate["kernel"], kernel_over_plain=round(cpu["plain"] / cpu["kernel"], 2),
         kernel_over_best_other=round(min(cpu["trie"], cpu["packed"]) / cpu["kernel"], 2),
         packed_over_plain=round(cpu["plain"] / cpu["packed"], 2), packed_over_trie=round(cpu["trie"] / cpu["packed"], 2),
         spec_step_fraction=round(packed.misses / max(packed.executed_steps, 1), 3),
         resumed_step_fraction=round(packed.resumed_steps / steps, 3), reused_results=packed.reused_results,
         kernel_reruns=kernel.rerun + kernel.unexpected, identical_results=identical, cpu_seconds=round(sum(cpu.values()), 2),
         wall_seconds=round(time.monotonic() - wall, 2), load_average=os.getloadavg()[0])


def full_space(stepping: str, views: int = 4) -> None:
    runner = KernelTwinsRunner(SPACE) if stepping == "kernel" else PackedTwinsRunner(SPACE)
    run = runner.run_all if stepping == "kernel" else runner.run_sorted
    wall, cpu = time.monotonic(), time.process_time()
    scenarios = unsafe = not_live = 0
    chunk: list = []
    for scenario in itertools.chain(SPACE.enumerate_classes(views), [None]):
        if scenario is not None:
            chunk.append(scenario)
        if len(chunk) == 4096 or (scenario is None and chunk):
            for result in run(chunk):
                scenarios += 1
                unsafe += result.safety is not None
                not_live += not result.live
            chunk = []
    cpu, wall = time.process_time() - cpu, time.monotonic() - wall
    emit(figure="twins_full_space", stepping=stepping, n=4, twins=1, partitions=2, views=views, classes=scenarios,
         expected_classes=SPACE.count_classes(views), unsafe=unsafe, not_live=not_live, cpu_seconds=round(cpu, 1),
         wall_seconds=round(wall, 1), per_cpu_second=round(scenarios / cpu, 1),
         load_average=os.getloadavg()[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0, help="CPU seconds per runner and workload, roughly (default 10)")
    parser.add_argument("--full-space", action="store_true", help="also run every class of 4 views")
    parser.add_argument("--stepping", choices=("kernel", "packed"), default="kernel", help="the runner of --full-space (default kernel)")
    args = parser.parse_args()
    for workload in ("uniform samples", "fork samples", "enumerated in order"):
        compare(workload, args.seconds)
    if args.full_space:
        full_space(args.stepping)
    emit(figure="load_average", one_minute=os.getloadavg()[0], cores=len(os.sched_getaffinity(0)))


if __name__ == "__main__":
    main()
