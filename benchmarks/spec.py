"""Steps per second of the specification on the n=4 happy path, printed as JSON lines.

Baseline (in the same process): the same events replayed through `SystemModel.apply` alone. Then
the policy-driven run (enabled_events + choice + apply), and the run with every safety property
checked after each step, as ratios to the baseline. Usage: python benchmarks/spec.py [--views V]
"""

from __future__ import annotations

import argparse
import json
import time

from hotstuff_spec import Config, NetworkSemantics, SystemModel
from hotstuff_spec.memo import MEMOISED
from hotstuff_spec.runner import run


def timed(function, repeat: int = 5) -> float:
    """Best CPU time of `repeat` runs (CPU time, not wall time: the machine may be shared)."""
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        function()
        best = min(best, time.process_time() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--views", type=int, default=200)
    parser.add_argument("--n", type=int, default=4)
    args = parser.parse_args()
    model = SystemModel(Config(args.n, (args.n - 1) // 3, validation=MEMOISED), network=NetworkSemantics(timeouts="never"), workload=tuple(range(args.views)))

    def reached(state) -> bool:
        return all(node.view >= args.views for node in state.nodes)

    trace = run(model, max_steps=10**7, until=reached, properties=())
    events = trace.events
    steps = len(events)

    def apply_only():
        state = model.initial_state()
        for event in events:
            state, _ = model.apply(state, event)

    baseline = timed(apply_only)
    policy = timed(lambda: run(model, max_steps=10**7, until=reached, properties=()))
    checked = timed(lambda: run(model, max_steps=10**7, until=reached))
    common = {"n": args.n, "views": args.views, "steps": steps}
    print(json.dumps({"bench": "apply", **common, "seconds": round(baseline, 4), "steps_per_s": round(steps / baseline), "ratio": 1.0}))
    print(json.dumps({"bench": "run_policy", **common, "seconds": round(policy, 4), "steps_per_s": round(steps / policy), "ratio": round(policy / baseline, 2)}))
    print(json.dumps({"bench": "run_policy_checked", **common, "seconds": round(checked, 4), "steps_per_s": round(steps / checked), "ratio": round(checked / baseline, 2)}))


if __name__ == "__main__":
    main()
