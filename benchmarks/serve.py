"""hotswarm serve's speed: server time to render each corpus counterexample, and of an interactive step (JSON lines).

    python benchmarks/serve.py

Each corpus schedule is rendered by the same view the server answers /api/source/ID with
(replay on the spec, node fields per step, verdicts), and its chart as /api/chart/ID draws it
(matplotlib's SVG, fetched by the page after the steps); the baseline is the bare replay
(model_check.replaying.replay_schedule) in the same run, so the ratio is the view's own cost.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

# run as a script, this folder is first on sys.path, and benchmarks/adversaries.py would shadow the package
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from counterexample_corpus import root  # noqa: E402

from adversaries.scenario import Scenario, Schedule  # noqa: E402
from hotswarm.web.views import Walk, chart_view, counterexample_view  # noqa: E402
from model_check.replaying import replay_schedule  # noqa: E402


def _best(function, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - started)
    return best


def main() -> None:
    for path in sorted(root().rglob("*.json")):
        schedule = Schedule.load(path)
        replay = _best(lambda schedule=schedule: replay_schedule(schedule))
        view = _best(lambda schedule=schedule: counterexample_view(schedule))
        chart = _best(lambda schedule=schedule: chart_view(schedule), repeats=1)
        print(json.dumps({"benchmark": "serve-counterexample", "schedule": str(path.relative_to(root())),
                          "steps": len(schedule.events), "view_ms": round(view * 1000, 1), "chart_ms": round(chart * 1000, 1),
                          "baseline_replay_ms": round(replay * 1000, 1), "ratio": round(view / replay, 2)}), flush=True)
    walk = Walk(Scenario.make(4).model(), "n=4")
    path = [0] * 20
    for depth in (1, 10, 20):
        seconds = _best(lambda depth=depth: walk.at(path[:depth]), repeats=5)
        print(json.dumps({"benchmark": "serve-explore-step", "depth": depth, "server_ms": round(seconds * 1000, 2)}), flush=True)


if __name__ == "__main__":
    main()
