"""Figures of the swarm trials: the rounds box plot of a campaign (like the paper's Fig. 3) and one trial's map."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from infrastructure.figures import DEFAULT_DPI, pyplot, save_figure

from .mapping import UNMARKED
from .trial import TrialResult
from .world import World

SITUATION_LABELS = {"A": "A: no Byzantine", "A-f": "A-f: B's regular\nagents alone", "B": "B: Byzantine,\nconsensus",
                    "C": "C: Byzantine,\nno consensus"}
# One fill per situation, the same in every panel; pale, so the median and the markers read on top.
SITUATION_FILLS = {"A": "#cfe3f3", "A-f": "#e4eef7", "B": "#d9ecd0", "C": "#f6d5cf"}
MEDIAN, MEAN, OUTLIER, FAILED, BOUND = "#202020", "#1f5fa8", "#606060", "#c0151b", "#7a7a7a"

# Map cell classes: the c-marks get a pale sequential colour map so that the agents' tracks, in
# saturated colours with a white halo, stand out on every cell.
OBSTACLE, UNMARKED_FREE, UNREACHABLE = "#2b2b2b", "#ffffff", "#d4d4d4"
MARK_COLOURS = ("#f7fbff", "#9ecae1")  # c-mark 0 .. highest c-mark (a light blue ramp)
TRACK_COLOURS = ("#d62728", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#2ca02c", "#7f7f7f", "#000000")
START_COLOUR, TARGET_COLOUR = "#ffffff", "#ffd21f"


def box_plot(results: Sequence[TrialResult], path: str | Path, title: str = "", format: str | None = None,
             dpi: int = DEFAULT_DPI) -> Path:
    """One panel per environment on one shared rounds axis, one box per situation (per protocol and
    situation when the results cover several); each failed trial a cross and each box its failure
    rate; the failure bound dashed. Returns the file written."""
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    environments = list(dict.fromkeys(r.environment for r in results))
    boxes_of = list(dict.fromkeys((r.rules, r.situation) for r in results))
    several = len({rules for rules, _ in boxes_of}) > 1
    situations = [situation for _, situation in boxes_of]
    width = max(3.4, 0.95 * len(situations) + 0.9) * len(environments)
    width = max(width, 4.6)  # room for the legend below a single narrow panel
    figure, axes = plt.subplots(1, len(environments), figsize=(width, 3.5), sharey=True, squeeze=False,
                                layout="constrained")
    highest = max(max(r.rounds for r in results), max(r.bound for r in results))
    for axis, environment in zip(axes[0], environments):
        groups = [[r for r in results if r.environment == environment and (r.rules, r.situation) == box] for box in boxes_of]
        labels = [f"{rules}\n{s}" if several else SITUATION_LABELS.get(s, s) for rules, s in boxes_of]
        boxes = axis.boxplot(
            [[r.rounds for r in group] for group in groups], tick_labels=labels,
            showmeans=True, patch_artist=True, widths=0.55,
            medianprops={"color": MEDIAN, "linewidth": 1.6},
            meanprops={"marker": "D", "markerfacecolor": "white", "markeredgecolor": MEAN, "markersize": 4.5},
            flierprops={"marker": "o", "markerfacecolor": "none", "markeredgecolor": OUTLIER, "markersize": 4},
            whiskerprops={"color": "#404040"}, capprops={"color": "#404040"}, boxprops={"edgecolor": "#404040"})
        for patch, situation in zip(boxes["boxes"], situations):
            patch.set_facecolor(SITUATION_FILLS.get(situation, "#e8e8e8"))
        for position, group in enumerate(groups, 1):
            failed = [r.rounds for r in group if not r.success]
            if failed:  # spread evenly across the box so that crosses at the same height stay countable
                spread = np.linspace(-0.18, 0.18, len(failed)) if len(failed) > 1 else np.zeros(1)
                axis.plot(position + spread, failed, "x", color=FAILED, markersize=4, markeredgewidth=1.1, zorder=4)
            rate = len(failed) / len(group) if group else 0.0
            axis.text(position, 1.0, f"failed {len(failed)}/{len(group)}\n({rate:.0%})", transform=axis.get_xaxis_transform(),
                      ha="center", va="bottom", fontsize=7, color=FAILED if failed else "#404040")
        bounds = sorted({r.bound for r in results if r.environment == environment})
        axis.axhline(bounds[-1], linestyle="--", color=BOUND, linewidth=1, zorder=1)
        label = f"failure bound {bounds[0]}" if len(bounds) == 1 else f"failure bounds {bounds[0]}..{bounds[-1]} (2x reachable cells)"
        axis.text(0.02, bounds[-1], label, transform=axis.get_yaxis_transform(), va="bottom", fontsize=6.5, color=BOUND)
        axis.set_title(f"environment: {environment}", pad=24)
        axis.grid(axis="y", color="#e6e6e6", linewidth=0.6)
        axis.set_axisbelow(True)
    axes[0][0].set_ylim(0, highest * 1.06)
    axes[0][0].set_ylabel("rounds to complete the task")
    legend = [
        Patch(facecolor="#eeeeee", edgecolor="#404040", label="quartiles (box)"),
        Line2D([], [], color=MEDIAN, linewidth=1.6, label="median"),
        Line2D([], [], linestyle="none", marker="D", markerfacecolor="white", markeredgecolor=MEAN, markersize=4.5, label="mean"),
        Line2D([], [], color="#404040", marker="_", markersize=8, label="whiskers: 1.5 IQR"),
        Line2D([], [], linestyle="none", marker="o", markerfacecolor="none", markeredgecolor=OUTLIER, markersize=4, label="outlier"),
        Line2D([], [], linestyle="none", marker="x", color=FAILED, markersize=4, markeredgewidth=1.1,
               label="failed trial (rounds when stopped)"),
        Line2D([], [], linestyle="--", color=BOUND, linewidth=1, label="failure bound"),
    ]
    figure.legend(handles=legend, loc="outside lower center", ncol=4 if width >= 6.8 else 2, frameon=False, fontsize=7)
    if title:
        figure.suptitle(title, fontsize=9)
    return save_figure(figure, path, format, dpi)


def reachable_cells(world: World) -> set[int]:
    """Indices of the free cells reachable from the start (4-neighbour moves)."""
    start = world.index(world.start)
    seen, queue = {start}, deque([start])
    while queue:
        for neighbour in world.neighbours[queue.popleft()]:
            if neighbour not in seen:
                seen.add(neighbour)
                queue.append(neighbour)
    return seen


def map_plot(result: TrialResult, world: World, path: str | Path, format: str | None = None, dpi: int = DEFAULT_DPI) -> Path:
    """The cells (obstacle, unmarked, unreachable, or the c-mark a regular agent's replica holds),
    start, target and every agent's track and final position. Returns the file written."""
    plt = pyplot()
    from matplotlib import patheffects
    from matplotlib.colors import LinearSegmentedColormap, ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.ticker import MaxNLocator, MultipleLocator

    height, width = world.height, world.width
    reachable = reachable_cells(world)
    classes = np.zeros(width * height)  # 0 obstacle, 1 unmarked, 2 unreachable free cell, nan: marked
    marks = np.full(width * height, np.nan)
    for index, (free, mark) in enumerate(zip(world.free, result.final_marks)):
        if not free:
            classes[index] = 0
        elif mark != UNMARKED:
            classes[index], marks[index] = np.nan, mark
        else:
            classes[index] = 1 if index in reachable else 2
    classes, marks = classes.reshape(height, width), marks.reshape(height, width)

    side = 5.2 if max(width, height) <= 30 else 6.4
    figure, axis = plt.subplots(figsize=(side * width / max(width, height) + 2.2, side * height / max(width, height) + 1.3),
                                layout="constrained")
    edges_x, edges_y = np.arange(width + 1) - 0.5, np.arange(height + 1) - 0.5
    grid_line = {"edgecolors": "#ffffff", "linewidth": 0.3} if max(width, height) <= 25 else {}  # cell edges while cells are large
    axis.pcolormesh(edges_x, edges_y, np.ma.masked_invalid(classes), cmap=ListedColormap([OBSTACLE, UNMARKED_FREE, UNREACHABLE]),
                    vmin=-0.5, vmax=2.5, **grid_line)
    ramp = LinearSegmentedColormap.from_list("c-marks", MARK_COLOURS)
    highest = int(np.nanmax(marks)) if np.isfinite(marks).any() else 1
    image = axis.pcolormesh(edges_x, edges_y, np.ma.masked_invalid(marks), cmap=ramp, vmin=0, vmax=max(highest, 1), **grid_line)

    halo = [patheffects.Stroke(linewidth=3.2, foreground="white"), patheffects.Normal()]
    byzantine = set(result.byzantine_agents)
    handles = []
    for index, cells in enumerate(result.tracks):
        colour = TRACK_COLOURS[index % len(TRACK_COLOURS)]
        offset = (index - (len(result.tracks) - 1) / 2) * 0.08  # separate overlapping tracks a little
        cols = [c + offset for _, c in cells]
        rows = [r + offset for r, _ in cells]
        style = "--" if index in byzantine else "-"
        axis.plot(cols, rows, color=colour, linewidth=1.3, linestyle=style, path_effects=halo, solid_capstyle="round", zorder=3)
        axis.plot(cols[-1], rows[-1], "o", color=colour, markeredgecolor="black", markeredgewidth=0.6, markersize=5, zorder=5)
        handles.append(Line2D([], [], color=colour, linewidth=1.3, linestyle=style,
                              label=f"agent {index}" + (" (Byzantine)" if index in byzantine else "")))
    axis.plot(world.start[1], world.start[0], "s", color=START_COLOUR, markeredgecolor="black", markersize=8, zorder=6)
    axis.plot(world.target[1], world.target[0], "*", color=TARGET_COLOUR, markeredgecolor="black", markersize=13, zorder=6)

    handles += [
        Line2D([], [], linestyle="none", marker="o", color="#bbbbbb", markeredgecolor="black", markeredgewidth=0.6, markersize=5,
               label="final position"),
        Line2D([], [], linestyle="none", marker="s", color=START_COLOUR, markeredgecolor="black", markersize=7, label="start (home)"),
        Line2D([], [], linestyle="none", marker="*", color=TARGET_COLOUR, markeredgecolor="black", markersize=11, label="target"),
        Patch(facecolor=MARK_COLOURS[1], edgecolor="#999999", label="marked (shade: c-mark)"),
        Patch(facecolor=UNMARKED_FREE, edgecolor="#999999", label="unmarked"),
        Patch(facecolor=OBSTACLE, edgecolor="#999999", label="obstacle"),
    ]
    if (classes == 2).any():
        handles.append(Patch(facecolor=UNREACHABLE, edgecolor="#999999", label="free, unreachable"))
    axis.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0, frameon=False)
    bar = figure.colorbar(image, ax=axis, location="bottom", shrink=0.6, aspect=30, pad=0.02)
    bar.set_label("c-mark of a regular agent's replica (BFS distance from home)")
    bar.ax.xaxis.set_major_locator(MaxNLocator(integer=True))

    for ticks in (axis.xaxis, axis.yaxis):
        ticks.set_major_locator(MaxNLocator(integer=True, steps=[1, 2, 5, 10]))
        ticks.set_minor_locator(MultipleLocator(1))
    axis.set_xlim(-0.5, width - 0.5)
    axis.set_ylim(-0.5, height - 0.5)
    axis.set_aspect("equal")
    axis.tick_params(which="minor", length=0)
    outcome = f"done in {result.rounds} rounds" if result.success else f"FAILED after {result.rounds} rounds"
    axis.set_title(f"{result.environment}, situation {SITUATION_LABELS.get(result.situation, result.situation).replace(chr(10), ' ')}, "
                   f"trial {result.index}: {outcome} (lower bound {result.lower_bound})")
    axis.set_xlabel("column (east), cells")
    axis.set_ylabel("row (north), cells")
    return save_figure(figure, path, format, dpi)
