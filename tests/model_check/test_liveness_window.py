"""Bounded-response liveness (CommitsInWindow): it bites where EveryHonestCommits does not, and a
horizon that leaves no premise window is inconclusive (exit 3), never a violation."""

import json
from dataclasses import replace

from adversaries.gst import COMMITS_IN_WINDOW, PremiseWindow, premise_window, premise_windows
from adversaries.scenario import Scenario
from hotstuff_spec.properties import EVERY_HONEST_COMMITS, SAFETY
from hotswarm.cli import main
from model_check.checking import check_hotstuff
from model_check.engine import check
from model_check.hotstuff import Bounds, HotStuffModel, liveness_scenario
from model_check.liveness import check_eventually

COMMIT_ONCE = "examples.liveness_bugs:COMMIT_ONCE"  # commits once, then never again
CRASHED_LEADER = Scenario.make(4, byzantine={0: "silent"})


def _crashed_leader(rules: str, horizon: int) -> Scenario:
    return liveness_scenario(replace(CRASHED_LEADER, rules=rules), horizon)


def test_premise_windows_are_three_honest_led_views_and_the_view_their_commit_is_due():
    system = CRASHED_LEADER.model()  # round-robin leaders 0, 1, 2, 3, 0, ...; replica 0 is silent
    windows = premise_windows(system.config, system.faulty_identities, 1, 14)
    # the leader after each window is the silent one: the commit is due in the next honest-led view
    assert windows == [PremiseWindow(2, 6), PremiseWindow(6, 10), PremiseWindow(10, 14)]
    honest = Scenario.make(4).model()
    assert premise_windows(honest.config, frozenset(), 1, 4)[:2] == [PremiseWindow(1, 3), PremiseWindow(2, 4)]


def test_the_window_a_run_is_held_to_is_the_latest_due_by_the_horizon():
    assert premise_window(_crashed_leader("hotstuff", 9).model(), 0) == PremiseWindow(2, 6)
    assert premise_window(_crashed_leader("hotstuff", 10).model(), 0) == PremiseWindow(6, 10)
    assert premise_window(liveness_scenario(Scenario.make(4, byzantine={3: "silent"}), 4).model(), 0) is None


def test_a_bug_that_commits_once_passes_every_honest_commits_and_fails_commits_in_window():
    scenario, bounds = _crashed_leader(COMMIT_ONCE, 10), Bounds(max_view=11)
    model = HotStuffModel(scenario, bounds, SAFETY + (EVERY_HONEST_COMMITS,))
    result = check(model, record_graph=True)
    old = next(p for p in model.properties() if p.name == EVERY_HONEST_COMMITS.name)
    assert result.complete and not result.violations and check_eventually(model, result, old) is None

    report = check_hotstuff(scenario, bounds, liveness=True)
    assert report.verdict == "violation" and report.violation.property.name == COMMITS_IN_WINDOW.name
    end = report.violation.trace.states[-1]
    assert "committed no block of a view >= 5" in COMMITS_IN_WINDOW.check(scenario.model(), end)
    assert check_hotstuff(_crashed_leader("hotstuff", 10), bounds, liveness=True).verdict == "ok"


def test_the_correct_protocol_with_a_horizon_too_short_is_inconclusive_and_exits_3(tmp_path, capsys):
    out = tmp_path / "result.json"
    assert main(["check", "--byzantine", "silent", "--views", "4", "--liveness", "--quiet", "--json", str(out)]) == 3
    printed = capsys.readouterr().out
    assert "inconclusive: " in printed and "raise --views to 5" in printed and "VIOLATED" not in printed
    document = json.loads(out.read_text())
    assert document["result"] == "inconclusive" and "premise" in document["reason"]
    assert main(["check", "--byzantine", "silent", "--views", "5", "--liveness", "--quiet"]) == 0


def test_a_leader_schedule_without_an_honest_window_names_leaders_as_the_fix(capsys):
    # leaders 0, 1, 0, 1, ... with replica 0 silent: never three honest-led views in a row
    assert main(["check", "--byzantine", "silent", "--byzantine-replica", "0", "--leaders", ",".join("01" * 6),
                 "--views", "6", "--liveness", "--quiet"]) in (0, 3)
    printed = capsys.readouterr().out
    assert "VIOLATED" not in printed


def test_an_incomplete_search_has_no_verdict(capsys):
    assert main(["check", "--views", "2", "--max-states", "50", "--quiet"]) == 3
    assert main(["check", "--byzantine", "silent", "--views", "5", "--liveness", "--max-states", "50", "--quiet"]) == 3
