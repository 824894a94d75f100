"""Swarm throughput as JSON lines: the consensus engine alone, trials/s per situation, and the
replication's CPU and wall time against a baseline revision measured in the same run.

Usage: python benchmarks/swarm.py [--trials T] [--jobs J] [--baseline REV ...] [--repeat R] [--no-cli]
                                  [--skip-replication]

The replication lines: the paper's A/B/C replication (2 environments x 3 situations x 30 trials,
seed 0: 180 trials) run by each `--baseline` (default: the commit before the speed-up; exported
with `git archive` into a temporary folder) and by the working tree, each in its own Python process
(`python -c`, from that tree), alternately `--repeat` times, so all see the same machine and load.
Each line gives the wall time, the CPU seconds of the process and its pool workers, the load
average, and a digest of every trial's result row (less the `rules` field, newer than the baseline)
and of the summary table: `identical` says whether the working tree reproduced the baseline's
figures byte for byte. Then (unless --no-cli) the same replication as a user runs it, `hotswarm
trials --situations A,B,C` into a temporary folder, by each tree in turn: wall and CPU of the whole
command (start-up, imports, pool, trials, results and the figure). A last line runs the default
replication of today (A, A-f, B, C: 240 trials) on the working tree alone.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import resource
import subprocess
import sys
import tarfile
import tempfile
import time

# This file is named like the package it measures: drop its own directory from the import path.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]
ROOT = os.path.dirname(_HERE)
BEFORE_SPEEDUP = "705f8a0"  # main when the replication was made faster (issue 17): the figures it must reproduce
CLI = "import sys; from hotswarm.cli import main; sys.exit(main())"  # `hotswarm`, from the tree on PYTHONPATH

from swarm.campaign import run_trials, trial_specs  # noqa: E402
from swarm.consensus import ConsensusEngine, swarm_scenario  # noqa: E402
from swarm.trial import TrialSpec  # noqa: E402

# Run inside the measured tree's own process: the replication, then its figures as one JSON line.
# It uses only what both the baseline and the working tree have (trial_specs, run_trials, summarize, format_table).
REPLICATION = """
import hashlib, json, sys, time
import swarm
from swarm.campaign import format_table, run_trials, summarize, trial_specs
from swarm.trial import TrialSpec
situations, jobs = sys.argv[1].split(","), (int(sys.argv[2]) if sys.argv[2] != "auto" else None)
started = time.perf_counter()
results = run_trials(trial_specs(TrialSpec(), 30, ("open", "obstacles"), situations, 0), jobs)
wall = time.perf_counter() - started
# Each row without its "rules" field, which rows gained after the baseline (there: "hotstuff" in every row).
rows = json.dumps([{k: v for k, v in r.row().items() if k != "rules"} for r in results], sort_keys=True).encode()
print(json.dumps({"trials": len(results), "inner_wall_seconds": round(wall, 2), "swarm": swarm.__file__,
                  "rows_sha256": hashlib.sha256(rows).hexdigest()[:16],
                  "table_sha256": hashlib.sha256(format_table(summarize(results)).encode()).hexdigest()[:16],
                  "consensus_steps": sum(r.consensus_steps for r in results)}))
"""


def per_situation(trials: int, exploration: str) -> None:
    for situation in ("A", "A-f", "B", "C"):
        specs = trial_specs(TrialSpec(exploration=exploration), trials, ("open", "obstacles"), (situation,), 0)
        started = time.process_time()
        results = run_trials(specs, jobs=1)
        seconds = time.process_time() - started
        steps = sum(r.consensus_steps for r in results)
        rounds = sum(r.rounds for r in results)
        print(json.dumps({
            "benchmark": "swarm-trials", "situation": situation, "exploration": exploration, "jobs": 1,
            "trials": len(results), "cpu_seconds": round(seconds, 3), "trials_per_s": round(len(results) / seconds, 2),
            "rounds_per_s": round(rounds / seconds, 1), "consensus_steps": steps,
            "consensus_steps_per_s": round(steps / seconds, 1) if steps else None,
        }), flush=True)


def engine_only(rounds: int = 300) -> None:
    """The consensus drive alone: 4 observations a round, one view a round, live monitors on."""
    engine = ConsensusEngine(swarm_scenario(4, 1, {}))
    started = time.perf_counter()
    for round_ in range(1, rounds + 1):
        for agent in range(4):
            engine.submit(f"{round_}|{agent}|0,0|0|0|0,0,0")
        engine.run_round([0, 0, 0, 0])
    seconds = time.perf_counter() - started
    print(json.dumps({
        "benchmark": "consensus-engine", "rounds": rounds, "steps": engine.steps, "seconds": round(seconds, 3),
        "consensus_steps_per_s": round(engine.steps / seconds, 1), "us_per_step": round(seconds / engine.steps * 1e6, 1),
        "steps_per_round": round(engine.steps / rounds, 2),
    }), flush=True)


def export_revision(revision: str, into: str) -> str:
    """The files of `revision` (git archive) unpacked into `into`; returns the commit measured."""
    commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", revision], check=True, capture_output=True,
                            text=True).stdout.strip()
    archive = subprocess.run(["git", "-C", ROOT, "archive", "--format=tar", commit], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(into, filter="data")
    return commit


def measure_tree(tree: str, situations: str, jobs: int | None) -> dict:
    """The replication run by the code in `tree`, in a fresh process: wall, CPU (with its workers), its figures."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", REPLICATION, situations, "auto" if jobs is None else str(jobs)], cwd=tree,
                          env={**os.environ, "PYTHONPATH": tree}, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    if not os.path.samefile(os.path.dirname(os.path.dirname(figures.pop("swarm"))), tree):
        raise SystemExit(f"the run from {tree} imported another swarm package: the comparison would be void")
    return {"wall_seconds": round(wall, 2), "cpu_seconds": round(cpu, 2), "load_average_1min": round(os.getloadavg()[0], 2),
            **figures}


def measure_cli(tree: str, jobs: int | None) -> dict:
    """`hotswarm trials --situations A,B,C` run by the code in `tree`, in a fresh process, into a
    temporary folder: wall and CPU (with its pool workers) of the whole command."""
    with tempfile.TemporaryDirectory(prefix="swarm-cli-") as out:
        command = [sys.executable, "-c", CLI, "trials", "--situations", "A,B,C", "--out", os.path.join(out, "trials")]
        if jobs is not None:
            command += ["--jobs", str(jobs)]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        subprocess.run(command, cwd=tree, env={**os.environ, "PYTHONPATH": tree}, check=True, capture_output=True, text=True)
        wall = time.perf_counter() - started
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_seconds": round(wall, 2), "cpu_seconds": round(cpu, 2), "load_average_1min": round(os.getloadavg()[0], 2)}


def _speedups(baseline: dict, tree: dict) -> dict:
    return {"speedup_wall": round(baseline["wall_seconds"] / tree["wall_seconds"], 2),
            "speedup_cpu": round(baseline["cpu_seconds"] / tree["cpu_seconds"], 2)}


def replication(jobs: int | None, baselines: list[str], repeat: int, cli: bool) -> None:
    line = {"benchmark": "replication-ABC", "situations": "A,B,C", "jobs": jobs or "one per core", "cores": os.cpu_count(),
            "python": platform.python_version()}
    with contextlib.ExitStack() as folders:
        trees = {}  # label -> folder, the baselines first
        for baseline in baselines:
            folder = folders.enter_context(tempfile.TemporaryDirectory(prefix="swarm-baseline-"))
            trees[f"baseline {baseline} ({export_revision(baseline, folder)})"] = folder
        trees["working tree"] = ROOT
        for attempt in range(repeat):
            measured = {}
            for label, tree in trees.items():
                measured[label] = measure_tree(tree, "A,B,C", jobs)
                extra = {}
                if label == "working tree":
                    for other, figures in measured.items():
                        if other != label:
                            same = all(figures[k] == measured[label][k] for k in ("rows_sha256", "table_sha256"))
                            extra[other.split(" (")[0].removeprefix("baseline ")] = {"identical": same,
                                                                                   **_speedups(figures, measured[label])}
                print(json.dumps(line | {"code": label, "attempt": attempt} | measured[label] | extra), flush=True)
            if cli:
                timed = {}
                for label, tree in trees.items():
                    timed[label] = measure_cli(tree, jobs)
                    extra = {} if label != "working tree" else {
                        other.split(" (")[0].removeprefix("baseline "): _speedups(figures, timed[label])
                        for other, figures in timed.items() if other != label}
                    print(json.dumps({"benchmark": "replication-ABC-cli", "command": "hotswarm trials --situations A,B,C",
                                      "code": label, "attempt": attempt} | timed[label] | extra), flush=True)
    print(json.dumps({"benchmark": "replication-default", "situations": "A,A-f,B,C", "jobs": jobs or "one per core",
                      "code": "working tree"} | measure_tree(ROOT, "A,A-f,B,C", jobs)), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10, help="trials per environment for the per-situation figures")
    parser.add_argument("--jobs", type=int, default=None, help="workers for the replication (default: one per core)")
    parser.add_argument("--baseline", nargs="*", default=[BEFORE_SPEEDUP], metavar="REV",
                        help=f"git revisions to measure the replication against in the same run (default {BEFORE_SPEEDUP}, "
                             "the code before the replication's speed-up; none given: no baseline)")
    parser.add_argument("--repeat", type=int, default=1, help="baseline/working-tree rounds to run, alternately (default 1)")
    parser.add_argument("--no-cli", dest="cli", action="store_false", help="leave out the `hotswarm trials` runs")
    parser.add_argument("--skip-replication", action="store_true")
    args = parser.parse_args()
    engine_only()
    per_situation(args.trials, "random")
    if not args.skip_replication:
        replication(args.jobs, [b for b in args.baseline if b], args.repeat, args.cli)


if __name__ == "__main__":
    main()
