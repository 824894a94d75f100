"""`hotswarm model-check REF`: exit codes, bad input, deadlocks, progress lines, --json keys and a readable trace."""

import json
import re
from pathlib import Path

import pytest

from hotswarm.cli import main

ROOT = Path(__file__).resolve().parents[2]
MODELS = Path(__file__).with_name("model_check_models.py")


def ref(attribute: str) -> str:
    return f"{MODELS}:{attribute}"


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main(["model-check", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize("fingerprint", ["exact", "64"])
def test_a_correct_model_exits_0_with_a_summary(capsys, fingerprint):
    code, out, _ = run(capsys, ref("LockMutex"), "--fingerprint", fingerprint, "--quiet")
    assert code == 0
    assert "all checked properties hold, and no deadlock" in out
    summary = next(line for line in out.splitlines() if "finished in" in line)
    assert re.match(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d  finished in .* generated, \d+ distinct, 0 left on queue, depth \d+, ",
                    summary)
    collision = next(line for line in out.splitlines() if line.startswith("fingerprint"))
    assert ("calculated (optimistic)" in collision) == (fingerprint == "64")


@pytest.mark.parametrize("fingerprint", ["exact", "64"])
@pytest.mark.parametrize("strategy", ["bfs", "dfs"])
def test_a_violation_exits_1_with_its_trace(capsys, tmp_path, fingerprint, strategy):
    out_json = tmp_path / "result.json"
    code, out, _ = run(capsys, ref("broken_mutex"), "--fingerprint", fingerprint, "--strategy", strategy, "--quiet",
                       "--json", str(out_json))
    assert code == 1
    assert "VIOLATED MutualExclusion: 2 processes in the critical section" in out
    report = json.loads(out_json.read_text())
    assert report["result"] == "violation" and report["property"] == "MutualExclusion"
    assert report["complete"] is False and report["stopped"] == "violation"  # stopped at the first violation
    if strategy == "bfs":
        assert report["trace_length"] == 4  # request, request, enter, enter: the shortest


def test_the_trace_shows_fields_by_name_and_only_what_changed(capsys):
    _, out, _ = run(capsys, ref("broken_mutex"), "--quiet")
    trace = out[out.index("State 1 (initial)"):out.index("witness") if "witness" in out else None]
    assert trace.splitlines()[:3] == ["State 1 (initial)", "    pcs = ('idle', 'idle')", "    lock = None"]
    assert "State 2, after ('request', 0)\n  * pcs = ('waiting', 'idle')\n    (1 other field unchanged)" in trace
    assert "State 5, after ('enter', 1)\n  * pcs = ('critical', 'critical')\n  * lock = 1" in trace


def test_a_deadlock_is_a_violation_unless_turned_off(capsys):
    code, out, _ = run(capsys, ref("Philosophers"), "--quiet")
    assert code == 1 and "VIOLATED Deadlock" in out
    assert "counterexample, 3 steps:" in out  # each philosopher takes the left fork
    assert "  * forks = (0, 1, 2)" in out
    code, out, _ = run(capsys, ref("Philosophers"), "--quiet", "--no-deadlock")
    assert code == 0 and "deadlock check off" in out and "witness AllFed: found in" in out


def test_terminal_states_are_not_deadlocks(capsys):
    code, out, _ = run(capsys, ref("Grid"), "--quiet", "--fingerprint", "64")
    assert code == 0 and "4,900 distinct" in out


def test_progress_lines_say_what_tlc_says(capsys):
    code, out, err = run(capsys, ref("Grid"), "--progress-every", "0")
    assert code == 0
    lines = err.strip().splitlines()
    assert lines
    for line in lines:
        assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d  [\d,]+ generated, [\d,]+ distinct, [\d,]+ left on queue, "
                            r"depth \d+, [\d,]+ distinct states/s", line), line
    _, _, quiet = run(capsys, ref("Grid"), "--progress-every", "0", "--quiet")
    assert quiet == ""


def test_an_exhausted_bound_is_no_verdict(capsys, tmp_path):
    out_json = tmp_path / "bounded.json"
    code, out, _ = run(capsys, ref("Grid"), "--quiet", "--max-states", "100", "--json", str(out_json))
    assert code == 3 and "INCOMPLETE" in out
    report = json.loads(out_json.read_text())
    assert report["result"] == "inconclusive" and not report["complete"] and report["stopped"] == "max_states"
    code, _, _ = run(capsys, ref("Grid"), "--quiet", "--max-depth", "5", "--fingerprint", "64")
    assert code == 3


def test_json_has_the_keys_of_check_json(capsys, tmp_path):
    check_json, ours = tmp_path / "check.json", tmp_path / "ours.json"
    assert main(["check", "--views", "1", "--quiet", "--json", str(check_json)]) == 0
    assert run(capsys, ref("LockMutex"), "--quiet", "--fingerprint", "64", "--json", str(ours))[0] == 0
    check_keys, report = set(json.loads(check_json.read_text())), json.loads(ours.read_text())
    assert check_keys <= set(report)
    assert report["generated"] == report["transitions"] + 1  # one initial state
    assert report["fingerprint"] == "64" and set(report["collision_probability"]) == {"optimistic", "actual_fingerprints"}


def test_a_sound_canonical_is_checked_and_used(capsys):
    code, out, _ = run(capsys, ref("LockMutex"), "--quiet")
    assert code == 0 and "canonical checked on" in out
    # 8 states (two of idle/waiting/critical, at most one critical), 5 up to swapping the processes
    assert "symmetry:" in out and re.search(r" (\d+) distinct,", out).group(1) == "5"


@pytest.mark.parametrize(("attribute", "complaint"), [
    ("BrokenCanonical", "canonical is not idempotent"),
    ("CoarseCanonical", "canonical does not commute with the successors"),
])
def test_a_broken_canonical_is_a_one_line_error(capsys, attribute, complaint):
    code, out, err = run(capsys, ref(attribute), "--quiet")
    assert code == 2 and complaint in err
    assert len(err.strip().splitlines()) == 1 and "distinct" not in out


@pytest.mark.parametrize(("reference", "complaint"), [
    ("no_such_package.models:Model", "no module named 'no_such_package'"),
    ("examples.two_phase_commit:Nothing", "has no attribute 'Nothing'"),
    ("examples.two_phase_commit", "package.module:ATTR"),
    ("nowhere/models.py:Model", "no model file"),
    ("MODELS:NOT_A_MODEL", "is a int, not a model"),
    ("MODELS:needs_arguments", "neither a model nor callable without arguments"),
    ("MODELS:returns_a_string", "returned a str, not a model"),
    ("MODELS:WrongProperties", "properties() must return model_check.engine.Property objects, got a function"),
])
def test_bad_references_are_one_line_errors(capsys, monkeypatch, reference, complaint):
    monkeypatch.chdir(ROOT)
    code, _, err = run(capsys, reference.replace("MODELS", str(MODELS)))
    assert code == 2
    assert complaint in err and len(err.strip().splitlines()) == 1


def test_bad_bounds_are_usage_errors(capsys):
    assert run(capsys, ref("Grid"), "--max-states", "0")[0] == 2
    assert run(capsys, ref("Grid"), "--max-memory", "-1")[0] == 2


def test_the_two_phase_commit_example_by_module_reference(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    code, out, _ = run(capsys, "examples.two_phase_commit:TwoPhaseCommit", "--no-deadlock", "--quiet")
    assert code == 0 and "288 distinct" in out and "AllDecided" in out  # the eventually property is named as unchecked


def test_the_queue_spills_to_disk_and_back_with_the_same_result(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr("model_check.frontier.SPILL_CHUNK", 3)  # files of 3 states: a small model spills too
    spill_dir = tmp_path / "spill"
    spill_dir.mkdir()
    reports = {}
    for name, options in {"memory": [], "disk": ["--spill-at", "0", "--spill-dir", str(spill_dir)]}.items():
        code, out, _ = run(capsys, ref("Grid"), "--fingerprint", "64", "--quiet", "--json", str(tmp_path / f"{name}.json"), *options)
        assert code == 0 and ("states went to disk" in out) == (name == "disk")
        reports[name] = json.loads((tmp_path / f"{name}.json").read_text())
    assert reports["disk"]["spilled_states"] > 1000 and reports["memory"]["spilled_states"] == 0
    timing = {"seconds", "states_per_second", "spilled_states"}
    assert {k: v for k, v in reports["disk"].items() if k not in timing} == {k: v for k, v in reports["memory"].items() if k not in timing}
    assert list(spill_dir.iterdir()) == []


def test_bad_spill_options_are_usage_errors(capsys, tmp_path):
    code, _, err = run(capsys, ref("Grid"), "--spill-at", "-1")
    assert code == 2 and "--spill-at" in err
    code, _, err = run(capsys, ref("Grid"), "--spill-dir", str(tmp_path / "nowhere"))
    assert code == 2 and "is not a folder" in err
