"""Counterexamples for people: a terminal message-sequence chart and an SVG picture of a trace."""

from __future__ import annotations

from html import escape

from hotstuff_spec.system import Act, ClientSubmit, Deliver, Drop, FireTimeout, SystemModel
from hotstuff_spec.types import message_view

from .engine import Trace


def _message_label(message: object) -> str:
    kind = type(message).__name__
    block = getattr(message, "block", None)
    view = message_view(message)
    view = "?" if view is None else view
    if kind == "Proposal":
        return f"Proposal v{view} {block.id[:6]}"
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


def _rows(model: SystemModel, trace: Trace):
    """(step, kind, src, dst, label, annotation) per step; src/dst are node indices or None."""
    rows = []
    for step, (action, before, after) in enumerate(zip(trace.actions, trace.states, trace.states[1:]), 1):
        notes = []
        for node in model.honest_nodes:
            old, new = before.nodes[node], after.nodes[node]
            if len(new.committed) > len(old.committed):
                notes.append(f"{node} commits v{new.committed[-1].view}")
            if new.locked != old.locked:
                notes.append(f"{node} locks v{new.locked.view}")
        note = "; ".join(notes)
        if isinstance(action, (Deliver, Drop)):
            envelope = action.envelope
            kind = "deliver" if isinstance(action, Deliver) else "drop"
            rows.append((step, kind, envelope.src, envelope.dst, _message_label(envelope.message), note))
        elif isinstance(action, FireTimeout):
            rows.append((step, "timeout", action.node, action.node, "timeout", note))
        elif isinstance(action, ClientSubmit):
            rows.append((step, "submit", None, None, f"client submits {action.command!r}", note))
        elif isinstance(action, Act):
            rows.append((step, "act", action.node, action.node, f"acts {action.choice!r}", note))
        else:
            rows.append((step, "other", None, None, repr(action), note))
    return rows


def sequence_chart(model: SystemModel, trace: Trace, width: int = 12) -> str:
    """One line per step: a lifeline per node, an arrow from sender to receiver, and what changed
    (commits, locks). The lasso's cycle, if any, is marked."""
    names = _node_names(model)
    header = "step  " + "".join(name.center(width) for name in names)
    lines = [header, "      " + "".join("|".center(width) for _ in names)]
    for step, kind, src, dst, label, note in _rows(model, trace):
        cells = ["|".center(width) for _ in names]
        if src is not None and dst is not None and src != dst:
            low, high = sorted((src, dst))
            for i in range(low, high + 1):
                cells[i] = "-" * width
            cells[src] = ("o" + "-" * (width // 2)).rjust(width, " ") if src < dst else ("-" * (width // 2) + "o").ljust(width)
            cells[dst] = ("-" * (width // 2 - 1) + ">").ljust(width) if src < dst else ("<" + "-" * (width // 2 - 1)).rjust(width)
            if kind == "drop":
                cells[dst] = "x".center(width)
        elif src is not None:
            cells[src] = ("[" + kind[:width - 2] + "]").center(width)
        marker = ""
        if trace.lasso_start is not None and step == trace.lasso_start + 1:
            marker = "  <- cycle starts"
        lines.append(f"{step:>4}  " + "".join(cells) + f"  {label}" + (f"  [{note}]" if note else "") + marker)
    if trace.lasso_start is not None:
        if trace.lasso_start == len(trace):
            lines.append("      (the run ends here and stutters forever: nothing is enabled)")
        else:
            lines.append(f"      (steps {trace.lasso_start + 1}..{len(trace)} repeat forever)")
    return "\n".join(lines)


def svg_chart(model: SystemModel, trace: Trace, title: str = "") -> str:
    """The same chart as an SVG document (no dependencies; deterministic text)."""
    names = _node_names(model)
    rows = _rows(model, trace)
    column, row_height, top, left = 120, 22, 60, 40
    width = left + column * len(names) + 420
    height = top + row_height * (len(rows) + 1) + 20
    x = [left + column * i + column // 2 for i in range(len(names))]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="monospace" font-size="12">',
           '<defs><marker id="arrow" markerWidth="8" markerHeight="8" refX="8" refY="4" orient="auto">'
           '<path d="M0,0 L8,4 L0,8 z" fill="#333"/></marker></defs>',
           f'<text x="{left}" y="20" font-size="14" font-weight="bold">{escape(title)}</text>']
    for i, name in enumerate(names):
        out.append(f'<text x="{x[i]}" y="{top - 15}" text-anchor="middle" font-weight="bold">{escape(name)}</text>')
        out.append(f'<line x1="{x[i]}" y1="{top - 8}" x2="{x[i]}" y2="{height - 10}" stroke="#999" stroke-dasharray="4,3"/>')
    for index, (step, kind, src, dst, label, note) in enumerate(rows):
        y = top + row_height * (index + 1)
        in_cycle = trace.lasso_start is not None and step > trace.lasso_start
        colour = "#c00" if in_cycle else ("#888" if kind == "drop" else "#333")
        out.append(f'<text x="5" y="{y + 4}">{step}</text>')
        if src is not None and dst is not None and src != dst:
            out.append(f'<line x1="{x[src]}" y1="{y}" x2="{x[dst]}" y2="{y}" stroke="{colour}" marker-end="url(#arrow)"/>')
        elif src is not None:
            out.append(f'<circle cx="{x[src]}" cy="{y}" r="5" fill="{colour}"/>')
        text = label + (f"  [{note}]" if note else "")
        out.append(f'<text x="{left + column * len(names) + 10}" y="{y + 4}" fill="{colour}">{escape(text)}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def write_svg(model: SystemModel, trace: Trace, path, title: str = "") -> None:
    with open(path, "w") as handle:
        handle.write(svg_chart(model, trace, title))
