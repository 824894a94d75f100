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
    fraction k/n: small multiples, one panel per environment (rows) and swarm size (columns), one
    line per protocol in each, nudged sideways so that their intervals do not hide each other, and
    one legend for the figure."""
    plt = pyplot()
    environments = list(dict.fromkeys(r["environment"] for r in rows))
    sizes = list(dict.fromkeys(r["n"] for r in rows))
    protocols = list(dict.fromkeys(r["rules"] for r in rows))
    figure, axes = plt.subplots(len(environments), len(sizes), figsize=(2.9 * len(sizes) + 0.6, 2.6 * len(environments) + 0.8),
                                squeeze=False, sharey=True, sharex=True)
    markers = "osD^v<>"
    colours = plt.get_cmap("tab10")
    nudge = 0.012  # of k/n between neighbouring protocols: less than the smallest step of k/n (1/13)
    for row, environment in enumerate(environments):
        for column, n in enumerate(sizes):
            axis = axes[row][column]
            for index, rules in enumerate(protocols):
                cells = sorted((r for r in rows if r["environment"] == environment and r["rules"] == rules and r["n"] == n),
                               key=lambda r: r["fraction"])
                if not cells:
                    continue
                offset = (index - (len(protocols) - 1) / 2) * nudge
                x = [r["fraction"] + offset for r in cells]
                y = [r["median"] for r in cells]
                low = [r["median"] - r["median_ci95"][0] for r in cells]
                high = [r["median_ci95"][1] - r["median"] for r in cells]
                axis.errorbar(x, y, yerr=[low, high], marker=markers[index % len(markers)], markersize=4, capsize=2,
                              linewidth=1.2, elinewidth=0.8, color=colours(index % 10), label=rules)
            axis.set_title(f"{environment}, n={n}", fontsize=9)
            axis.grid(True, alpha=0.3)
            if row == len(environments) - 1:
                axis.set_xlabel("Byzantine fraction k/n", fontsize=8)
        axes[row][0].set_ylabel("rounds (median, 95% CI)", fontsize=8)
    handles, labels = axes[0][0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower center", ncol=max(1, len(protocols)), fontsize=8, frameon=False)
    figure.tight_layout(rect=(0, 0.07, 1, 1))
    return save_figure(figure, path, format, dpi)
