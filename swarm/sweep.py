"""The Byzantine-fraction sweep: situation B at n agents with k = 0..(n-1)//3 Byzantine members, per protocol.

Each cell (rules, n, k, environment) runs `trials` seeded trials of situation B (k = 0 is the
fault-free swarm of the same size); the summary gives medians, p10/p90 and bootstrap 95%
confidence intervals of the mean and median, the ratio to the BFS lower bound, failures, false
completions, and messages and bytes per agent per round. Seeds derive from the master seed, the
environment and the trial index only, so every cell of one environment flies the same worlds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from infrastructure.figures import DEFAULT_DPI, pyplot, save_figure

from .campaign import trial_specs
from .trial import TrialResult, TrialSpec

BOOTSTRAP_RESAMPLES = 2000


def sweep_specs(base: TrialSpec, ns: Sequence[int], environments: Sequence[str], trials: int, seed: int,
                rules: Sequence[str] = ("hotstuff",)) -> list[TrialSpec]:
    """Every trial of the sweep, in a fixed order (rules, n, k, environment, index): each cell is
    the campaign's own trial list (swarm.campaign.trial_specs) of situation B, so its seeds are the
    campaign's."""
    return [spec for rule in rules for n in ns for k in range((n - 1) // 3 + 1)
            for spec in trial_specs(replace(base, n=n, byzantine=k, rules=rule), trials, environments, ("B",), seed)]


def bootstrap_interval(values: Sequence[float], statistic, seed: int, level: float = 0.95) -> tuple[float, float]:
    """The percentile bootstrap interval of `statistic` (np.mean, np.median) over `values`."""
    data = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    samples = statistic(data[rng.integers(0, len(data), size=(BOOTSTRAP_RESAMPLES, len(data)))], axis=1)
    low, high = np.quantile(samples, [(1 - level) / 2, 1 - (1 - level) / 2])
    return round(float(low), 2), round(float(high), 2)


def summarise_sweep(specs: Sequence[TrialSpec], results: Sequence[TrialResult], seed: int = 0) -> list[dict]:
    """One row per (rules, n, k, environment), in sweep order."""
    groups: dict[tuple, list[TrialResult]] = {}
    for spec, result in zip(specs, results):
        groups.setdefault((spec.rules, spec.n, spec.k, spec.environment), []).append(result)
    rows = []
    for cell, (key, group) in enumerate(groups.items()):
        rules, n, k, environment = key
        rounds = [r.rounds for r in group]
        per_round = [(sum(r.messages_per_agent) / r.n / r.rounds, sum(r.bytes_per_agent) / r.n / r.rounds) for r in group]
        rows.append({
            "rules": rules, "n": n, "k": k, "fraction": round(k / n, 4), "environment": environment, "trials": len(group),
            "median": float(np.median(rounds)), "p10": float(np.percentile(rounds, 10)), "p90": float(np.percentile(rounds, 90)),
            "mean": round(float(np.mean(rounds)), 2),
            "mean_ci95": bootstrap_interval(rounds, np.mean, seed + cell),
            "median_ci95": bootstrap_interval(rounds, np.median, seed + cell),
            "ratio_to_lower_bound": round(float(np.median([r.ratio for r in group])), 3),
            "failure_rate": round(sum(not r.success for r in group) / len(group), 4),
            "false_completions": sum(r.false_completions for r in group),
            "messages_per_agent_round": round(float(np.mean([m for m, _ in per_round])), 2),
            "bytes_per_agent_round": round(float(np.mean([b for _, b in per_round])), 1),
        })
    return rows


def sweep_plot(rows: Sequence[dict], path: str | Path, format: str | None = None, dpi: int = DEFAULT_DPI) -> Path:
    """Median rounds (with the bootstrap 95% interval of the median) against the Byzantine
    fraction k/n: one panel per environment, one line per protocol and swarm size (one colour per
    protocol, one marker per n)."""
    plt = pyplot()
    environments = list(dict.fromkeys(r["environment"] for r in rows))
    figure, axes = plt.subplots(1, len(environments), figsize=(5.2 * len(environments), 4.2), squeeze=False, sharey=True)
    markers = "osD^v<>"
    lines = list(dict.fromkeys((r["rules"], r["n"]) for r in rows))
    protocols = list(dict.fromkeys(rules for rules, _ in lines))
    sizes = list(dict.fromkeys(n for _, n in lines))
    colours = plt.get_cmap("tab10")
    for axis, environment in zip(axes[0], environments):
        for rules, n in lines:
            cells = [r for r in rows if r["environment"] == environment and r["rules"] == rules and r["n"] == n]
            x = [r["fraction"] for r in cells]
            y = [r["median"] for r in cells]
            low = [r["median"] - r["median_ci95"][0] for r in cells]
            high = [r["median_ci95"][1] - r["median"] for r in cells]
            axis.errorbar(x, y, yerr=[low, high], marker=markers[sizes.index(n) % len(markers)], capsize=3,
                          color=colours(protocols.index(rules) % 10), label=f"{rules}, n={n}")
        axis.set_title(environment)
        axis.set_xlabel("Byzantine fraction k/n")
        axis.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("rounds to complete (median, 95% CI)")
    axes[0][-1].legend(fontsize=8, loc="upper left")
    figure.tight_layout()
    return save_figure(figure, path, format, dpi)
