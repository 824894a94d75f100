"""hotswarm serve's JSON views and server, without a browser: states equal the spec's, bad requests keep it running."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from counterexample_corpus import root as corpus_root

from adversaries.scenario import Scenario, Schedule
from hotswarm.web.server import Explorer, discover, make_server
from hotswarm.web.views import Walk, chart_view, counterexample_view, node_fields

AGREEMENT = corpus_root() / "model_check" / "no-lock-check-Agreement.json"


@pytest.fixture()
def served(tmp_path):
    """A server on a free loopback port over the corpus Agreement counterexample and a malformed file."""
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "hotstuff-schedule/1", "events": "not a list"')
    explorer = Explorer(discover([str(AGREEMENT), str(broken)]), Walk(Scenario.make(4).model(), "n=4"))
    server = make_server(explorer, "127.0.0.1", 0, quiet=True)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def _get(url: str) -> tuple[int, dict]:
    try:
        with urllib.request.urlopen(url, timeout=30) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def test_a_counterexample_view_replays_every_step_on_the_spec():
    schedule = Schedule.load(AGREEMENT)
    view = counterexample_view(schedule, "agreement")
    model = schedule.scenario.model()
    state = model.initial_state()
    assert view["violating_step"] == len(view["steps"]) - 1 == 37
    for step, event_key in zip(view["steps"][1:], schedule.events):
        event = next(e for e in model.enabled_events(state) if json.loads(json.dumps(_key(e))) == event_key)
        state = model.apply(state, event)[0]
        assert [n["fields"] for n in step["nodes"]] == [node_fields(s) for s in state.nodes]
    last = view["steps"][-1]
    assert [v["property"] for v in last["verdicts"] if not v["holds"]] == ["Agreement"]
    assert "conflicting blocks" in view["summary"]
    chart = chart_view(schedule)["svg"]
    assert chart.startswith("<svg") and 'id="step-37"' in chart


def _key(event):
    from adversaries.scenario import jsonable
    from hotstuff_spec.system import event_key

    return jsonable(event_key(event))


def test_changed_fields_are_marked_against_the_previous_step():
    view = counterexample_view(Schedule.load(AGREEMENT))
    for before, after in zip(view["steps"], view["steps"][1:]):
        for old, new in zip(before["nodes"], after["nodes"]):
            assert new["changed"] == [k for k in new["fields"] if new["fields"][k] != old["fields"][k]]
    assert any(node["changed"] for step in view["steps"] for node in step["nodes"])


def test_a_walk_follows_the_spec_apply_and_lists_what_each_event_leads_to():
    model = Scenario.make(4).model()
    walk = Walk(model, "n=4")
    state = model.initial_state()
    path = []
    for choice in (0, 1, 0):
        shown = walk.at(path)
        assert [o["event"] for o in shown["enabled"]] == [_describe(e) for e in model.enabled_events(state)]
        state = model.apply(state, model.enabled_events(state)[choice])[0]
        path.append(choice)
    assert [n["fields"] for n in walk.at(path)["nodes"]] == [node_fields(s) for s in state.nodes]


def _describe(event):
    from adversaries.scenario import describe_event

    return describe_event(event)


def test_a_walk_over_any_model_shows_its_state_by_field():
    from examples.two_phase_commit import TwoPhaseCommit

    model = TwoPhaseCommit(3)
    initial = model.initial_states()[0]
    first = next(a for a in model.actions(initial) if model.next_state(initial, a) is not None)
    after = model.next_state(initial, first)
    shown = Walk(model, "2pc").at([0])
    assert shown["trail"] == [repr(first)]
    assert shown["nodes"][0]["fields"] == {f"[{i}]": repr(v) if not isinstance(v, frozenset) else shown["nodes"][0]["fields"][f"[{i}]"]
                                           for i, v in enumerate(after)}
    assert shown["nodes"][0]["changed"]  # what the step changed is marked


def test_the_server_answers_and_survives_bad_requests(served):
    status, index = _get(served + "/api/sources")
    assert status == 200 and [s["kind"] for s in index["sources"]] == ["schedule", "schedule"]
    status, view = _get(served + "/api/source/s0")
    assert status == 200 and view["violating_step"] == 37
    assert _get(served + "/api/source/s1")[0] == 422  # the malformed file: an error page
    assert _get(served + "/api/source/s9")[0] == 404
    assert _get(served + "/static/..%2F..%2Fserver.py")[0] == 404  # nothing outside the static folder
    assert _get(served + "/../../etc/passwd")[0] == 404
    assert _get(served + "/api/explore?path=0.x")[0] == 422
    assert _get(served + "/api/explore?path=99")[0] == 422
    status, explored = _get(served + "/api/explore?path=0.0")
    assert status == 200 and len(explored["trail"]) == 2
    assert _get(served + "/api/sources")[0] == 200  # still running


def test_bad_command_lines_exit_2_with_one_line(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "hotswarm.cli", "serve", *args], capture_output=True, text=True,
                              timeout=60, cwd=tmp_path)

    remote = run("--host", "0.0.0.0")
    assert remote.returncode == 2 and "--allow-remote" in remote.stderr
    missing = run(str(tmp_path / "nothing.json"))
    assert missing.returncode == 2 and "no such file" in missing.stderr
    model = run("--model", "no_such_module:MODEL")
    assert model.returncode == 2 and "no module named" in model.stderr
    (tmp_path / "notmodel.py").write_text("THING = 3\n")
    assert "not a model" in run("--model", "notmodel:THING").stderr


def test_discover_finds_the_schedules_inside_an_output_folder(tmp_path):
    folder = tmp_path / "audit-out" / "counterexamples"
    folder.mkdir(parents=True)
    (folder / "x.json").write_text(Path(AGREEMENT).read_text())
    (folder / "notes.json").write_text("{}")
    sources = discover([str(tmp_path / "audit-out")])
    assert [(s.kind, s.name) for s in sources] == [("audit", "audit-out"), ("schedule", "audit-out/counterexamples/x.json")]
