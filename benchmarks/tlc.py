"""TLC beside our engine on two-phase commit: distinct states, states/s and peak memory, same model, same cores, one run.

Run: python benchmarks/tlc.py [--rms 3 4 5 6 7] [--quick]. For each number of resource managers,
four runs, each a child process pinned to its cores: TLC with 1 worker on one core, our engine on
the plain model (examples/two_phase_commit.py) and on the packed one
(examples/two_phase_commit_packed.py) on that same core, and TLC with 2 workers on two cores.
TLC checks examples/tla/TwoPhase.tla, whose states are the Python model's one for one.

One JSON line per run: engine, workers, resource_managers, distinct_states, generated_states
(TLC's count: the initial states plus every successor computed, duplicates included), seconds
(the search alone: TLC from "Computing initial states" to its verdict, ours the `check` call),
wall_seconds (the whole child process: JVM or interpreter start and parsing included),
cpu_seconds and peak_rss_mb (the whole child's, from wait4), search_cpu_seconds (ours: the
`check` call's process time; TLC: its cpu_seconds less those of a 1-resource-manager run, JVM
start and parsing, measured first), states_per_second (distinct over seconds),
states_per_cpu_second (distinct over search_cpu_seconds) and the load average then: on a shared
machine the wall clock says little, CPU seconds more. Then per size and engine of ours a
comparison line with the ratios ours/TLC against both TLC runs (the baselines, measured in this
same run). The benchmark
stops with exit 1 if any two engines disagree on the distinct states; each comparison line says
`distinct_states_equal`, and the last line says it held for every size.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# benchmarks/ on the path would shadow packages of the same name; examples/ lives at the root
sys.path[:] = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from examples.tla.tlc import TLCRun, run_tlc  # noqa: E402

MODELS = {"ours-plain": ("examples.two_phase_commit", "TwoPhaseCommit"),
          "ours-packed": ("examples.two_phase_commit_packed", "PackedTwoPhaseCommit")}


def child(engine: str, resource_managers: int) -> None:
    """In the child process: check one model and print its counts and search time."""
    import importlib

    from model_check.engine import check

    module, name = MODELS[engine]
    model = getattr(importlib.import_module(module), name)(resource_managers)
    cpu = time.process_time()
    result = check(model)
    cpu = time.process_time() - cpu
    print(json.dumps({"distinct_states": result.distinct_states, "transitions": result.transitions,
                      "initial_states": len(list(model.initial_states())), "seconds": result.seconds, "search_cpu_seconds": cpu,
                      "ok": result.ok, "complete": result.complete}))


def run_ours(engine: str, resource_managers: int, cpus: set[int]) -> dict:
    started = time.perf_counter()
    process = subprocess.Popen([sys.executable, __file__, "--child", engine, str(resource_managers)], stdout=subprocess.PIPE,
                               text=True, cwd=ROOT, preexec_fn=lambda: os.sched_setaffinity(0, cpus))
    output = process.stdout.read()
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - started
    process.stdout.close()
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode != 0:
        raise SystemExit(f"{engine} with {resource_managers} resource managers failed (exit {process.returncode})")
    found = json.loads(output)
    cpu = usage.ru_utime + usage.ru_stime
    return line(engine, 1, resource_managers, found["distinct_states"], found["transitions"] + found["initial_states"],
                found["seconds"], wall, cpu, found["search_cpu_seconds"], usage.ru_maxrss / 1024, cpus,
                verdict="ok" if found["ok"] and found["complete"] else "not ok")


def tlc_line(run: TLCRun, cpus: set[int], startup_cpu: float) -> dict:
    """`startup_cpu`: the CPU seconds of TLC on one resource manager (12 states) with as many
    workers, in this run: what starting the JVM and parsing cost, taken off to estimate the search's."""
    return line("tlc", run.workers, run.resource_managers, run.distinct_states, run.generated_states, run.search_seconds,
                run.wall_seconds, run.cpu_seconds, max(run.cpu_seconds - startup_cpu, 0.0), run.peak_rss_mb, cpus,
                verdict=run.verdict, tlc_version=run.version, depth=run.depth, startup_cpu_seconds=round(startup_cpu, 3))


def line(engine, workers, resource_managers, distinct, generated, seconds, wall, cpu, search_cpu, rss, cpus, **extra) -> dict:
    return {"engine": engine, "workers": workers, "resource_managers": resource_managers, "distinct_states": distinct,
            "generated_states": generated, "seconds": round(seconds, 3), "wall_seconds": round(wall, 3),
            "cpu_seconds": round(cpu, 3), "search_cpu_seconds": round(search_cpu, 3),
            "states_per_second": round(distinct / seconds) if seconds else None,
            "states_per_cpu_second": round(distinct / search_cpu) if search_cpu else None, "peak_rss_mb": round(rss, 1),
            "cpus": sorted(cpus), "load_average": round(os.getloadavg()[0], 2), **extra}


def ratio(ours, theirs):
    return round(ours / theirs, 2) if ours and theirs else None


def comparison(ours: dict, baselines: list[dict]) -> dict:
    """ours/TLC per baseline: states/s, states per CPU-second, and peak memory."""
    compared = {"comparison": f"{ours['engine']} / tlc", "resource_managers": ours["resource_managers"],
                "distinct_states": ours["distinct_states"],
                "distinct_states_equal": all(b["distinct_states"] == ours["distinct_states"] for b in baselines),
                "generated_states_equal": all(b["generated_states"] == ours["generated_states"] for b in baselines)}
    for base in baselines:
        key = f"tlc_{base['workers']}_worker{'s' if base['workers'] > 1 else ''}"
        compared[key] = {k: base[k] for k in ("states_per_second", "states_per_cpu_second", "peak_rss_mb", "cpus")}
        compared[f"states_per_second_ratio_vs_{key}"] = ratio(ours["states_per_second"], base["states_per_second"])
        compared[f"states_per_cpu_second_ratio_vs_{key}"] = ratio(ours["states_per_cpu_second"], base["states_per_cpu_second"])
        compared[f"memory_ratio_vs_{key}"] = ratio(ours["peak_rss_mb"], base["peak_rss_mb"])
    return compared


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rms", type=int, nargs="+", default=[3, 4, 5, 6, 7], help="numbers of resource managers")
    parser.add_argument("--quick", action="store_true", help="3, 4 and 5 resource managers only (under a minute)")
    parser.add_argument("--child", nargs=2, metavar=("ENGINE", "RMS"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], int(args.child[1]))
        return
    available = sorted(os.sched_getaffinity(0))
    one_core, two_cores = {available[0]}, set(available[:2])
    startup = {1: run_tlc(1, workers=1, cpus=one_core).cpu_seconds}
    if len(two_cores) == 2:
        startup[2] = run_tlc(1, workers=2, cpus=two_cores).cpu_seconds
    print(json.dumps({"tlc_startup_cpu_seconds": {workers: round(cpu, 3) for workers, cpu in startup.items()},
                      "note": "TLC on 1 resource manager: JVM start and parsing"}), flush=True)
    for resource_managers in [3, 4, 5] if args.quick else args.rms:
        tlc_one = tlc_line(run_tlc(resource_managers, workers=1, cpus=one_core), one_core, startup[1])
        print(json.dumps(tlc_one), flush=True)
        ours = []
        for engine in MODELS:
            ours.append(run_ours(engine, resource_managers, one_core))
            print(json.dumps(ours[-1]), flush=True)
        baselines = [tlc_one]
        if len(two_cores) == 2:
            baselines.append(tlc_line(run_tlc(resource_managers, workers=2, cpus=two_cores), two_cores, startup[2]))
            print(json.dumps(baselines[-1]), flush=True)
        for mine in ours:
            compared = comparison(mine, baselines)
            print(json.dumps(compared), flush=True)
            if not compared["distinct_states_equal"]:
                raise SystemExit(f"distinct states differ at {resource_managers} resource managers: "
                                 f"{mine['engine']} {mine['distinct_states']}, TLC {[b['distinct_states'] for b in baselines]}")
    print(json.dumps({"summary": "distinct states equal for TLC and our engine at every size",
                      "resource_managers": [3, 4, 5] if args.quick else args.rms}), flush=True)


if __name__ == "__main__":
    main()
