"""Commit latency and throughput of protocol variants, synchronous and under a silent or hiding leader (JSON lines).

    python benchmarks/variants.py [--rules hotstuff reputation ...] [--views 40] [--n 4]

Each run drives the spec's SystemModel synchronously (adversaries.fuzz.sync_policy: deterministic,
every message delivered before any timer fires) for `--views` views with a steady workload, in
three situations: synchronous (every replica honest), silent leader (one replica crashed) and
hiding leader (one Byzantine replica that shows its proposals to nobody, reports stale NEW-VIEWs
and still votes: the stall of docs/leader-reputation.md). A faulty situation runs once per faulty
replica (each of the n positions in the rotation) and reports the pooled figures; nothing is
random, so every run reproduces exactly. Per situation: commit latency of each block committed at an honest replica, in views (the
first honest commit's view minus the block's view) and in messages sent from its proposal to that
commit, and throughput (blocks committed per view and per message). The baseline line, hotstuff
synchronous, is measured in the same run; every line carries its ratio to it. Any registered
rules name is accepted (hotstuff, reputation, and later two-chain, two-chain-reputation).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]  # benchmarks/adversaries.py shadows the package

from adversaries.fuzz import sync_policy  # noqa: E402
from adversaries.mutants import resolve_rules  # noqa: E402
from adversaries.scenario import Scenario  # noqa: E402
from hotstuff_spec.replica import Broadcast, Commit, Send  # noqa: E402
from hotstuff_spec.types import Proposal  # noqa: E402

HIDING = ("equivocating-leader", {"split": [], "withhold": True, "stale_new_view": True})
SITUATIONS = ("synchronous", "silent-leader", "hiding-leader")
BASELINE = ("hotstuff", "synchronous")


def situation_scenario(rules: str, situation: str, n: int, faulty: int, commands: int) -> Scenario:
    byzantine = {"synchronous": {}, "silent-leader": {faulty: "silent"}, "hiding-leader": {faulty: HIDING}}[situation]
    return Scenario.make(n, rules=rules, byzantine=byzantine,
                         workload=tuple(f"tx{i}" for i in range(commands)))


def measure(scenario: Scenario, views: int) -> tuple[list[int], list[int], int, int, list[int]]:
    """Drive the scenario synchronously until every honest replica is past `views`: the latencies in
    views and in messages of the blocks committed at honest replicas, the views reached, the
    messages sent, and per replica the committed blocks it proposed (how fairly leadership goes)."""
    model = scenario.model()
    state = model.initial_state()
    honest = set(model.honest_nodes)
    sent = 0
    proposed: dict[str, tuple[int, int]] = {}  # block id -> (its view, messages sent before it)
    committed: dict[str, tuple[int, int, int]] = {}  # block id -> (its view, view of the first honest commit, messages then)
    replicas = scenario.config().replicas
    proposed_committed = [0] * len(replicas)  # per replica, the committed blocks it proposed
    for _ in range(400 * views * model.node_count):
        if min(state.nodes[i].view for i in honest) > views:
            break
        event = sync_policy(model, state, model.enabled_events(state))
        if event is None:
            break
        state, outcome = model.apply(state, event)
        for effect in outcome.effects:
            if isinstance(effect, (Send, Broadcast)) and isinstance(effect.message, Proposal):
                proposed.setdefault(effect.message.block.id, (effect.message.block.view, sent))
            sent += model.node_count if isinstance(effect, Broadcast) else 1 if isinstance(effect, Send) else 0
            if isinstance(effect, Commit) and outcome.node in honest and effect.block.id not in committed:
                committed[effect.block.id] = (effect.block.view, state.nodes[outcome.node].view, sent)
                if effect.block.proposer is not None:
                    proposed_committed[replicas.index(effect.block.proposer)] += 1
    view_latency, message_latency = [], []
    for block_id, (block_view, commit_view, commit_sent) in committed.items():
        proposal_sent = proposed.get(block_id, (block_view, 0))[1]  # view 1's proposal is sent by initial_state
        view_latency.append(commit_view - block_view)
        message_latency.append(commit_sent - proposal_sent)
    return view_latency, message_latency, max(state.nodes[i].view for i in honest), sent, proposed_committed


def situation_row(rules: str, situation: str, n: int, views: int) -> dict:
    """`measure` pooled over every faulty replica (one run when there is none)."""
    view_latency, message_latency, reached, sent, commits, proposers = [], [], 0, 0, [], []
    for faulty in ([None] if situation == "synchronous" else range(n)):
        latencies, messages, run_views, run_sent, run_proposers = measure(situation_scenario(rules, situation, n, faulty, 2 * views), views)
        proposers.append(run_proposers)
        view_latency += latencies
        message_latency += messages
        reached += run_views
        sent += run_sent
        commits.append(len(latencies))
    return {
        "views": reached, "messages": sent, "commits": len(view_latency), "commits_per_faulty_replica": commits,
        "latency_views_mean": round(statistics.fmean(view_latency), 3) if view_latency else None,
        "latency_views_max": max(view_latency, default=None),
        "latency_messages_mean": round(statistics.fmean(message_latency), 1) if message_latency else None,
        "commits_per_view": round(len(view_latency) / reached, 4),
        "commits_per_kilomessage": round(1000 * len(view_latency) / sent, 3) if sent else None,
        # fairness: per replica, the committed blocks it proposed (per faulty replica's run)
        "committed_blocks_by_proposer": proposers,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rules", nargs="+", default=["hotstuff", "two-chain", "reputation", "two-chain-reputation"], help="registered rules names")
    parser.add_argument("--views", type=int, default=40)
    parser.add_argument("--n", type=int, default=4)
    args = parser.parse_args(argv)
    for name in args.rules:
        resolve_rules(name)  # an unknown name fails before any run
    print(json.dumps({"benchmark": "variants", "n": args.n, "views": args.views, "rules": args.rules}), flush=True)
    cells = [BASELINE] + [(rules, situation) for rules in args.rules for situation in SITUATIONS if (rules, situation) != BASELINE]
    baseline = None
    for rules, situation in cells:
        started = time.process_time()
        row = {"rules": rules, "situation": situation} | situation_row(rules, situation, args.n, args.views) | {"cpu_s": round(time.process_time() - started, 2)}
        if baseline is None:
            baseline = row
        for key in ("latency_views_mean", "commits_per_view"):
            if row[key] is not None and baseline[key]:
                row[f"{key}_vs_baseline"] = round(row[key] / baseline[key], 3)
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
