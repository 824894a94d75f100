"""Counterexamples for people: a terminal message-sequence chart and the same chart as a figure (PNG, SVG or PDF)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hotstuff_spec.system import Act, ClientSubmit, Deliver, Drop, FireTimeout, SystemModel
from hotstuff_spec.types import message_view
from infrastructure.figures import DEFAULT_DPI, pyplot, save_figure

from .engine import Trace


def _message_label(message: object) -> str:
    kind = type(message).__name__
    block = getattr(message, "block", None)
    view = message_view(message)
    view = "?" if view is None else view
    if kind == "Proposal":
        tc = getattr(message, "tc", None)  # a two-chain proposal on NEW-VIEWs carries their TC
        certificate = f" tc({max(tc.high_qc_views, default='?')})" if tc is not None and isinstance(tc.high_qc_views, tuple) else ""
        return f"Proposal v{view} {block.id[:6]}{certificate}"
    if kind == "Vote":
        return f"Vote v{view} {block.id[:6]}"
    if kind == "NewView":
        return f"NewView v{view} qc v{message.qc.view}"
    return kind


def node_name(model: SystemModel, node: int) -> str:
    """A node as people name it everywhere: its replica id, primed for a twin (node 4 of n=4 twinning 0 is `0'`)."""
    identity = model.identities[node]
    return f"{identity}'" if model.nodes_of(identity).index(node) > 0 else str(identity)


def _node_names(model: SystemModel) -> list[str]:
    return [node_name(model, node) + ("" if behaviour.honest else f"({behaviour.name})")
            for node, behaviour in enumerate(model.behaviours)]


@dataclass(frozen=True)
class Row:
    """One step of a trace as a chart draws it; src/dst are node indices or None; `view` is the highest
    view an honest replica is in before the step."""

    step: int
    kind: str  # deliver, drop, timeout, submit, act, other
    src: int | None
    dst: int | None
    label: str
    note: str
    committers: tuple[int, ...]
    view: int

    @property
    def to_self(self) -> bool:
        """A message a node sent to itself (a leader's own proposal or vote)."""
        return self.kind in ("deliver", "drop") and self.src == self.dst


def _highest_view(model: SystemModel, state) -> int:
    views = [model.behaviours[node].timer_view(state.nodes[node]) for node in model.honest_nodes]
    return max((v for v in views if v is not None), default=0)


def _rows(model: SystemModel, trace: Trace) -> list[Row]:
    rows = []
    for step, (action, before, after) in enumerate(zip(trace.actions, trace.states, trace.states[1:]), 1):
        notes, committers = [], []
        for node in model.honest_nodes:
            old, new = before.nodes[node], after.nodes[node]
            if len(new.committed) > len(old.committed):
                notes.append(f"{node} commits v{new.committed[-1].view}")
                committers.append(node)
            if new.locked != old.locked:
                notes.append(f"{node} locks v{new.locked.view}")
        common = {"note": "; ".join(notes), "committers": tuple(committers), "view": _highest_view(model, before)}
        if isinstance(action, (Deliver, Drop)):
            envelope = action.envelope
            kind = "deliver" if isinstance(action, Deliver) else "drop"
            label = _message_label(envelope.message) + (" (dropped)" if kind == "drop" else "")
            rows.append(Row(step, kind, envelope.src, envelope.dst, label, **common))
        elif isinstance(action, FireTimeout):
            rows.append(Row(step, "timeout", action.node, action.node, "timeout", **common))
        elif isinstance(action, ClientSubmit):
            rows.append(Row(step, "submit", None, None, f"client submits {action.command!r}", **common))
        elif isinstance(action, Act):
            rows.append(Row(step, "act", action.node, action.node, f"acts {action.choice!r}", **common))
        else:
            rows.append(Row(step, "other", None, None, repr(action), **common))
    return rows


def _partition_of(model: SystemModel, view: int) -> tuple[int, ...] | None:
    """The block label of each node in `view`'s partition, or None (fully connected); from the
    network adversary's per-view `partitions` when it has any (Twins, ByzzFuzz)."""
    partitions = getattr(model.adversary, "partitions", None) or ()
    labels = partitions[view - 1] if 1 <= view <= len(partitions) else None
    return None if labels is None or len(set(labels)) < 2 else tuple(labels)


def _short_names(model: SystemModel) -> list[str]:
    return [name.split("(")[0].strip() for name in _node_names(model)]


def _partition_text(model: SystemModel, labels: tuple[int, ...]) -> str:
    names = _short_names(model)
    blocks = {}
    for node, label in enumerate(labels):
        blocks.setdefault(label, []).append(names[node])
    return " | ".join("{" + " ".join(block) + "}" for block in blocks.values())


def _band_starts(model: SystemModel, rows: list[Row]) -> dict[int, str]:
    """Step -> heading, for each step that runs in a higher view than the one before it (and the
    first step): 'view v', with its partition when the adversary cuts that view."""
    starts, previous = {}, None
    for row in rows:
        if previous is None or row.view > previous:
            labels = _partition_of(model, row.view)
            starts[row.step] = f"view {row.view}" + ("" if labels is None else f", partition {_partition_text(model, labels)}")
        previous = row.view if previous is None else max(previous, row.view)
    return starts


def _violating_step(trace: Trace, violated: str | None, step: int | None) -> int | None:
    """The step to mark: `step`, for a violation that has one (a safety violation; a lasso's
    violation is its whole cycle)."""
    return step if violated is not None and trace.lasso_start is None else None


def _lasso_note(trace: Trace) -> str | None:
    if trace.lasso_start is None:
        return None
    if trace.lasso_start == len(trace):
        return "the run ends here and stutters forever: nothing is enabled"
    return f"steps {trace.lasso_start + 1}..{len(trace)} repeat forever"


def sequence_chart(model: SystemModel, trace: Trace, width: int = 12, violated: str | None = None, step: int | None = None) -> str:
    """One line per step: a lifeline per node, an arrow from sender to receiver (`o->self` a message a
    node sent itself, `~timeout~` a timer firing, `x` a drop), and what changed (commits, locks). A
    line announces each view (and its partition); the violating step and a lasso's cycle are marked."""
    names = _node_names(model)
    marked = _violating_step(trace, violated, step)
    header = "step  " + "".join(name.center(width) for name in names)
    lines = [header, "      " + "".join("|".center(width) for _ in names)]
    bands = _band_starts(model, _rows(model, trace))
    for row in _rows(model, trace):
        if row.step in bands and row.step > 1 or len(bands) > 1 and row.step == 1:
            lines.append(f"      {'-' * 3} {bands[row.step]} " + "-" * max(3, width * len(names) - len(bands[row.step]) - 5))
        src, dst, kind = row.src, row.dst, row.kind
        cells = ["|".center(width) for _ in names]
        if src is not None and dst is not None and src != dst:
            low, high = sorted((src, dst))
            for i in range(low, high + 1):
                cells[i] = "-" * width
            cells[src] = ("o" + "-" * (width // 2)).rjust(width, " ") if src < dst else ("-" * (width // 2) + "o").ljust(width)
            cells[dst] = ("-" * (width // 2 - 1) + ">").ljust(width) if src < dst else ("<" + "-" * (width // 2 - 1)).rjust(width)
            if kind == "drop":
                cells[dst] = "x".center(width)
        elif row.to_self:
            cells[src] = ("o->self" if kind == "deliver" else "x self").center(width)
        elif kind == "timeout":
            cells[src] = "~timeout~".center(width)
        elif src is not None:
            cells[src] = ("[" + kind[:width - 2] + "]").center(width)
        marker = ""
        if trace.lasso_start is not None and row.step == trace.lasso_start + 1:
            marker = "  <- cycle starts"
        if row.step == marked:
            marker += f"  <== {violated} violated"
        lines.append(f"{row.step:>4}  " + "".join(cells) + f"  {row.label}" + (f"  [{row.note}]" if row.note else "") + marker)
    note = _lasso_note(trace)
    if note:
        lines.append(f"      ({note})")
    return "\n".join(lines)


# Figure colours: one per message kind; the glyphs differ by shape too, so the chart reads in grey.
MESSAGE_COLOURS = {"Proposal": "#1f5fa8", "Vote": "#2e8b57", "NewView": "#8e44ad"}
OTHER_COLOUR, DROP_MARK, TIMEOUT_COLOUR, COMMIT_COLOUR = "#333333", "#c0151b", "#e08214", "#ffd21f"
VIOLATION_COLOUR, LOOP_COLOUR, BYZANTINE_COLOUR = "#c0151b", "#7b3294", "#a01010"
# Solid tints, not transparency: every SVG and PDF viewer draws them alike.
BLOCK_COLOURS = ("#7fcdb5", "#f0a36b", "#b1aedb", "#f39ac6", "#a8d08a")
VIOLATION_BAND = "#f7d6d6"
# Layout in inches.
ROW, COLUMN, CHAR = 0.22, 0.78, 0.056  # a step's height, a node's width, a monospaced character at 6.5 pt


def _hourglass():
    """A timer's glyph: two triangles point to point."""
    from matplotlib.path import Path as MarkerPath

    return MarkerPath([(-0.7, 1), (0.7, 1), (-0.7, -1), (0.7, -1), (-0.7, 1)], closed=True)


def chart_figure(model: SystemModel, trace: Trace, path: str | Path, title: str = "", violated: str | None = None,
                 step: int | None = None, format: str | None = None, dpi: int = DEFAULT_DPI) -> Path:
    """The message-sequence chart as a figure: lifelines, one arrow per delivered (dashed: dropped)
    message, a loop for a message a node sent itself, an hourglass for a timeout, a star for a commit;
    bands per view with its partition's blocks as lifeline colours; the violating `step` in red; a
    lasso's cycle, or its stutter, drawn as a loop. Written as `format` (default: the suffix of `path`, else png). Returns the file written."""
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import FancyArrowPatch, Patch, Rectangle

    names, rows = _node_names(model), _rows(model, trace)
    marked = _violating_step(trace, violated, step)
    lasso_note = _lasso_note(trace)
    bands = _band_starts(model, rows)
    texts = {row.step: row.label + (f"  [{row.note}]" if row.note else "") + (f"   \u25c0 {violated} violated" if row.step == marked else "")
             for row in rows}
    text_width = max([2.2] + [CHAR * (len(t) + 4) for t in texts.values()] + [CHAR * (len(lasso_note or "") + 3)])
    band_width = max([0.75] + [CHAR * 0.9 * len(h) / 2 for h in bands.values()])  # a heading wraps onto two lines
    step_x = band_width + 0.45
    loop_x = step_x + 0.2
    node_x = [loop_x + 0.45 + COLUMN * i for i in range(len(names))]
    text_x = node_x[-1] + 0.4
    width = text_x + text_width
    # chart coordinates are inches from the top of the chart, below the title and the legend; a Byzantine node's name takes two lines
    header_y = 0.22 if len(model.honest_nodes) == len(names) else 0.35
    first_y = header_y + 0.15
    y_of = {row.step: first_y + ROW * (row.step - 1) for row in rows}
    last_y = first_y + ROW * (len(rows) - 1 + (1 if lasso_note else 0))
    height = last_y + 0.35

    figure = plt.figure(figsize=(width, height))  # grown by the title and legend at the end
    axis = figure.add_axes((0, 0, 1, 1))
    axis.set_xlim(0, width)
    axis.set_ylim(height, 0)
    axis.axis("off")
    mono = {"family": "monospace", "size": 6.5}  # the monospace list of infrastructure.figures.STYLE, ending in the generic name
    seen = set()  # which glyph classes the chart shows: the legend lists those

    # view bands, their headings, and partitions as lifeline colours
    starts = sorted(bands)
    partitioned_rows = {}
    for index, first in enumerate(starts):
        end = starts[index + 1] - 1 if index + 1 < len(starts) else len(rows)
        top, bottom = y_of[first] - ROW / 2, y_of[end] + ROW / 2
        if index % 2:
            axis.add_patch(Rectangle((0, top), width, bottom - top, facecolor="#f3f3f3", edgecolor="none", zorder=0))
        if index:
            axis.plot([0.05, width - 0.05], [top, top], color="#777777", linestyle=(0, (4, 3)), linewidth=0.7, zorder=1)
            seen.add("view")
        heading, _, partition = bands[first].partition(", partition ")
        axis.text(0.08, top + 0.04, heading + (f"\npartition\n{partition}" if partition else ""), va="top", ha="left",
                  fontsize=6.5, color="#444444", fontweight="bold", linespacing=1.15)
        labels = _partition_of(model, rows[first - 1].view)
        if labels is not None:
            seen.add("partition")
            for step_number in range(first, end + 1):
                partitioned_rows[step_number] = labels

    # lifelines
    for node, (x, name) in enumerate(zip(node_x, names)):
        honest = node in model.honest_nodes
        short, _, behaviour = name.partition("(")  # a Byzantine node's behaviour on a line of its own
        axis.text(x, header_y, short.strip() + (f"\n({behaviour}" if behaviour else ""), ha="center", va="bottom", fontsize=7,
                  fontweight="bold", color="#222222" if honest else BYZANTINE_COLOUR, linespacing=1.1)
        if not honest:
            seen.add("byzantine")
        end = last_y + (ROW / 2 if not lasso_note else -ROW / 2)
        axis.plot([x, x], [header_y + 0.05, end], color="#9a9a9a", linewidth=0.8, zorder=1)
        if lasso_note:  # the run goes on: the lifelines trail off
            axis.plot([x, x], [end, last_y + ROW / 2], color="#9a9a9a", linewidth=0.8, linestyle=":", zorder=1)
        for step_number, labels in partitioned_rows.items():
            y = y_of[step_number]
            axis.plot([x, x], [y - ROW / 2, y + ROW / 2], color=BLOCK_COLOURS[labels[node] % len(BLOCK_COLOURS)], linewidth=2.4,
                      solid_capstyle="butt", zorder=1)

    # the steps
    for row in rows:
        y = y_of[row.step]
        colour = MESSAGE_COLOURS.get(row.label.split(" ")[0], OTHER_COLOUR)
        if row.step == marked:
            axis.add_patch(Rectangle((0, y - ROW / 2), width, ROW, facecolor=VIOLATION_BAND, edgecolor="none", zorder=0))
            seen.add("violation")
        in_cycle = trace.lasso_start is not None and row.step > trace.lasso_start
        number_colour = VIOLATION_COLOUR if row.step == marked else LOOP_COLOUR if in_cycle else "#555555"
        axis.text(step_x, y, str(row.step), ha="right", va="center", color=number_colour, **mono)
        if row.src is not None and row.dst is not None and not row.to_self and row.kind in ("deliver", "drop"):
            x0, x1 = node_x[row.src], node_x[row.dst]
            seen.add(row.label.split(" ")[0] if colour != OTHER_COLOUR else "message")
            if row.kind == "drop":
                cut = x0 + 0.7 * (x1 - x0)
                axis.plot([x0, cut], [y, y], color=colour, linewidth=1.0, linestyle=(0, (3, 2)), zorder=3)
                axis.plot(cut, y, "x", color=DROP_MARK, markersize=5, markeredgewidth=1.4, zorder=4)
                seen.add("drop")
            else:
                axis.add_patch(FancyArrowPatch((x0, y), (x1, y), arrowstyle="-|>", mutation_scale=7, color=colour, linewidth=1.0,
                                               shrinkA=0, shrinkB=1, zorder=3))
            axis.plot(x0, y, "o", color=colour, markersize=2.5, zorder=4)
        elif row.to_self:
            x = node_x[row.src]
            axis.add_patch(FancyArrowPatch((x + 0.02, y - 0.065), (x + 0.02, y + 0.065), connectionstyle="arc3,rad=-1.6",
                                           arrowstyle="-|>", mutation_scale=5, color=colour, linewidth=0.9, shrinkA=0, shrinkB=0,
                                           linestyle="-" if row.kind == "deliver" else (0, (2, 1.5)), zorder=3))
            seen.add("self")
            seen.add(row.label.split(" ")[0] if colour != OTHER_COLOUR else "message")
            if row.kind == "drop":
                axis.plot(x + 0.14, y, "x", color=DROP_MARK, markersize=4, markeredgewidth=1.2, zorder=4)
                seen.add("drop")
        elif row.kind == "timeout":
            axis.plot(node_x[row.src], y, marker=_hourglass(), color=TIMEOUT_COLOUR, markeredgecolor="#6b3d00", markeredgewidth=0.5,
                      markersize=7, linestyle="none", zorder=4)
            seen.add("timeout")
        elif row.kind == "act":
            axis.plot(node_x[row.src], y, "s", color=BYZANTINE_COLOUR, markersize=4.5, zorder=4)
            seen.add("act")
        elif row.kind == "submit":
            axis.plot(node_x[0] - 0.3, y, ">", color="#555555", markersize=5, zorder=4)
            seen.add("submit")
        for node in row.committers:  # beside the lifeline, on the side away from the arrow that came in
            side = -1 if row.src is not None and row.src > node else 1
            axis.plot(node_x[node] + side * 0.13, y, "*", color=COMMIT_COLOUR, markeredgecolor="black", markeredgewidth=0.5,
                      markersize=8, zorder=5)
            seen.add("commit")
        axis.text(text_x, y, texts[row.step], ha="left", va="center", color=VIOLATION_COLOUR if row.step == marked else "#222222",
                  fontweight="bold" if row.step == marked else "normal", **mono)
        # an invisible box per step, named in the SVG (id "step-N"): a viewer can find and mark the step
        step_box = Rectangle((0, y - ROW / 2), width, ROW, facecolor="none", edgecolor="none", zorder=0)
        step_box.set_gid(f"step-{row.step}")
        axis.add_patch(step_box)

    # the lasso: its cycle goes back up to its first step, or the last state stutters
    if lasso_note:
        seen.add("loop")
        end_y = last_y
        axis.text(text_x, end_y, "\u21ba " + lasso_note, ha="left", va="center", color=LOOP_COLOUR, fontweight="bold", **mono)
        if trace.lasso_start < len(trace):
            top, bottom = y_of[trace.lasso_start + 1], y_of[len(trace)]
            axis.plot([loop_x, loop_x], [top, bottom], color=LOOP_COLOUR, linewidth=1.2)
            axis.add_patch(FancyArrowPatch((loop_x, bottom), (loop_x + 0.001, top - 0.06), connectionstyle="arc3,rad=0.35",
                                           arrowstyle="-|>", mutation_scale=8, color=LOOP_COLOUR, linewidth=1.2, zorder=4))
        else:  # the last state steps to itself
            axis.text(loop_x, end_y, "\u21ba", ha="center", va="center", fontsize=13, color=LOOP_COLOUR, fontweight="bold")

    legend = {
        "Proposal": Line2D([], [], color=MESSAGE_COLOURS["Proposal"], marker=">", markersize=4, label="proposal"),
        "Vote": Line2D([], [], color=MESSAGE_COLOURS["Vote"], marker=">", markersize=4, label="vote"),
        "NewView": Line2D([], [], color=MESSAGE_COLOURS["NewView"], marker=">", markersize=4, label="new-view"),
        "message": Line2D([], [], color=OTHER_COLOUR, marker=">", markersize=4, label="other message"),
        "drop": Line2D([], [], color="#555555", linestyle=(0, (3, 2)), marker="x", markeredgecolor=DROP_MARK, markevery=[1],
                       markersize=5, label="dropped message"),
        "self": Line2D([], [], color="#555555", marker=r"$\circlearrowleft$", linestyle="none", markersize=8,
                       label="sent to itself"),
        "timeout": Line2D([], [], marker=_hourglass(), color=TIMEOUT_COLOUR, markeredgecolor="#6b3d00", markeredgewidth=0.5,
                          linestyle="none", markersize=7, label="timeout"),
        "act": Line2D([], [], marker="s", color=BYZANTINE_COLOUR, linestyle="none", markersize=4.5, label="Byzantine act"),
        "submit": Line2D([], [], marker=">", color="#555555", linestyle="none", markersize=5, label="client submits"),
        "commit": Line2D([], [], marker="*", color=COMMIT_COLOUR, markeredgecolor="black", markeredgewidth=0.5, linestyle="none",
                         markersize=8, label="commit"),
        "view": Line2D([], [], color="#777777", linestyle=(0, (4, 3)), linewidth=0.7, label="view boundary"),
        "partition": Patch(facecolor=BLOCK_COLOURS[0], label="partition block (lifeline colour)"),
        "violation": Patch(facecolor=VIOLATION_BAND, edgecolor=VIOLATION_COLOUR, linewidth=0.5, label=f"violating step ({violated})"),
        "loop": Line2D([], [], color=LOOP_COLOUR, marker=r"$\circlearrowleft$", linestyle="none", markersize=8,
                       label="lasso: loops forever"),
        "byzantine": Line2D([], [], color=BYZANTINE_COLOUR, marker=r"$\mathbf{n}$", linestyle="none", markersize=6,
                            label="Byzantine node (red name)"),
    }
    handles = [handle for key, handle in legend.items() if key in seen]
    columns = max(1, min(len(handles), int(width / 1.45)))
    title_height = 0.3 if title else 0.0
    top = 0.1 + title_height + 0.19 * -(-len(handles) // columns)
    total = top + height
    figure.set_size_inches(width, total)
    axis.set_position((0, 0, 1, height / total))
    if handles:
        figure.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 1 - (0.05 + title_height) / total), ncol=columns,
                      frameon=False, fontsize=6.5, handlelength=2.2, columnspacing=1.2, borderaxespad=0)
    if title:
        size = min(8.5, 72 * 0.95 * width / (0.62 * len(title)))  # a bold character is about 0.62 em wide: shrink a long title to fit
        figure.text(0.5, 1 - 0.18 / total, title, ha="center", va="center", fontsize=size, fontweight="bold")
    return save_figure(figure, path, format, dpi)
