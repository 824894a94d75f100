"""JSON views for the browser explorer: a saved schedule step by step, an interactive walk, an audit, a trial.

Every state shown is computed here by the spec's own `apply` (via the replay of model_check), never
in the page: the page only draws what these functions return. Each view is a plain dict of
JSON-able values, so the views are tested without a browser.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from pathlib import Path

from adversaries.scenario import Schedule, describe_event
from hotstuff_spec.properties import SAFETY, violations
from hotstuff_spec.replica import ReplicaState

MAX_FIELD_TEXT = 160  # a state field longer than this is cut in the page (the JSON says so)


class ViewError(ValueError):
    """A request the views cannot answer: a malformed file, a path that is not served, a bad step."""


# ----------------------------------------------------------------------------- node states


def _block(block) -> str:
    return "genesis" if block.view == 0 else f"v{block.view} {block.id[:6]}"


def node_fields(state: object) -> dict[str, str]:
    """One node's state as named, readable fields: a replica's view, lock, qc_high, last voted view
    and committed chain; any other node state (a Byzantine strategy's) field by field."""
    if isinstance(state, ReplicaState):
        return {
            "view": str(state.view),
            "lock": _block(state.locked),
            "qc_high": f"QC v{state.qc_high.view} ({_block(state.qc_high.block)})",
            "last voted view": str(state.last_voted_view),
            "committed": " → ".join(_block(b) for b in state.committed) or "(none)",
            "votes held": _votes(state.votes),
            "new-views held": ", ".join(f"v{v} from {s}" for v, s in sorted(state.new_views)) or "(none)",
            "proposed in view": str(state.proposed_view) if state.proposed_view else "(none)",
        }
    for wrapper in ("core", "inner"):  # a Byzantine strategy's state around a replica's: both shown
        inner = getattr(state, wrapper, None)
        if isinstance(inner, ReplicaState):
            extra = {name: value for name, value in generic_fields(state).items() if name != wrapper}
            return node_fields(inner) | {f"strategy {name}": value for name, value in extra.items()}
    return generic_fields(state)


def _votes(votes) -> str:
    """A leader's collected votes, per block: "2 for v1 c9fff3"."""
    voters: dict = {}
    for block, _key, voter in votes:
        voters.setdefault(block, set()).add(voter)
    return "; ".join(f"{len(v)} for {_block(b)}" for b, v in sorted(voters.items(), key=lambda i: (i[0].view, i[0].id))) or "(none)"


def generic_fields(state: object) -> dict[str, str]:
    """Any state by field, as model_check.trace_view shows it (dataclass, NamedTuple, dict, tuple), each cut for the page."""
    from model_check.trace_view import fields_of, show

    return {name: _cut(show(value)) for name, value in fields_of(state).items()}


def _cut(text: str) -> str:
    return text if len(text) <= MAX_FIELD_TEXT else text[:MAX_FIELD_TEXT - 1] + "…"


def _changed(before: dict[str, str] | None, after: dict[str, str]) -> list[str]:
    if before is None:
        return []
    return [name for name, value in after.items() if before.get(name) != value]


def node_names(model) -> list[str]:
    """Node labels as the charts write them: the replica id, a prime for a twin, the strategy of a faulty node."""
    from model_check.render import node_name

    return [node_name(model, node) + ("" if behaviour.honest else f" ({behaviour.name})")
            for node, behaviour in enumerate(model.behaviours)]


def _nodes(model, state, previous_fields: list[dict] | None) -> list[dict]:
    shown = []
    for node, node_state in enumerate(state.nodes):
        fields = node_fields(node_state)
        before = previous_fields[node]["fields"] if previous_fields else None
        shown.append({"node": node, "honest": model.behaviours[node].honest, "fields": fields,
                      "changed": _changed(before, fields)})
    return shown


def _verdicts(model, state, before) -> list[dict]:
    failing = {prop.name: reason for prop, reason in violations(model, state, before, SAFETY)}
    return [{"property": prop.name, "holds": prop.name not in failing, "reason": failing.get(prop.name, "")}
            for prop in SAFETY]


# ----------------------------------------------------------------------------- a saved schedule


def load_schedule(path: Path) -> Schedule:
    from adversaries.scenario import ScenarioError

    try:
        return Schedule.load(path)
    except ScenarioError as error:
        raise ViewError(str(error)) from None


def replayed(schedule: Schedule):
    """The schedule replayed on the spec (model_check.replaying), or a ViewError saying why it does not replay."""
    from model_check.replaying import replay_schedule

    try:
        return replay_schedule(schedule)
    except Exception as error:  # a schedule whose events the spec does not accept: shown, not fatal
        raise ViewError(f"the schedule does not replay on the spec: {error}") from None


def counterexample_view(schedule: Schedule, title: str = "", verdict=None) -> dict:
    """The schedule replayed on the spec: per step, the event, every node's fields (changes marked)
    and every safety property's verdict; the violating step and the lasso (the chart: chart_view)."""
    verdict = verdict or replayed(schedule)
    model, trace = verdict.model, verdict.trace
    steps = []
    previous = None
    for index, state in enumerate(trace.states):
        before = trace.states[index - 1] if index else None
        nodes = _nodes(model, state, previous)
        steps.append({
            "step": index,
            "event": "initial state" if index == 0 else describe_event(trace.actions[index - 1]),
            "nodes": nodes,
            "verdicts": _verdicts(model, state, before),
        })
        previous = nodes
    expect = schedule.expect or {}
    return {
        "kind": "counterexample",
        "title": title,
        "summary": verdict.summary,
        "property": verdict.property or expect.get("property"),
        "violating_step": verdict.step,
        "lasso_start": schedule.lasso_start,
        "origin": schedule.origin,
        "scenario": schedule.scenario.to_json(),
        "node_names": node_names(model),
        "steps": steps,
    }


def chart_view(schedule: Schedule, title: str = "", verdict=None) -> dict:
    """The schedule's sequence chart as SVG, apart from the step view: drawing it takes longer than
    the replay, so the page shows the steps first and the chart when it comes."""
    verdict = verdict or replayed(schedule)
    return {"kind": "chart", "svg": chart_svg(verdict.model, verdict.trace, title, verdict.property, verdict.step)}


# matplotlib is not thread-safe (its fonts and mathtext caches are shared), and the server answers
# each request in a thread of its own: one chart is drawn at a time.
_DRAWING = threading.Lock()


def chart_svg(model, trace, title: str, violated: str | None, step: int | None) -> str:
    """The sequence chart of model_check.render as SVG text (each step's row has the id "step-N")."""
    import tempfile

    from model_check.render import chart_figure

    with _DRAWING, tempfile.TemporaryDirectory(prefix="hotswarm-serve-") as scratch:
        path = chart_figure(model, trace, Path(scratch) / "chart.svg", title, violated, step, format="svg")
        text = path.read_text()
    return text[text.index("<svg"):]  # inline in the page: no XML declaration or doctype


# ----------------------------------------------------------------------------- interactive walks


class Walk:
    """Interactive exploration of a model from its initial state: `at(path)` follows the indices
    of enabled events (or actions) from the first initial state and lists what is enabled there,
    each with the state it leads to. HotStuff scenarios step by `SystemModel.apply`; any other
    model by its own `next_state`."""

    def __init__(self, model, label: str):
        self.model = model
        self.label = label
        self.system = hasattr(model, "enabled_events") and hasattr(model, "apply")

    def _initial(self):
        if self.system:
            return self.model.initial_state()
        return next(iter(self.model.initial_states()))

    def _enabled(self, state) -> list:
        if self.system:
            return list(self.model.enabled_events(state))
        return [a for a in self.model.actions(state) if self.model.next_state(state, a) is not None]

    def _next(self, state, action):
        if self.system:
            return self.model.apply(state, action)[0]
        return self.model.next_state(state, action)

    def _label(self, action) -> str:
        return describe_event(action) if self.system else repr(action)

    def _fields(self, state) -> list[dict]:
        if self.system:
            return _nodes(self.model, state, None)
        decode = getattr(self.model, "decode", None)
        return [{"node": 0, "honest": True, "fields": generic_fields(decode(state) if decode else state), "changed": []}]

    def at(self, path: Sequence[int]) -> dict:
        state = before = self._initial()
        trail = []
        for depth, choice in enumerate(path):
            enabled = self._enabled(state)
            if not 0 <= choice < len(enabled):
                raise ViewError(f"step {depth + 1} of the path picks event {choice}, but {len(enabled)} are enabled there")
            trail.append(self._label(enabled[choice]))
            before, state = state, self._next(state, enabled[choice])
        fields = self._fields(state)
        if path:
            for now, old in zip(fields, self._fields(before)):
                now["changed"] = _changed(old["fields"], now["fields"])
        options = []
        for index, action in enumerate(self._enabled(state)):
            after = self._fields(self._next(state, action))
            differs = [{"node": a["node"], "changed": _changed(b["fields"], a["fields"])} for a, b in zip(after, fields)]
            options.append({"index": index, "event": self._label(action),
                            "leads_to": [d for d in differs if d["changed"]]})
        verdicts = _verdicts(self.model, state, None) if self.system else []
        return {"kind": "explore", "label": self.label, "path": list(path), "trail": trail,
                "node_names": node_names(self.model) if self.system else ["state"],
                "nodes": fields, "verdicts": verdicts, "enabled": options}


# ----------------------------------------------------------------------------- audits and trials


def read_audit_report(path: Path) -> dict | None:
    """The audit JSON report (`hotswarm audit --json FILE`) at `path`, or None if it is not one."""
    from infrastructure.json_files import read_json

    try:
        data = read_json(path, "audit report", ViewError)
    except ViewError:
        return None
    return data if isinstance(data, dict) and isinstance(data.get("checks"), list) and "profile" in data else None


def audit_view(path: Path, schedule_ids: dict[Path, str]) -> dict:
    """An audit: its JSON report (a file, or the first one found in an output folder) with the
    failures first, each linked to its saved counterexample; the behavioural diff; and every
    schedule saved under the output folder, with the id under which it is served."""
    report_path = path if path.is_file() else next((p for p in sorted(path.glob("*.json")) if read_audit_report(p)), None)
    report = read_audit_report(report_path) if report_path else None
    if path.is_file() and report is None:
        raise ViewError(f"{path.name} is not an audit report (hotswarm audit --json FILE writes one)")
    folder = path if path.is_dir() else Path(report.get("out", path.parent))
    checks = []
    for check in (report or {}).get("checks", []):
        saved = check.get("counterexample")
        served = None
        if saved:
            for candidate in (Path(saved), folder / saved, path.parent / saved):
                served = schedule_ids.get(candidate.resolve())
                if served:
                    break
        checks.append({"group": check.get("group", ""), "name": check.get("name", ""), "passed": bool(check.get("passed")),
                       "message": check.get("message", ""), "seconds": check.get("seconds"),
                       "explanation": (check.get("evidence") or {}).get("explanation", ""),
                       "counterexample": saved, "counterexample_id": served})
    checks.sort(key=lambda c: c["passed"])  # failures first, otherwise in the audit's order
    counterexamples = [{"id": identifier, "name": str(p.relative_to(folder.resolve()))}
                       for p, identifier in sorted(schedule_ids.items()) if folder.resolve() in p.parents]
    summary = {k: v for k, v in (report or {}).items() if k not in ("checks", "changes")}
    return {"kind": "audit", "folder": folder.name, "report": report_path.name if report_path else None,
            "checks": checks, "changes": (report or {}).get("changes") or [], "summary": summary,
            "counterexamples": counterexamples}


def trials_view(folder: Path) -> dict:
    """A trials output folder: its parameters and one row per trial (results.json)."""
    data = _results(folder)
    if not isinstance(data.get("trials"), list):
        raise ViewError(f"{folder / 'results.json'} holds no trials")
    rows = [{"index": i, "environment": t.get("environment"), "situation": t.get("situation"), "trial": t.get("index"),
             "rounds": t.get("rounds"), "success": t.get("success")} for i, t in enumerate(data["trials"])]
    return {"kind": "trials", "folder": folder.name, "parameters": data.get("parameters", {}), "trials": rows}


def trial_replay_view(folder: Path, row: int) -> dict:
    """Trial `row` of a trials folder, re-run from its recorded parameters and seeds (a trial is
    deterministic for them): every agent's cell per round, the marks, the events (claims,
    confirmations, commits) with their rounds, and the map."""
    from swarm.trial import Trial

    data = _results(folder)
    try:
        parameters, trial = data["parameters"], data["trials"][row]
    except (KeyError, IndexError, TypeError):
        raise ViewError(f"{folder.name} has no trial {row}") from None
    try:
        spec = spec_from_results(parameters, trial)
        world = spec.validate().world()
    except Exception as error:
        raise ViewError(f"trial {row} of {folder.name} cannot be rebuilt: {error}") from None
    result = Trial(spec, world).run()
    if result.rounds != trial.get("rounds"):
        raise ViewError(f"trial {row} re-ran in {result.rounds} rounds, results.json says {trial.get('rounds')}: "
                        "the code changed since it was written")
    grid = [[not world.free[r * world.width + c] for c in range(world.width)] for r in range(world.height)]
    return {
        "kind": "trial", "folder": folder.name, "row": row, "environment": result.environment,
        "situation": result.situation, "index": result.index, "rounds": result.rounds, "success": result.success,
        "width": world.width, "height": world.height, "obstacles": grid, "start": list(result.start),
        "target": list(result.target), "byzantine": result.byzantine_agents,
        "tracks": [[list(cell) for cell in track] for track in result.tracks],
        "events": [{"round": r, "agent": a, "kind": k, "text": t} for r, a, k, t in result.events],
        "final_marks": list(result.final_marks),
    }


def spec_from_results(parameters: dict, trial: dict):
    """The TrialSpec a trials folder's results.json records for one trial (its parameters, seeds and index)."""
    from swarm.trial import TrialSpec

    width, height = (int(x) for x in str(parameters["grid"]).split("x"))
    target = parameters.get("target")
    return TrialSpec(
        situation=trial["situation"], environment=trial["environment"], n=parameters["n"], byzantine=parameters["k"],
        width=width, height=height, obstacle_density=parameters["density"],
        map_text=Path(parameters["map"]).read_text() if parameters.get("map") else None,
        start=tuple(parameters["start"]), target=tuple(target) if target else None,
        world_seed=trial["world_seed"], agent_seed=trial["agent_seed"], index=trial["index"],
        radio_range=parameters.get("radio_range"), strategy=parameters["strategy"], lies=tuple(parameters["lies"]),
        lie_rate=parameters["lie_rate"], rules=trial.get("rules", parameters["rules"]), exploration=parameters["exploration"],
        vouched_by=parameters["vouched_by"], max_rounds=parameters.get("max_rounds"),
    )


def _results(folder: Path) -> dict:
    from infrastructure.json_files import read_json

    data = read_json(folder / "results.json", "trial results", ViewError)
    if not isinstance(data, dict):
        raise ViewError(f"{folder / 'results.json'} is not a trials results file")
    return data
