"""Campaigns of trials: seeded trial specs, parallel runs, summary statistics and result files.

Trial i of an environment uses the same world (obstacles, target) and the same agent seeds in
every situation and under every protocol, so A, A-f, B and C (and the protocols) are compared on
paired trials; `comparisons` gives the paper's figures (B against A) beside B against A-f. All seeds derive from the master
seed through `derive_seed`, so a campaign is reproducible byte for byte, whatever `jobs` is.
"""

from __future__ import annotations

import csv
import os
import shutil
import tempfile
import threading
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from infrastructure.executors import make_executor
from infrastructure.json_files import write_json
from infrastructure.stopping import handing_back

from .columns import COLUMN_LEGEND
from .trial import TrialResult, TrialSpec, derive_seed, run_trial

RESULTS_FORMAT = "hotswarm-swarm-trials/1"
CSV_COLUMNS = (
    "environment", "situation", "index", "world_seed", "agent_seed", "n", "k", "width", "height", "byzantine_agents",
    "rounds", "success", "failed_at_bound", "bound", "lower_bound", "ratio_to_lower_bound", "false_completions",
    "mean_messages_per_agent", "mean_bytes_per_agent", "messages_per_agent", "bytes_per_agent", "consensus_latency",
    "consensus_steps", "rejected_reports", "disconnected_rounds", "violation", "schedule", "start", "target", "rules",
)


def trial_specs(base: TrialSpec, trials: int, environments: Sequence[str], situations: Sequence[str], seed: int,
                rules: Sequence[str] | None = None) -> list[TrialSpec]:
    """Every (rules, environment, situation, index) trial of a campaign, in a fixed order; `rules`
    (default: the base's alone) repeats the campaign under each protocol on the same seeds, so
    trial i flies the same world under every protocol."""
    specs = []
    for rule in (base.rules,) if rules is None else rules:
        for environment in environments:
            for situation in situations:
                for index in range(trials):
                    specs.append(replace(
                        base, rules=rule, environment=environment, situation=situation, index=index,
                        world_seed=derive_seed(seed, "world", environment, index),
                        agent_seed=derive_seed(seed, "agents", environment, index),
                    ))
    return specs


def run_trials(specs: Sequence[TrialSpec], jobs: int | None = None, progress: bool = False,
               runner: Callable[[TrialSpec], TrialResult] = run_trial, executor=None,
               meanwhile: Callable[[], None] | None = None) -> list[TrialResult]:
    """Run the trials through infrastructure.executors (results in spec order, whatever the
    executor: `executor` if given, else a local pool of `jobs`). A stop (Ctrl-C, SIGTERM)
    propagates with the results so far, in spec order, as its `partial`. `meanwhile` runs in a
    thread of its own once the first result is in, when a pool's workers have all been started (a
    thread started before they fork could leave them an import lock held), so that the caller can
    prepare for the results (the trials command loads matplotlib) while the trials run."""
    if executor is None:
        with make_executor(jobs) as local:
            return run_trials(specs, progress=progress, runner=runner, executor=local, meanwhile=meanwhile)
    done: list[TrialResult] = []
    helper = None
    with handing_back(lambda: done):
        for result in executor.map(runner, list(specs), progress="trials" if progress else None):
            done.append(result)
            if meanwhile is not None and helper is None:
                helper = threading.Thread(target=meanwhile, name="meanwhile", daemon=True)
                helper.start()
    if helper is not None:
        helper.join()
    return done


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q))


def summarize(results: Sequence[TrialResult]) -> list[dict]:
    """One row per (rules, environment, situation), in first-seen order."""
    groups: dict[tuple[str, str, str], list[TrialResult]] = {}
    for result in results:
        groups.setdefault((result.rules, result.environment, result.situation), []).append(result)
    rows = []
    for (rules, environment, situation), group in groups.items():
        rounds = [r.rounds for r in group]
        latencies = [r.consensus_latency for r in group if r.consensus_latency is not None]
        rows.append({
            "rules": rules, "environment": environment, "situation": situation, "trials": len(group),
            "mean": round(float(np.mean(rounds)), 3), "median": round(float(np.median(rounds)), 3),
            "p10": round(_percentile(rounds, 10), 3), "p90": round(_percentile(rounds, 90), 3),
            "failure_rate": round(sum(1 for r in group if not r.success) / len(group), 4),
            "ratio_to_lower_bound": round(float(np.mean([r.ratio for r in group])), 3),
            "false_completions": sum(r.false_completions for r in group),
            "consensus_latency": round(float(np.mean(latencies)), 3) if latencies else None,
            "messages_per_agent": round(float(np.mean([sum(r.messages_per_agent) / r.n for r in group])), 1),
            "bytes_per_agent": round(float(np.mean([sum(r.bytes_per_agent) / r.n for r in group])), 1),
            "consensus_steps": sum(r.consensus_steps for r in group),
            "violations": sum(1 for r in group if r.violation),
            "bound": max(r.bound for r in group),
        })
    return rows


def format_table(summary: Sequence[dict], legend: bool = False) -> str:
    """The summary as a fixed-width table (a first `rules` column when it covers several protocols);
    with `legend`, followed by what each column means."""
    rules = _rules_column(summary)
    header = (f"{rules({'rules': 'rules'})}{'env':<10} {'sit':<3} {'trials':>6} {'mean':>8} {'median':>7} {'p10':>7} {'p90':>7} "
              f"{'fail':>6} {'ratio':>6} {'false':>5} {'lat':>5} {'msgs/ag':>8} {'kB/ag':>8}")
    lines = [header, "-" * len(header)]
    for row in summary:
        latency = "-" if row["consensus_latency"] is None else f"{row['consensus_latency']:.1f}"
        lines.append(
            f"{rules(row)}{row['environment']:<10} {row['situation']:<3} {row['trials']:>6} {row['mean']:>8.1f} {row['median']:>7.1f} "
            f"{row['p10']:>7.1f} {row['p90']:>7.1f} {row['failure_rate']:>6.0%} {row['ratio_to_lower_bound']:>6.2f} "
            f"{row['false_completions']:>5} {latency:>5} {row['messages_per_agent']:>8.0f} {row['bytes_per_agent'] / 1000:>8.1f}"
        )
    if legend:
        lines += ["", COLUMN_LEGEND]
    return "\n".join(lines)


def _rules_column(rows: Sequence[dict]) -> Callable[[dict], str]:
    """A row's first column: its rules, when the rows cover several protocols; else nothing (one protocol's
    table reads as it always did)."""
    protocols = list(dict.fromkeys(row["rules"] for row in rows))
    if len(protocols) < 2:
        return lambda row: ""
    width = max(len("rules"), *(len(p) for p in protocols))
    return lambda row: f"{row['rules']:<{width}} "


def comparisons(results: Sequence[TrialResult]) -> list[dict]:
    """Per (rules, environment), in first-seen order: the paper's comparisons, the share of B trials
    that took fewer rounds than A's slowest trial and mean B / mean A; beside them A-f / A (what the
    lost explorers cost) and B / A-f (what consensus under a Byzantine member costs). A figure whose
    situations were not run is None; an environment with none of them is left out."""
    groups: dict[tuple[str, str], dict[str, list[int]]] = {}
    by_index: dict[tuple[str, str], dict[str, dict[int, int]]] = {}
    for result in results:
        groups.setdefault((result.rules, result.environment), {}).setdefault(result.situation, []).append(result.rounds)
        by_index.setdefault((result.rules, result.environment), {}).setdefault(result.situation, {})[result.index] = result.rounds
    rows = []
    for (rules, environment), rounds in groups.items():
        mean = {situation: float(np.mean(values)) for situation, values in rounds.items()}
        below = None
        if "A" in rounds and "B" in rounds:
            slowest_a = max(rounds["A"])
            below = round(sum(r < slowest_a for r in rounds["B"]) / len(rounds["B"]), 4)
        row = {"rules": rules, "environment": environment, "b_below_a_max": below, "b_over_a": _ratio(mean, "B", "A"),
               "a_f_over_a": _ratio(mean, "A-f", "A"), "b_over_a_f": _ratio(mean, "B", "A-f"),
               "b_over_a_f_ci95": _paired_ratio_interval(by_index[(rules, environment)], "B", "A-f")}
        if any(row[key] is not None for key in COMPARISONS):
            rows.append(row)
    return rows


BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0  # fixed, so that the interval is part of the run's deterministic output


def _paired_ratio_interval(rounds: dict[str, dict[int, int]], top: str, bottom: str) -> list[float] | None:
    """The percentile bootstrap 95% interval of mean(top) / mean(bottom), resampling trial indices:
    trial i of B and of A-f fly the same world and the same agents' random streams, so they are
    resampled together. None unless both situations ran the same two or more trial indices."""
    if top not in rounds or bottom not in rounds or set(rounds[top]) != set(rounds[bottom]) or len(rounds[top]) < 2:
        return None
    indices = sorted(rounds[top])
    a = np.array([rounds[top][i] for i in indices], dtype=float)
    b = np.array([rounds[bottom][i] for i in indices], dtype=float)
    picks = np.random.default_rng(BOOTSTRAP_SEED).integers(0, len(indices), (BOOTSTRAP_RESAMPLES, len(indices)))
    ratios = a[picks].mean(axis=1) / b[picks].mean(axis=1)
    low, high = np.percentile(ratios, [2.5, 97.5])
    return [round(float(low), 4), round(float(high), 4)]


def _ratio(mean: dict[str, float], top: str, bottom: str) -> float | None:
    return round(mean[top] / mean[bottom], 4) if top in mean and bottom in mean else None  # 4 digits: printed to 2 without double rounding


COMPARISONS = {"b_below_a_max": "B<max A", "b_over_a": "B/A", "a_f_over_a": "A-f/A", "b_over_a_f": "B/A-f"}


def format_comparisons(rows: Sequence[dict]) -> str:
    """The comparisons as a fixed-width table under a one-line title ('' when there are none)."""
    if not rows:
        return ""
    rules = _rules_column(rows)
    header = (f"{rules({'rules': 'rules'})}{'env':<10} " + " ".join(f"{label:>8}" for label in COMPARISONS.values())
              + f" {'95% CI':>11}")
    lines = ["the paper's comparisons (B against A) and the cost of consensus (B against A-f), mean rounds",
             "(95% CI: of B/A-f, a bootstrap over paired trials):", header, "-" * len(header)]
    for row in rows:
        cells = []
        for key in COMPARISONS:
            value = row[key]
            cells.append(f"{'-':>8}" if value is None else f"{value:>8.0%}" if key == "b_below_a_max" else f"{value:>8.2f}")
        interval = row.get("b_over_a_f_ci95")
        cells.append(f"{'-' if interval is None else f'{interval[0]:.2f}-{interval[1]:.2f}':>11}")
        lines.append(f"{rules(row)}{row['environment']:<10} " + " ".join(cells))
    return "\n".join(lines)


def _csv_value(value: object) -> object:
    if isinstance(value, (list, tuple)):
        return ";".join(str(v) for v in value)
    if value is None:
        return ""
    return value


def results_document(results: Sequence[TrialResult], summary: Sequence[dict], parameters: dict) -> dict:
    return {"format": RESULTS_FORMAT, "parameters": parameters, "summary": list(summary), "comparisons": comparisons(results),
            "trials": [r.row() for r in results]}


def write_results(directory: Path, results: Sequence[TrialResult], summary: Sequence[dict], parameters: dict) -> None:
    """results.json (deterministic: sorted keys, no timestamps) and results.csv into `directory`."""
    document = results_document(results, summary, parameters)
    write_json(directory / "results.json", document, "trial results", OSError, indent=1, sort_keys=True)
    with open(directory / "results.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for row in document["trials"]:
            writer.writerow([_csv_value(row[c]) for c in CSV_COLUMNS])


class OutputDirectory:
    """Write into a hidden temporary sibling of `final`, and move it into place only on success:
    a failed or interrupted campaign leaves nothing half-written in --out."""

    def __init__(self, final: str | Path):
        self.final = Path(final)

    def __enter__(self) -> Path:
        parent = self.final.resolve().parent
        parent.mkdir(parents=True, exist_ok=True)
        self.temporary = Path(tempfile.mkdtemp(prefix=f".{self.final.name}.tmp-", dir=parent))
        return self.temporary

    def __exit__(self, kind, value, traceback) -> None:
        if kind is not None:
            shutil.rmtree(self.temporary, ignore_errors=True)
            return
        os.chmod(self.temporary, 0o755)
        if self.final.exists():
            retired = self.final.with_name(f".{self.final.name}.old-{os.getpid()}")
            os.replace(self.final, retired)
            os.replace(self.temporary, self.final)
            shutil.rmtree(retired, ignore_errors=True)
        else:
            os.replace(self.temporary, self.final)
