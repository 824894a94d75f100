"""`--workers N` against one worker and against the serial engine, on the same model in one run: JSON lines.

Run: python benchmarks/parallel.py [--quick] [--repeat R] [--workers 1,2] [--dask]. Per model and
fingerprint mode, the serial engine in this process (`engine`) and the partitioned search with
each number of worker processes (`workers-N`) are interleaved R times; each line gives the best
wall seconds, and the CPU seconds of that run (this process plus its reaped workers), with the
speed-up over one worker (`baseline: workers-1`). The goal: `workers-2` at least 1.8 times
`workers-1` in wall time. On a shared machine wall time measures the others' load too, so the
line also gives `cpu_vs_baseline` (CPU seconds of the run over those of one worker: the price
of partitioning, about 1 when it costs nothing), the load average before the run, each worker
run's CPU seconds (the busiest worker's, all workers', the coordinator's: the lowest of the
repeats; a worker's counted from when its partition was built, start-up apart) and
`critical_path_speedup`, one worker's (worker + coordinator) CPU over N workers' (busiest
worker + coordinator): the speed-up on idle cores, start-up apart, if waiting at the level
barrier cost nothing, an estimate that the load does not move much. The workers are forked, as
`hotswarm model-check --workers N` forks them; their start is measured apart, forked and as fresh
interpreters (each importing numpy and the model: what a process with other threads running gets).

Before them, per fingerprint mode, `parallel-ceiling`: the serial engine alone in a process, then N
copies of it at once (the whole search each: nothing partitioned or exchanged). On independent
cores the copies take one's time; `ceiling_speedup` (N times one's wall over the copies') is the
most any N-way split can reach on this machine in that run, and `cpu_inflation` the extra CPU a
process takes while the others run (shared caches, memory bandwidth, or vCPUs that are siblings
on the host): the baseline that tells the partitioning's cost from the machine's.

With --dask, the same partitioned search on a Dask LocalCluster of N single-threaded workers
(`dask-N`, baseline `workers-N`: the goal is at least 0.8 times the local processes).

Models: examples/byzantine_voting.py n=4 f=1 (184,329 states; --quick: n=3 f=0, 10,639 states).

HotStuff (`--hotstuff NAME`, "none" to skip): `hotswarm check`'s search of a corpus scenario with
the shared numbering of model_check/packed_portable.py, `workers-N` against the one-process
engine (`engine`, what --workers 1 runs: the baseline), in --hotstuff-fingerprint mode (default
64), once each: wall and CPU seconds, the peak resident memory of this process and its workers
together (sampled every 0.2 s by a process of its own), the load average before, the successors
sent to another worker with their pickled bytes per state, each worker's CPU and the
coordinator's, and the critical path against the engine's CPU (`--hotstuff-max-states N` cuts
every search at N states). "no-lock-check" (the default, 1,538,394 states),
"commit-no-consecutive-check" (relab #249: 3,754,192 states, minutes; the goal is 3 minutes and
1 GB on 2 cores), "equivocator-sync-v3" (9,996 states, for --quick), "views-2" (`hotswarm check` with no
option: 232,658 states, no reduction).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# benchmarks/adversaries.py would shadow the adversaries package when this file runs as a script
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(ROOT))

from model_check.engine import check  # noqa: E402
from model_check.parallel import LocalProcesses, SearchSpec, check_parallel_ready, parallel_check  # noqa: E402
from model_check.user_models import load_model  # noqa: E402


def small_voting():
    """n = 3, f = 0: the --quick model (a zero-argument factory, so workers can import it)."""
    from examples.byzantine_voting import ByzantineVoting

    return ByzantineVoting(3, 0)


def hotstuff_arguments(name: str) -> tuple:
    """What check_hotstuff builds the model from: (scenario, bounds, properties, por, monotone)."""
    from adversaries.scenario import Scenario
    from hotstuff_spec.properties import SAFETY, SOME_BLOCK_COMMITTED
    from model_check.corpus import CORPUS
    from model_check.hotstuff import Bounds
    from model_check.por import REDUCTION_PREMISE, monotone_rules

    if name == "equivocator-sync-v3":
        scenario, bounds, por = Scenario.make(4, byzantine={1: "equivocating-leader"}, network={"timeouts": "never"}), Bounds(max_view=3), True
    elif name == "views-2":  # what `hotswarm check` runs with no option
        scenario, bounds, por = Scenario.make(4), Bounds(max_view=2), False
    else:
        scenario, bounds, por = CORPUS[name].scenario, CORPUS[name].bounds, CORPUS[name].por
    monotone = por and monotone_rules(scenario.model().rules)
    return scenario, bounds, tuple(SAFETY) + (SOME_BLOCK_COMMITTED,) + ((REDUCTION_PREMISE,) if monotone else ()), por, monotone


# the peak memory of process argv[1] and its descendants (but this one), sampled every 0.2 s until
# stdin closes; printed in MB. Proportional set sizes (a page k processes share counts 1/k in
# each), where the kernel gives them: forked workers share the parent's pages, and a sum of
# resident sizes would count those once per worker (#249's 2 workers read 2.2 GB that way here)
SAMPLER = """
import os, select, sys, psutil
watched, me, peak = psutil.Process(int(sys.argv[1])), os.getpid(), 0
def size(process):
    try:
        return process.memory_full_info().pss
    except (AttributeError, psutil.AccessDenied):
        return process.memory_info().rss
while not select.select([sys.stdin], [], [], 0.2)[0]:
    total = 0
    for process in [watched, *watched.children(recursive=True)]:
        if process.pid != me:
            try:
                total += size(process)
            except psutil.Error:
                pass
    peak = max(peak, total)
print(peak / 2**20)
"""


class PeakMemory:
    """The peak resident memory (MB) of this process and its children together, sampled by a
    process of its own: a thread here would keep the workers from being forked (as the CLI forks
    them), and this process is idle while they work anyway."""

    def __enter__(self):
        import subprocess

        self.sampler = subprocess.Popen([sys.executable, "-c", SAMPLER, str(os.getpid())], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, text=True)
        self.peak = 0.0
        return self

    def __exit__(self, *exc) -> None:
        output, _ = self.sampler.communicate("")
        self.peak = float(output or 0)


def hotstuff_lines(name: str, fingerprint: str, workers: list[int], max_states: int | None = None) -> None:
    """One line per search of the HotStuff scenario `name` (see the module docstring)."""
    from model_check.packed import PackedHotStuffModel
    from model_check.packed_portable import REFERENCE, SharedNumberingModel
    from model_check.por import dead_delivery_reduction

    arguments = hotstuff_arguments(name)
    scenario, bounds, properties, por, monotone = arguments

    def engine():
        model = PackedHotStuffModel(scenario, bounds, properties)
        reduction = dead_delivery_reduction(model, monotone=monotone) if por else None
        return check(model, max_depth=bounds.max_depth, max_states=max_states, reduction=reduction, fingerprint=fingerprint)

    chosen = {"engine": engine}
    for count in [w for w in workers if w > 1]:
        chosen[f"workers-{count}"] = lambda count=count: parallel_check(
            REFERENCE, count, model=SharedNumberingModel(*arguments), arguments=arguments, max_depth=bounds.max_depth,
            max_states=max_states, fingerprint=fingerprint, transport=ExchangeMeteredProcesses)
    base = None
    for how, run in chosen.items():
        load = os.getloadavg()[0]
        coordinator = own_cpu_seconds()
        with PeakMemory() as memory:
            wall, cpu, result = measured(run)
        coordinator = own_cpu_seconds() - coordinator
        line = {"benchmark": "parallel-hotstuff", "scenario": name, "fingerprint": fingerprint, "max_states": max_states, "search": how,
                "distinct_states": result.distinct_states, "transitions": result.transitions,
                "verdict": result.violations[0].property.name if result.violations else "ok",
                "trace_length": len(result.violations[0].trace) if result.violations else None,
                "wall_seconds": round(wall, 3), "cpu_seconds": round(cpu, 3), "peak_memory_mb": round(memory.peak),
                "load_average_before": round(load, 2)}
        if base is None:
            base = (wall, cpu, line)
        else:
            assert (line["distinct_states"], line["transitions"], line["verdict"], line["trace_length"]) == (
                base[2]["distinct_states"], base[2]["transitions"], base[2]["verdict"], base[2]["trace_length"]), line
            sent, sent_bytes = map(sum, zip(*ExchangeMeteredProcesses.exchanged))
            line.update(baseline="engine", speedup=round(base[0] / wall, 3), cpu_vs_baseline=round(cpu / base[1], 3),
                        exchanged_states=sent, bytes_per_exchanged_state=round(sent_bytes / max(sent, 1), 1),
                        busiest_worker_cpu_seconds=round(max(MeteredProcesses.worker_cpu), 3),
                        workers_cpu_seconds=round(sum(MeteredProcesses.worker_cpu), 3), coordinator_cpu_seconds=round(coordinator, 3),
                        # on idle cores the wall time is about the busiest worker's CPU plus the coordinator's
                        critical_path_speedup=round(base[1] / (max(MeteredProcesses.worker_cpu) + coordinator), 3))
        print(json.dumps(line), flush=True)


def models(quick: bool) -> dict[str, str]:
    if quick:
        return {"byzantine-voting-n3-f0": f"{Path(__file__).resolve()}:small_voting"}
    return {"byzantine-voting-n4-f1": "examples.byzantine_voting:ByzantineVoting"}


def own_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def cpu_seconds(client=None) -> float:
    """CPU seconds of this process and of its children reaped so far, and of the Dask workers
    (not our children: their nannies'), when there is a cluster."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    total = own_cpu_seconds() + children.ru_utime + children.ru_stime
    if client is not None:
        total += sum(client.run(own_cpu_seconds).values())
    return total


def measured(run, client=None) -> tuple[float, float, object]:
    wall, cpu = time.perf_counter(), cpu_seconds(client)
    result = run()
    return time.perf_counter() - wall, cpu_seconds(client) - cpu, result


class MeteredProcesses(LocalProcesses):
    """Local worker processes that say, before they leave, how much CPU each spent. Forked, as
    the command line forks them: with --dask this process runs the Dask client's threads, which
    `forking_is_safe` refuses in general; the workers touch nothing of theirs."""

    start = "fork"
    worker_cpu: list[float] = []

    def close(self, abort: bool = False) -> None:
        if not abort:
            MeteredProcesses.worker_cpu = self.call_all("cpu_seconds", [()] * len(self.connections))
        super().close(abort)


class ExchangeMeteredProcesses(MeteredProcesses):
    """Also what the workers sent each other: successors and pickled bytes."""

    exchanged: list[tuple[int, int]] = []

    def close(self, abort: bool = False) -> None:
        if not abort:
            ExchangeMeteredProcesses.exchanged = self.call_all("exchanged", [()] * len(self.connections))
        super().close(abort)


def dask_transport(client):
    from model_check.distributed import DaskPartitions

    return DaskPartitions.factory(client)


def runs(reference: str, fingerprint: str, workers: list[int], client) -> dict:
    model = load_model(reference)
    chosen = {"engine": lambda: check(model, fingerprint=fingerprint)}
    for count in workers:
        chosen[f"workers-{count}"] = lambda count=count: parallel_check(reference, count, model=model, fingerprint=fingerprint,
                                                                        transport=MeteredProcesses)
        if client is not None:
            chosen[f"dask-{count}"] = lambda count=count: parallel_check(reference, count, model=model, fingerprint=fingerprint,
                                                                         transport=dask_transport(client))
    return chosen


def startup_seconds(reference: str, workers: int, start: str) -> float:
    """Wall seconds to start `workers` worker processes (forked, or fresh interpreters each
    importing numpy and the model: `start`), each building its partition, and end them."""
    model = load_model(reference)
    spec = SearchSpec(reference, workers, owner_mode=check_parallel_ready(model, reference))
    started = time.perf_counter()
    LocalProcesses(spec, start).close()
    return time.perf_counter() - started


def _engine_in_child(reference: str, fingerprint: str, sender) -> None:
    model = load_model(reference)
    wall, cpu = time.perf_counter(), time.process_time()
    result = check(model, fingerprint=fingerprint)
    sender.send((time.perf_counter() - wall, time.process_time() - cpu, result.distinct_states))


def engines_at_once(reference: str, fingerprint: str, count: int) -> list[tuple[float, float, int]]:
    """(wall s, CPU s, distinct states) of `count` serial engines run at once, each in a forked process."""
    import multiprocessing

    context = multiprocessing.get_context("fork")
    pipes = [context.Pipe(duplex=False) for _ in range(count)]
    processes = [context.Process(target=_engine_in_child, args=(reference, fingerprint, sender)) for _, sender in pipes]
    for process in processes:
        process.start()
    answers = [receiver.recv() for receiver, _ in pipes]
    for process in processes:
        process.join()
    return answers


def ceiling_line(name: str, reference: str, fingerprint: str, workers: int, repeat: int) -> None:
    """What `workers` cores give this search at best: the serial engine alone in a process, then
    `workers` copies of it at once (each the whole search: no partitioning, no exchange), best of
    `repeat` interleaved. If the cores were independent, the copies would take the time of one;
    `ceiling_speedup` (workers x one's wall over the copies' wall) is the most any split of the
    search over `workers` processes can reach on this machine, and `cpu_inflation` how much more
    CPU a copy takes when the others run."""
    alone = together = None
    for _ in range(repeat):
        load = os.getloadavg()[0]
        [one] = engines_at_once(reference, fingerprint, 1)
        many = engines_at_once(reference, fingerprint, workers)
        if alone is None or one[0] < alone[0]:
            alone = one
        if together is None or max(m[0] for m in many) < max(m[0] for m in together):
            together, together_load = many, load
    wall_together = max(m[0] for m in together)
    print(json.dumps({"benchmark": "parallel-ceiling", "model": name, "fingerprint": fingerprint, "copies": workers,
                      "alone_wall_seconds": round(alone[0], 3), "alone_cpu_seconds": round(alone[1], 3),
                      "copies_wall_seconds": round(wall_together, 3), "copies_cpu_seconds": [round(m[1], 3) for m in together],
                      "ceiling_speedup": round(workers * alone[0] / wall_together, 3),
                      "cpu_inflation": round(sum(m[1] for m in together) / (workers * alone[1]), 3),
                      "load_average_before": round(together_load, 2), "repeat": repeat}), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the small model (seconds)")
    parser.add_argument("--repeat", type=int, default=3, help="interleaved runs per search (the best wall time kept)")
    parser.add_argument("--workers", default="1,2", help="worker counts to run (default 1,2)")
    parser.add_argument("--fingerprint", default="exact,64", help="fingerprint modes (default exact,64)")
    parser.add_argument("--dask", action="store_true", help="also the same search on a Dask LocalCluster of as many workers")
    parser.add_argument("--hotstuff", default=None, metavar="NAME",
                        help="HotStuff scenario: no-lock-check (default), commit-no-consecutive-check (#249), "
                             "equivocator-sync-v3 (default with --quick), views-2, none")
    parser.add_argument("--hotstuff-fingerprint", default="64", help="the HotStuff searches' fingerprint mode (default 64)")
    parser.add_argument("--hotstuff-max-states", type=int, default=None, metavar="N",
                        help="stop the HotStuff searches at N distinct states (the same cut in every search)")
    parser.add_argument("--skip-voting", action="store_true", help="only the HotStuff lines")
    args = parser.parse_args()
    workers = [int(w) for w in args.workers.split(",")]
    os.chdir(ROOT)  # examples.* imports from here, in this process and in the workers
    client = cluster = None
    if args.dask:
        from distributed import Client, LocalCluster

        from infrastructure.executors import dask_config_for_computing

        with dask_config_for_computing():  # as `--dask local` starts its workers
            cluster = LocalCluster(n_workers=max(workers), threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        for name, reference in ({} if args.skip_voting else models(args.quick)).items():
            for count in workers:
                for start in ("fork", "spawn"):
                    print(json.dumps({"benchmark": "parallel-startup", "model": name, "workers": count, "start": start,
                                      "wall_seconds": round(startup_seconds(reference, count, start), 3)}), flush=True)
            for fingerprint in args.fingerprint.split(","):
                if max(workers) > 1:
                    ceiling_line(name, reference, fingerprint, max(workers), args.repeat)
                chosen = runs(reference, fingerprint, workers, client)
                best: dict[str, tuple] = {}
                critical: dict[str, tuple] = {}  # workers-N -> (busiest worker's, all workers', coordinator's CPU s)
                for _ in range(args.repeat):
                    for how, run in chosen.items():
                        load = os.getloadavg()[0]
                        coordinator = own_cpu_seconds()
                        wall, cpu, result = measured(run, client)
                        coordinator = own_cpu_seconds() - coordinator
                        if how not in best or wall < best[how][0]:
                            best[how] = (wall, cpu, result, load)
                        if how.startswith("workers-"):  # CPU on the critical path: the busiest worker, and the coordinator
                            path = (max(MeteredProcesses.worker_cpu), sum(MeteredProcesses.worker_cpu), coordinator)
                            critical[how] = min(critical.get(how, path), path)
                figures = {(r.distinct_states, r.transitions, r.ok, r.complete) for _, _, r, _ in best.values()}
                assert len(figures) == 1, figures  # the same search, every way
                one = best.get("workers-1")
                for how, (wall, cpu, result, load) in best.items():
                    line = {"benchmark": "parallel", "model": name, "fingerprint": fingerprint, "search": how,
                            "distinct_states": result.distinct_states, "transitions": result.transitions,
                            "best_wall_seconds": round(wall, 3), "cpu_seconds": round(cpu, 3),
                            "states_per_wall_second": round(result.distinct_states / wall),
                            "load_average_before": round(load, 2), "repeat": args.repeat}
                    baseline = f"workers-{how.split('-')[1]}" if how.startswith("dask-") else "workers-1"
                    if how not in ("engine", baseline) and baseline in best:
                        line["baseline"] = baseline
                        line["speedup"] = round(best[baseline][0] / wall, 3)
                        line["cpu_vs_baseline"] = round(cpu / best[baseline][1], 3)
                    if how != "engine" and one is not None:
                        line["vs_engine_wall"] = round(best["engine"][0] / wall, 3)
                    if how in critical:
                        busiest, workers_cpu, coordinator = critical[how]
                        line.update(busiest_worker_cpu_seconds=round(busiest, 3), workers_cpu_seconds=round(workers_cpu, 3),
                                    coordinator_cpu_seconds=round(coordinator, 3))
                        if how != "workers-1" and "workers-1" in critical:
                            # on idle cores the wall time is about the CPU of the busiest worker plus the coordinator's
                            one_path = critical["workers-1"][0] + critical["workers-1"][2]
                            line["critical_path_speedup"] = round(one_path / (busiest + coordinator), 3)
                    print(json.dumps(line), flush=True)
        hotstuff = args.hotstuff or ("equivocator-sync-v3" if args.quick else "no-lock-check")
        if hotstuff != "none":
            hotstuff_lines(hotstuff, args.hotstuff_fingerprint, workers, args.hotstuff_max_states)
    finally:
        if client is not None:
            client.close()
            cluster.close()


if __name__ == "__main__":
    main()
