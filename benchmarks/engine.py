"""The generic engine against a hand-written BFS over the same packed states with a Python set, and bytes per state.

Run: python benchmarks/engine.py [--quick]. One JSON line per run. Per model:

- speed: a hand-written BFS (a `set` of states, a `deque`, the model's own successor function
  and invariant check, no parent links, so no traces), the engine in exact mode (`check`: its
  ExactBFS fast path), the general `Search` with BFS (what `check` ran in exact mode before the
  fast path, and still runs with a reduction, canonical, observer or model fingerprint) and
  64-bit fingerprint mode, interleaved `--repeat` times in this process; each engine line
  carries `speed_vs_hand`: the hand-written BFS's best CPU seconds over the engine's best (the
  goal: at least 0.9);
- memory: each search once more in a fresh child process (so nothing earlier is counted),
  reporting the resident memory growth over the search (RSS after it minus RSS before it) per
  distinct state: everything included, the model's own tables and the frontier too, at
  the search's end with its structures alive (`bytes_per_state`) and at its peak when the peak
  came during the search (`peak_bytes_per_state`). In fingerprint mode the line also gives what
  the search keeps per state by construction (store and parent links, `kept_bytes_per_state`);
  `engine-64-spill` is fingerprint mode with its queue on disk from the start (`spill_mb=0`).

Models: examples/byzantine_voting.py (packed int states, what the issue's Byzantine voting
model measured), packed HotStuff (model_check/packed.py: tuples of ints and a frozenset), and for
memory only a synthetic `Odometer` of 16**5 int states that cost almost nothing to compute, so
that the engine's own bytes per state show at a million states.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from collections import deque
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# benchmarks/adversaries.py would shadow the adversaries package when this file runs as a script
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(ROOT))

from model_check.engine import BFS, Search, check, resident_memory_mb, split_properties  # noqa: E402

SPEED_SEARCHES = ("hand", "engine-exact", "engine-exact-general", "engine-64")
MEMORY_SEARCHES = ("hand", "engine-exact", "engine-exact-general", "engine-64", "engine-64-spill")


class Odometer:
    """`digits` digits base `base` packed in an int, any digit below the top may go up by one:
    base ** digits states at almost no cost each, so the engine's own memory per state shows."""

    def __init__(self, digits: int, base: int = 16):
        self.digits, self.base = digits, base

    def initial_states(self):
        return [0]

    def actions(self, state):
        return range(self.digits)

    def next_state(self, state, digit):
        return state + 16**digit if (state >> 4 * digit) & 15 < self.base - 1 else None

    def properties(self):
        return []


def models(quick: bool) -> dict:
    """name -> a zero-argument builder (a child process builds its own)."""
    from adversaries.scenario import Scenario
    from examples.byzantine_voting import ByzantineVoting
    from model_check.hotstuff import Bounds
    from model_check.packed import PackedHotStuffModel

    if quick:
        return {"byzantine-voting-n3-f0": lambda: ByzantineVoting(3, 0),
                "hotstuff-n4-lossy-views1": lambda: PackedHotStuffModel(
                    Scenario.make(4, byzantine={3: "silent"}, network={"lossy": True}), Bounds(max_view=1))}
    return {"byzantine-voting-n4-f1": lambda: ByzantineVoting(4, 1),
            "hotstuff-n4-views2": lambda: PackedHotStuffModel(Scenario.make(4), Bounds(max_view=2)),
            "odometer-5-digits": lambda: Odometer(5)}


MEMORY_ONLY = {"odometer-5-digits"}  # a synthetic model, for the engine's memory at a million states


def hand_written_bfs(model, keep: bool = False):
    """The baseline: BFS with a Python set of states over the model's successor function, checking
    the same always properties (through the model's shortcuts where it has them); stop_at_first is
    not needed (both models hold). Returns (distinct states, transitions), or with `keep` the set."""
    state_props, step_props, _ = split_properties(model.properties())
    all_hold_in = getattr(model, "all_hold_in", None)
    all_hold_on_step = getattr(model, "all_hold_on_step", None) if step_props else None
    successor = model.successor if all_hold_on_step is not None else None
    within = getattr(model, "within_bounds", None)
    actions, next_state = model.actions, model.next_state
    seen = set(model.initial_states())
    queue = deque(seen)
    transitions = 0
    change = None
    while queue:
        state = queue.popleft()
        for action in actions(state):
            if successor is None:
                after = next_state(state, action)
            else:
                after, change = successor(state, action)
            if after is None:
                continue
            transitions += 1
            if step_props and not all_hold_on_step(state, after, change):
                assert all(p.condition(state, after) for p in step_props)
            if after not in seen:
                seen.add(after)
                if all_hold_in is None or not all_hold_in(after):
                    assert all(p.condition(after) for p in state_props)
                if within is None or within(after):
                    queue.append(after)
    return seen if keep else (len(seen), transitions)


def search(model, how: str) -> tuple[int, int, object]:
    if how == "hand":
        states, transitions = hand_written_bfs(model)
        return states, transitions, None
    if how == "engine-exact-general":
        result = Search(model, BFS).run()
    else:
        result = check(model, fingerprint="64" if how == "engine-64" else "exact", quiet=True)
    assert result.ok and result.complete
    return result.distinct_states, result.transitions, result


def speed(name: str, build, repeat: int) -> list[dict]:
    best: dict[str, float] = {}
    figures: dict[str, tuple] = {}
    for _ in range(repeat):
        for how in SPEED_SEARCHES:
            model = build()
            cpu = time.process_time()
            states, transitions, result = search(model, how)
            cpu = time.process_time() - cpu
            best[how] = min(best.get(how, cpu), cpu)
            figures[how] = (states, transitions, result)
    assert len({(s, t) for s, t, _ in figures.values()}) == 1, figures  # the same states, all three
    lines = []
    for how in SPEED_SEARCHES:
        states, transitions, result = figures[how]
        line = {"benchmark": "engine-speed", "model": name, "search": how, "distinct_states": states, "transitions": transitions,
                "best_cpu_seconds": round(best[how], 3), "states_per_cpu_second": round(states / best[how]), "repeat": repeat}
        if how != "hand":
            line["baseline"] = "hand"
            line["speed_vs_hand"] = round(best["hand"] / best[how], 3)
        if result is not None and result.collision_probability:
            line["collision_probability"] = result.collision_probability
        lines.append(line)
    return lines


def child(name: str, how: str, quick: bool) -> dict:
    """In a fresh process: build the model, then measure what the search adds to resident memory,
    at its end with everything it keeps still alive, and at its peak where the peak came during it."""
    import tempfile

    from model_check.engine import ExactBFS, FingerprintBFS  # numpy's import is not the search's memory

    model = models(quick)[name]()
    peak_before_mb, before_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, resident_memory_mb()
    cpu = time.process_time()
    kept = None
    if how == "hand":
        seen = hand_written_bfs(model, keep=True)
        states = len(seen)
    elif how == "engine-exact":
        searcher = ExactBFS(model)
        states = searcher.run().distinct_states
    elif how == "engine-exact-general":
        searcher = Search(model)
        states = searcher.run().distinct_states
    else:
        spill = {"spill_mb": 0, "spill_dir": tempfile.gettempdir()} if how == "engine-64-spill" else {}
        searcher = FingerprintBFS(model, **spill)
        result = searcher.run()
        states, spilled = result.distinct_states, result.spilled_states
        kept = searcher.store.nbytes + sum(a.itemsize * len(a) for a in (searcher.parents, searcher.action_index))
    cpu = time.process_time() - cpu
    end_mb = resident_memory_mb()
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    line = {"benchmark": "engine-memory", "model": name, "search": how, "distinct_states": states,
            "rss_growth_mb": round(end_mb - before_mb, 1), "bytes_per_state": round((end_mb - before_mb) * 2**20 / states, 1),
            "measured": "resident memory (/proc/self/statm) at the end of the search, its structures alive, minus before it, "
                        "in a fresh process",
            "peak_bytes_per_state": round((peak_mb - before_mb) * 2**20 / states, 1) if peak_mb > peak_before_mb else None,
            "cpu_seconds": round(cpu, 2)}
    if kept is not None:
        line["kept_bytes_per_state"] = round(kept / states, 2)
        line["spilled_states"] = spilled
    return line


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="small models (seconds)")
    parser.add_argument("--repeat", type=int, default=2, help="interleaved speed runs per search (best CPU time kept)")
    parser.add_argument("--only", choices=("speed", "memory"), help="one half only")
    parser.add_argument("--model", action="append", metavar="NAME", help="only this model (repeatable; default: all)")
    parser.add_argument("--child", nargs=2, metavar=("MODEL", "SEARCH"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(*args.child, args.quick)))
        return
    built = models(args.quick)
    unknown = set(args.model or []) - set(built)
    if unknown:
        parser.error(f"--model: unknown {', '.join(sorted(unknown))}; choose from {', '.join(built)}")
    for name, build in built.items():
        if args.model and name not in args.model:
            continue
        if args.only != "memory" and name not in MEMORY_ONLY:
            for line in speed(name, build, args.repeat):
                print(json.dumps(line), flush=True)
        if args.only != "speed":
            memory = {}
            for how in MEMORY_SEARCHES:
                command = [sys.executable, __file__, "--child", name, how] + (["--quick"] if args.quick else [])
                memory[how] = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
            for how, line in memory.items():
                if how != "hand":
                    line["baseline"] = "hand"
                    line["memory_vs_hand"] = round(line["bytes_per_state"] / memory["hand"]["bytes_per_state"], 3)
                print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
