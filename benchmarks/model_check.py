"""Model-checker throughput: one JSON line per run (bounds, states, transitions, seconds, states/s, RSS).

Run: python benchmarks/model_check.py [--quick]. Each configuration is run with and without each
reduction that applies to it, on packed states (model_check/packed.py, what `hotswarm check`
uses) and on the object model (with and without its memoization; the spec's objects stepped
directly is the baseline). Lines with a baseline carry `speedup`: the baseline's CPU seconds over
this run's, measured in the same process, and `states_pruned`: the share of the baseline's states
a reduction did not visit. CPU seconds are reported next to wall seconds, since a
shared machine's wall clock says little about one core.

`--scale [--max-states N] [--only NAME]`: the large checks of issue 15 (relab #249's corpus
entry, the equivocating leader at views <= 3 with the partial-order reduction), each run by
`hotswarm check` in a fresh process, exact mode (the default, the baseline) then fingerprint mode,
one JSON line per run with states, CPU-s (user + system of that process), wall-s, peak RSS
(os.wait4's ru_maxrss of that process), bytes per state at the peak and the load average. A full
run costs minutes of CPU each; `--max-states` caps both.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

# benchmarks/adversaries.py would shadow the adversaries package when this file runs as a script
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from adversaries.scenario import Scenario  # noqa: E402
from hotstuff_spec.properties import EVERY_HONEST_COMMITS, SAFETY, SOME_BLOCK_COMMITTED  # noqa: E402
from model_check.engine import check  # noqa: E402
from model_check.hotstuff import Bounds, HotStuffModel, liveness_scenario  # noqa: E402
from model_check.liveness import check_eventually  # noqa: E402
from model_check.packed import PackedHotStuffModel, packed_twin_symmetry  # noqa: E402
from model_check.por import dead_delivery_reduction  # noqa: E402
from model_check.reductions import twin_symmetry  # noqa: E402


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run(label: str, scenario: Scenario, bounds: Bounds, model: str = "packed", symmetry: bool = False,
        liveness: bool = False, por: bool = False) -> dict:
    """model: "packed", "objects" (memoized object model) or "objects-unmemoized" (the baseline).
    A baseline of "packed" for a reduced run is the same packed run without reductions."""
    properties = SAFETY + (SOME_BLOCK_COMMITTED, EVERY_HONEST_COMMITS) if liveness else None
    if model == "packed":
        checked = PackedHotStuffModel(scenario, bounds, properties)
        canonical = packed_twin_symmetry(checked) if symmetry else None
        reduction = dead_delivery_reduction(checked) if por else None
    else:
        checked = HotStuffModel(scenario, bounds, properties, memoize=model == "objects")
        canonical = twin_symmetry(checked.system, checked.intern, scenario.adversary) if symmetry else None
        reduction = None
    wall, cpu = time.perf_counter(), time.process_time()
    result = check(checked, max_states=bounds.max_states, canonical=canonical, record_graph=liveness, quiet=True,
                   reduction=reduction)
    if liveness:
        eventual = next(p for p in checked.properties() if p.expectation == "eventually")
        check_eventually(checked, result, eventual)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {
        "label": label, "bounds": bounds.to_json(), "nodes": len(scenario.nodes) or scenario.n, "rules": scenario.rules,
        "model": model, "reduction": "+".join([r for r, on in (("symmetry", symmetry), ("por", por)) if on]) or "none",
        "liveness": liveness,
        "distinct_states": result.distinct_states, "transitions": result.transitions, "complete": result.complete,
        "seconds": round(wall, 2), "cpu_seconds": round(cpu, 2),
        "states_per_second": round(result.distinct_states / wall), "states_per_cpu_second": round(result.distinct_states / cpu),
        "pruned": result.pruned, "peak_rss_mb": round(peak_rss_mb(), 1),
    }


SCALE_CHECKS = {  # name -> `hotswarm check` arguments
    "relab-249": ["--rules", "commit-no-consecutive-check"],
    "equivocating-v3-por": ["--byzantine", "equivocating-leader", "--views", "3", "--reduce", "por"],
    "equivocating-v2-por": ["--byzantine", "equivocating-leader", "--views", "2", "--reduce", "por"],
}


def scale_run(name: str, fingerprint: str, max_states: int | None, max_memory_mb: float, source: str | None = None) -> dict:
    """One `hotswarm check` of SCALE_CHECKS[name] in a fresh process, measured by os.wait4;
    `source`: run that source tree's code instead (e.g. `git archive main | tar -x -C DIR`)."""
    import os
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory(prefix="scale-") as scratch:
        report = Path(scratch) / "report.json"
        options = [] if source is not None and fingerprint == "exact" else ["--fingerprint", fingerprint]
        argv = [sys.executable, "-c", "import sys; from hotswarm.cli import main; sys.exit(main(sys.argv[1:]))", "check",
                *SCALE_CHECKS[name], *options, "--quiet", "--max-memory", str(max_memory_mb),
                "--json", str(report), "--out", str(Path(scratch) / "counterexample.json")]
        if max_states is not None:
            argv += ["--max-states", str(max_states)]
        wall = time.perf_counter()
        environment = dict(os.environ, PYTHONPATH=str(Path(source).resolve())) if source is not None else None
        child = subprocess.Popen(argv, stdout=subprocess.DEVNULL, cwd=scratch, env=environment)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - wall
        summary = json.loads(report.read_text()) if report.exists() else {}
    states = summary.get("distinct_states") or 0
    peak = usage.ru_maxrss * 1024
    return {"check": name, "code": "this tree" if source is None else source, "fingerprint": fingerprint, "exit": os.waitstatus_to_exitcode(status),
            "result": summary.get("result"), "complete": summary.get("complete"), "stopped": summary.get("stopped"),
            "distinct_states": states, "transitions": summary.get("transitions"), "trace_length": summary.get("trace_length"),
            "cpu_seconds": round(usage.ru_utime + usage.ru_stime, 1), "wall_seconds": round(wall, 1),
            "peak_rss_mb": round(peak / 2**20, 1), "bytes_per_state": round(peak / states) if states else None,
            "max_states": max_states, "load_average": [round(x, 2) for x in os.getloadavg()]}


def scale(names: list[str], max_states: int | None, max_memory_mb: float, old_source: str | None = None) -> None:
    for name in names:
        base = scale_run(name, "exact", max_states, max_memory_mb, old_source)
        print(json.dumps(base), flush=True)
        line = scale_run(name, "64", max_states, max_memory_mb)
        line["baseline"] = {k: base[k] for k in ("code", "fingerprint", "distinct_states", "cpu_seconds", "peak_rss_mb", "bytes_per_state")}
        line["same_result"] = all(line[k] == base[k] for k in ("result", "distinct_states", "transitions", "trace_length"))
        print(json.dumps(line), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="only the small configurations (a few seconds)")
    parser.add_argument("--scale", action="store_true", help="the large checks of issue 15, exact then fingerprint mode")
    parser.add_argument("--only", choices=sorted(SCALE_CHECKS), action="append", help="with --scale: this check (repeatable)")
    parser.add_argument("--max-states", type=int, default=None, help="with --scale: a state bound for both runs")
    parser.add_argument("--max-memory", type=float, default=8000, metavar="MB", help="with --scale: each run's limit (default 8000)")
    parser.add_argument("--old-source", metavar="DIR", help="with --scale: the baseline runs this source tree's code in exact mode "
                        "(the old path; e.g. `git archive main | tar -x -C DIR`)")
    args = parser.parse_args()
    if args.scale:
        scale(args.only or ["relab-249", "equivocating-v3-por"], args.max_states, args.max_memory, args.old_source)
        return
    silent = Scenario.make(4, byzantine={3: "silent"})
    # (label, scenario, bounds, options, baseline model to compare with or None)
    runs = [
        ("n4-honest-views1", Scenario.make(4), Bounds(max_view=1), {}, "objects-unmemoized"),
        ("n4-silent-views2", silent, Bounds(max_view=2), {}, "objects-unmemoized"),
        ("n4-twin-views1", Scenario.make(4, twins=(3,)), Bounds(max_view=1), {}, "objects"),
        ("n4-twin-views1", Scenario.make(4, twins=(3,)), Bounds(max_view=1), {"symmetry": True}, "objects"),
        ("n4-silent-liveness-h8", liveness_scenario(silent, 8), Bounds(max_view=9), {"liveness": True}, "objects"),
        ("n4-silent-views2", silent, Bounds(max_view=2), {"por": True}, "packed"),
        ("n4-twin-sync-views2", Scenario.make(4, twins=(3,), network={"timeouts": "never"}), Bounds(max_view=2),
         {"por": True, "symmetry": True}, "packed"),
    ]
    if not args.quick:
        runs += [
            ("n4-equivocator-sync-views3", Scenario.make(4, byzantine={1: "equivocating-leader"}, network={"timeouts": "never"}),
             Bounds(max_view=3), {}, "objects"),
            ("n4-double-voter-views2", Scenario.make(4, byzantine={1: "double-voter"}), Bounds(max_view=2), {}, "objects"),
            ("n4-equivocator-views2", Scenario.make(4, byzantine={1: "equivocating-leader"}), Bounds(max_view=2), {}, "objects"),
            ("n4-silent-views3", silent, Bounds(max_view=3), {}, "objects"),
            ("n4-honest-views2", Scenario.make(4), Bounds(max_view=2), {}, "objects-unmemoized"),
            ("n4-honest-views2", Scenario.make(4), Bounds(max_view=2), {"por": True}, "packed"),
            ("n4-silent-views3", silent, Bounds(max_view=3), {"por": True}, "packed"),
            ("n4-equivocator-views2", Scenario.make(4, byzantine={1: "equivocating-leader"}), Bounds(max_view=2), {"por": True},
             "packed"),
            ("n4-silent-views4", silent, Bounds(max_view=4), {"por": True}, None),
        ]
    for label, scenario, bounds, options, baseline in runs:
        line = run(label, scenario, bounds, "packed", **options)
        if baseline is not None:
            base_options = {} if baseline == "packed" else options
            base = run(label, scenario, bounds, baseline, **base_options)
            line["baseline"] = {k: base[k] for k in ("model", "cpu_seconds", "states_per_cpu_second", "distinct_states")}
            line["speedup"] = round(base["cpu_seconds"] / line["cpu_seconds"], 2) if line["cpu_seconds"] else None
            line["states_pruned"] = round(1 - line["distinct_states"] / base["distinct_states"], 4)
        print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
