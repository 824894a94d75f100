"""Everyday use of the CLI (issue 16): exit codes as documented, progress and --quiet, one step
numbering, words instead of dicts, legends, default output names, --force and --save-to-corpus."""

import io
import json
import re
import sys
from pathlib import Path

import counterexample_corpus
import pytest

from adversaries.scenario import Schedule
from hotswarm.cli import build_parser, main
from hotswarm.progress import Meter, duration
from model_check.proofs import prove_quorum_intersection
from swarm.columns import COLUMN_LEGEND

REPOSITORY = Path(__file__).resolve().parents[2]
TWIN_SCHEDULE = REPOSITORY / "corpus" / "model_check" / "twin-votes-per-node-QuorumIntegrity.json"
TINY_SWARM = ["--grid", "6x6", "--env", "open"]
ABBREVIATED_COLUMNS = ("env", "sit", "trials", "mean", "median", "p10", "p90", "fail", "ratio", "false", "lat", "msgs/ag", "kB/ag")


def as_terminal(monkeypatch):
    """From here on, stderr (capsys's, in place once the test body runs) behaves as a terminal, so
    progress is on by default."""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)


# ----------------------------------------------------------------------------- exit codes


def test_explore_exits_1_when_the_trial_fails_its_goal(tmp_path, capsys):
    assert main(["explore", *TINY_SWARM, "--max-rounds", "2", "--out", str(tmp_path / "map.png")]) == 1
    assert "FAILED in 2 rounds" in capsys.readouterr().out


def test_explore_exits_0_when_the_trial_reaches_its_goal(tmp_path, capsys):
    assert main(["explore", *TINY_SWARM, "--out", str(tmp_path / "map.png")]) == 0
    assert "done in" in capsys.readouterr().out


def test_check_without_a_commit_names_the_bound_to_raise(capsys):
    assert main(["check", "--views", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"witness SomeBlockCommitted: none within the bounds: [\d,]+ states reached the bound "
                     r"\(--views 1\) and were not expanded; raise --views to 3", out)


def test_a_saved_counterexample_and_its_replay_count_steps_alike(tmp_path, capsys):
    saved = tmp_path / "cx.json"
    assert main(["check", "--mutant", "quorum-2f", "--quiet", "--out", str(saved)]) == 1
    schedule = Schedule.load(saved)
    capsys.readouterr()
    assert main(["replay", str(saved)]) == 1
    out = capsys.readouterr().out
    step = schedule.expect["step"]
    assert step == len(schedule.events)  # 1-based: the last event is the violating one
    assert f"VIOLATED QuorumIntegrity at step {step}:" in out and "reproduced" in out
    assert f"  {step:>4}  " in out  # the numbered event list agrees too
    assert f"fails at step {step} of {step}" in out  # and the explanation


def test_every_corpus_schedule_records_the_step_its_replay_reports():
    from model_check.replaying import replay_schedule

    safety = [p for p in sorted(counterexample_corpus.root().rglob("*.json"))
              if (Schedule.load(p).expect or {}).get("step") is not None and Schedule.load(p).lasso_start is None
              and "liveness" not in Schedule.load(p).expect]
    assert len(safety) > 10
    for path in safety:
        schedule = Schedule.load(path)
        verdict = replay_schedule(schedule)
        assert verdict.step == schedule.expect["step"] and verdict.matches_expectation, path.name


def test_a_replay_whose_step_disagrees_is_not_reproduced(tmp_path, capsys):
    schedule = Schedule.load(REPOSITORY / "corpus" / "model_check" / "quorum-2f-QuorumIntegrity.json")
    schedule.expect["step"] -= 1  # the old 0-based numbering
    schedule.save(tmp_path / "old.json")
    main(["replay", str(tmp_path / "old.json")])
    assert "NOT reproduced" in capsys.readouterr().out


# ----------------------------------------------------------------------------- progress and --quiet


def test_the_meter_shows_a_percentage_and_an_eta_when_the_total_is_known():
    stream, now = io.StringIO(), [0.0]
    meter = Meter(True, "scenarios", total=400, every=2.0, stream=stream, clock=lambda: now[0])
    now[0] = 10.0
    meter.update(100)
    now[0] = 20.0
    meter.update(200, extra="0 unsafe")
    now[0] = 20.5
    meter.update(205)  # a second after the last line: not shown
    assert stream.getvalue().splitlines() == ["  25.0% 100/400 scenarios, 10.0/s, ETA 30s",
                                              "  50.0% 200/400 scenarios, 10.0/s, ETA 20s, 0 unsafe"]


def test_the_meter_shows_a_rate_without_a_total_and_a_budget_share_with_one():
    stream, now = io.StringIO(), [0.0]
    meter = Meter(True, "runs", stream=stream, clock=lambda: now[0])
    now[0] = 4.0
    meter.update(8)
    now[0] = 45.0
    meter.update(90, fraction=45.0 / 60.0)  # 45 s of a 60 s budget
    assert stream.getvalue().splitlines() == ["  8 runs, 2.0/s", "  75.0% 90 runs, 2.0/s, ETA 15s"]
    assert (duration(59.4), duration(185), duration(7260)) == ("59s", "3m05s", "2h01m")


@pytest.mark.parametrize("argv", [
    ["fuzz", "--seed", "2", "--runs", "3", "--campaign", "walk", "--jobs", "1"],
    ["twins", "--views", "1", "--limit", "3", "--jobs", "1"],
], ids=lambda argv: argv[0])
def test_progress_is_on_for_a_terminal_and_quiet_silences_it(argv, monkeypatch, capsys):
    as_terminal(monkeypatch)
    assert main(argv) == 0
    assert re.search(r"\d+\.\d% \d+/3 ", capsys.readouterr().err)  # the share of the known total
    assert main([*argv, "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_progress_is_off_off_a_terminal_unless_asked(capsys):
    argv = ["twins", "--views", "1", "--limit", "3", "--jobs", "1"]
    assert main(argv) == 0
    assert capsys.readouterr().err == ""
    assert main([*argv, "--progress"]) == 0
    assert "1/3 scenarios" in capsys.readouterr().err


def test_trials_keeps_no_progress_as_an_alias_of_quiet(monkeypatch, tmp_path, capsys):
    as_terminal(monkeypatch)
    argv = ["trials", "--trials", "1", "--envs", "open", "--situations", "A", "--grid", "6x6", "--jobs", "1"]
    assert main([*argv, "--no-progress", "--out", str(tmp_path / "a")]) == 0
    assert capsys.readouterr().err == ""
    assert main([*argv, "--quiet", "--out", str(tmp_path / "b")]) == 0
    assert capsys.readouterr().err == ""
    assert main([*argv, "--out", str(tmp_path / "c")]) == 0
    assert "100%" in capsys.readouterr().err  # the bar, with its percentage and ETA


@pytest.mark.parametrize("command", ["check", "fuzz", "twins", "trials", "explore", "audit", "mutation"])
def test_every_command_with_progress_takes_quiet_and_progress(command):
    parser = build_parser()
    assert parser.parse_args([command, "--quiet"]).quiet
    assert parser.parse_args([command, "--progress"]).progress


@pytest.mark.parametrize("command", ["check", "fuzz", "twins", "trials", "mutation"])
def test_jobs_defaults_to_one_per_core_everywhere(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "(default: one per core," in help_text
    assert build_parser().parse_args([command]).jobs is None


# ----------------------------------------------------------------------------- words, names, legends


def test_check_prints_scenario_and_bounds_in_words(capsys):
    assert main(["check", "--views", "1", "--twins", "0", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "{" not in out and "max_view" not in out
    assert "n=4, f=1, 5 nodes (replicas 0..3 and twin 0'), network reliable, reordering" in out
    assert "bounds: views up to 1, any number of messages in flight" in out


def test_a_twin_is_primed_in_the_replay_and_the_chart_is_explained(capsys):
    assert main(["replay", str(TWIN_SCHEDULE), "--chart"]) == 1
    out = capsys.readouterr().out
    assert "from node 3' to node 1" in out and "node 4" not in out
    header = next(line for line in out.splitlines() if line.startswith("step "))
    assert header.split()[1:] == ["0", "1", "2", "3", "3'"]
    assert "columns: one lifeline per node, headed by its replica id; 3' is the twin of replica 3" in out
    assert "marks: o sender, > or < receiver, x a dropped message, o->self a message a node sent itself" in out


def test_twins_prints_the_scenario_in_words_and_saves_under_hotswarm_out(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["twins", "--views", "2", "--mutant", "twin-votes-per-node", "--quiet", "--jobs", "1"]) == 1
    out = capsys.readouterr().out
    assert "scenario: view 1: leader 0, partition {0 1 2 3 0'}; view 2: leader 0, partition {0 1 0'} {2 3}" in out
    saved = list((tmp_path / "hotswarm-out" / "twins").glob("*.json"))
    assert len(saved) == 1 and f"hotswarm-out/twins/{saved[0].name}" in out


def test_the_quorum_proof_says_a_whole_sentence():
    detail = prove_quorum_intersection().detail
    assert detail.endswith("so they always share an honest one")


def test_summary_txt_and_trials_help_explain_every_column(tmp_path, capsys):
    out = tmp_path / "trials"
    assert main(["trials", "--trials", "1", "--envs", "open", "--situations", "A", "--grid", "6x6", "--jobs", "1",
                 "--out", str(out)]) == 0
    summary = (out / "summary.txt").read_text()
    with pytest.raises(SystemExit):
        main(["trials", "--help"])
    help_text = capsys.readouterr().out
    for text in (summary, help_text):
        assert COLUMN_LEGEND in text
    legend_terms = " ".join(line.split("  ")[1] for line in COLUMN_LEGEND.splitlines()[1:] if line.startswith("  ") and line[2] != " ")
    for column in ABBREVIATED_COLUMNS:
        assert column in legend_terms, column


def test_explore_names_its_default_image_by_every_parameter_and_refuses_to_overwrite(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = ["explore", *TINY_SWARM, "--seed", "4", "--trial", "2", "--situation", "B"]
    assert main(argv) == 0
    image = tmp_path / "hotswarm-out" / "explore-open-B-seed4-trial2-grid6x6.png"
    assert image.is_file() and f"map: hotswarm-out/{image.name}" in capsys.readouterr().out
    assert main([*argv, "--n", "7"]) in (0, 1)  # another parameter, another name
    assert (tmp_path / "hotswarm-out" / "explore-open-B-seed4-trial2-n7-grid6x6.png").is_file()
    before = image.stat().st_mtime_ns
    assert main(argv) == 2
    assert "already exists: pass --force" in capsys.readouterr().err and image.stat().st_mtime_ns == before
    assert main([*argv, "--force"]) == 0


def test_trials_refuses_to_replace_a_results_folder_without_force(tmp_path, capsys):
    argv = ["trials", "--trials", "1", "--envs", "open", "--situations", "A", "--grid", "6x6", "--jobs", "1",
            "--out", str(tmp_path / "out")]
    assert main(argv) == 0
    assert main(argv) == 2
    assert "already exists: pass --force" in capsys.readouterr().err
    assert main([*argv, "--force"]) == 0


def test_trials_default_folder_names_the_seed_and_every_changed_flag(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["trials", "--trials", "1", "--envs", "open", "--situations", "A", "--grid", "6x6", "--jobs", "1",
                 "--seed", "3"]) == 0
    assert (tmp_path / "hotswarm-out" / "trials-seed3-grid6x6-trials1-open-sitA" / "summary.txt").is_file()


def test_check_saves_under_hotswarm_out_and_keeps_a_different_counterexample(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["check", "--mutant", "quorum-2f", "--quiet"]) == 1
    saved = tmp_path / "hotswarm-out" / "check" / "counterexample-quorum-2f.json"
    assert saved.is_file() and f"written to hotswarm-out/check/{saved.name}" in capsys.readouterr().out
    assert main(["check", "--mutant", "quorum-2f", "--quiet"]) == 1  # the same run again: same bytes, same file
    assert sorted(p.name for p in saved.parent.iterdir()) == [saved.name]
    saved.write_text(saved.read_text().replace('"bfs"', '"by hand"'))  # now the file differs from a new run
    assert main(["check", "--mutant", "quorum-2f", "--quiet"]) == 1
    assert "already holds a different counterexample; pass --force" in capsys.readouterr().out
    assert '"by hand"' in saved.read_text() and (saved.parent / "counterexample-quorum-2f-2.json").is_file()
    assert main(["check", "--mutant", "quorum-2f", "--quiet", "--force"]) == 1
    assert '"by hand"' not in saved.read_text()


def test_check_names_a_default_counterexample_by_its_scenario_flags(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["check", "--rules", "quorum-2f", "--views", "1", "--quiet"]) == 1
    assert (tmp_path / "hotswarm-out" / "check" / "counterexample-quorum-2f-views1.json").is_file()


def test_fuzz_saves_under_hotswarm_out_and_into_the_corpus_only_when_asked(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    corpus = tmp_path / "corpus"
    monkeypatch.setattr(counterexample_corpus, "root", lambda: corpus)
    argv = ["fuzz", "--seed", "1", "--runs", "5", "--mutant", "quorum-2f", "--campaign", "walk", "--quiet", "--jobs", "1"]
    assert main(argv) == 1
    name = "quorum-2f-QuorumIntegrity-walk-s1-r0.json"
    assert (tmp_path / "hotswarm-out" / "fuzz" / name).is_file() and not corpus.exists()
    assert f"replay with: hotswarm replay hotswarm-out/fuzz/{name}" in capsys.readouterr().out
    assert main([*argv, "--save-to-corpus"]) == 1
    assert (corpus / "fuzz" / name).is_file()
    assert json.loads((corpus / "fuzz" / name).read_text())["expect"]["step"] == 4
