"""Every counterexample kept in corpus/ still shows its recorded violation (those of fixed bugs, in
corpus/fixed/, no longer do), also replayed through the library API in a fresh interpreter (no name
a schedule uses may depend on what was imported first)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import counterexample_corpus
import pytest

from adversaries.fuzz import shows_violation
from adversaries.mutants import MUTANTS
from adversaries.scenario import Schedule

ROOT = counterexample_corpus.root()
FILES = sorted((ROOT / "fuzz").glob("*.json")) + sorted((ROOT / "twins").glob("*.json"))


def test_corpus_is_not_empty():
    assert len(FILES) >= 5


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_corpus_file_still_shows_its_violation(path):
    schedule = Schedule.load(path)
    ok, detail = shows_violation(schedule)
    assert ok, detail
    rules = schedule.scenario.rules
    if rules in MUTANTS:
        assert schedule.expect["property"] in (MUTANTS[rules].breaks, "Agreement", "QuorumIntegrity", "VoteOncePerView",
                                               "UniqueQCPerView", "CommitMonotone", "LockMonotone", "Validity",
                                               "EveryHonestCommits")


EVERY_FILE = sorted(Path(ROOT).rglob("*.json"))

# The replay comes first, before anything but adversaries.scenario is imported; then the verdict, as
# `hotswarm replay` judges it (safety, lasso liveness, or the fuzzer's bounded liveness).
FRESH_REPLAY = """
import json, sys
from adversaries.scenario import Schedule, replay
schedule = Schedule.load(sys.argv[1])
played = replay(schedule)
first = sorted(m for m in sys.modules if m.split(".")[0] in ("model_check", "swarm", "hotswarm"))
from model_check.replaying import replay_schedule
verdict = replay_schedule(schedule)
print(json.dumps({"events": len(played.trace.events), "first": first, "property": verdict.property,
                  "matches": verdict.matches_expectation}))
"""


def test_every_corpus_folder_is_replayed_including_the_gst_schedules():
    assert {p.parent.name for p in EVERY_FILE} == {"fuzz", "model_check", "twins", "fixed"}
    # what makes a schedule a fixed bug is its `expect["fixed"]`; the folder only keeps them together
    assert all(("fixed" in json.loads(p.read_text())["expect"]) == (p.parent.name == "fixed") for p in EVERY_FILE)
    adversaries = [(json.loads(p.read_text())["scenario"]["adversary"] or {}).get("name") for p in EVERY_FILE]
    assert adversaries.count("gst") >= 4


@pytest.mark.parametrize("path", EVERY_FILE, ids=[f"{p.parent.name}/{p.name}" for p in EVERY_FILE])
def test_corpus_file_replays_in_a_fresh_interpreter(path):
    run = subprocess.run([sys.executable, "-c", FRESH_REPLAY, str(path)], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    shown = json.loads(run.stdout)
    assert shown["first"] == []  # the replay needed nothing above adversaries
    expected = json.loads(path.read_text())["expect"]["property"]
    if "fixed" in json.loads(path.read_text())["expect"]:  # a bug since fixed: its violation must no longer show
        assert (shown["property"], shown["matches"]) == (None, False)
    else:
        assert (shown["property"], shown["matches"]) == (expected, True)
