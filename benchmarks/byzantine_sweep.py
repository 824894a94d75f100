"""Rounds against the Byzantine fraction: situation B at n = 4, 7, 10, 13 with k = 0..(n-1)//3 (JSON lines, a plot).

    python benchmarks/byzantine_sweep.py [--ns 4 7 10 13] [--trials 30] [--rules hotstuff [NAME ...]] [--jobs N] [--out DIR]

One JSON line per (rules, n, k, environment): median, p10/p90, bootstrap 95% intervals of the
mean and median, the ratio to the BFS lower bound, failures, false completions, messages and
bytes per agent per round. The baseline line is k = 0 of the same n (the fault-free swarm of that
size, same worlds), so each row's ratio_to_k0 is what k Byzantine members cost. `--rules` takes
several protocols (space- or comma-separated: any name adversaries.mutants.resolve_rules knows, or
package.module:ATTRIBUTE); every protocol flies the same worlds and the plot draws one line per
protocol and n. Writes DIR/sweep.json and DIR/sweep.png; an unknown name exits 2 on one line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]  # benchmarks/adversaries.py shadows the package

from adversaries.mutants import resolve_rules  # noqa: E402
from infrastructure.errors import InputError  # noqa: E402
from infrastructure.executors import make_executor  # noqa: E402
from swarm.campaign import run_trials  # noqa: E402
from swarm.sweep import summarise_sweep, sweep_plot, sweep_specs  # noqa: E402
from swarm.trial import TrialSpec  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ns", type=int, nargs="+", default=[4, 7, 10, 13])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--envs", nargs="+", default=["open", "obstacles"])
    parser.add_argument("--rules", nargs="+", default=["hotstuff"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--out", default="sweep-out")
    args = parser.parse_args()
    rules = list(dict.fromkeys(name.strip() for text in args.rules for name in text.split(",") if name.strip()))
    try:
        for name in rules:
            resolve_rules(name)
    except InputError as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    specs = sweep_specs(TrialSpec(), args.ns, args.envs, args.trials, args.seed, rules)
    print(json.dumps({"benchmark": "byzantine-sweep", "seed": args.seed, "rules": rules, "trials": len(specs)}), flush=True)
    started = time.perf_counter()
    with make_executor(args.jobs) as executor:
        results = run_trials(specs, executor=executor)
    seconds = time.perf_counter() - started
    rows = summarise_sweep(specs, results, args.seed)
    fault_free = {(r["rules"], r["n"], r["environment"]): r for r in rows if r["k"] == 0}
    for row in rows:
        base = fault_free[(row["rules"], row["n"], row["environment"])]
        print(json.dumps(row | {"ratio_to_k0_mean": round(row["mean"] / base["mean"], 3)}), flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps({"seed": args.seed, "rules": rules, "rows": rows}, indent=1) + "\n")
    sweep_plot(rows, out / "sweep.png")
    print(json.dumps({"benchmark": "byzantine-sweep", "wall_s": round(seconds, 1), "plot": str(out / "sweep.png")}), flush=True)


if __name__ == "__main__":
    main()
