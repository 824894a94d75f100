"""`hotswarm check`, `replay` and `mutants` from the command line: exit codes, JSON, schedules."""

import json

from hotswarm.cli import main


def test_check_spec_passes_and_writes_json(tmp_path, capsys):
    out = tmp_path / "result.json"
    assert main(["check", "--views", "1", "--quiet", "--json", str(out)]) == 0
    document = json.loads(out.read_text())
    assert document["result"] == "ok" and document["distinct_states"] == 222 and document["transitions"] == 350
    assert {"property", "seconds", "trace_length", "bounds"} <= set(document)


def test_check_mutant_exits_1_and_replay_reproduces(tmp_path, capsys, figures):
    schedule = tmp_path / "cx.json"
    assert main(["check", "--mutant", "quorum-2f", "--quiet", "--out", str(schedule), "--svg", str(tmp_path / "cx.svg")]) == 1
    assert "VIOLATED QuorumIntegrity" in capsys.readouterr().out
    figures.assert_file(tmp_path / "cx.svg", "svg")
    assert main(["replay", str(schedule), "--chart"]) == 1
    assert "VIOLATED QuorumIntegrity at step 4" in capsys.readouterr().out


def test_liveness_lasso_round_trip(tmp_path, capsys):
    schedule = tmp_path / "lasso.json"
    assert main(["check", "--mutant", "no-timeout-view-change", "--quiet", "--out", str(schedule)]) == 1
    assert json.loads(schedule.read_text())["lasso_start"] == 0
    assert main(["replay", str(schedule)]) == 1
    assert "VIOLATED CommitsInWindow on a lasso" in capsys.readouterr().out


def test_check_with_partial_order_reduction(tmp_path, capsys):
    out = tmp_path / "result.json"
    assert main(["check", "--views", "2", "--byzantine", "silent", "--reduce", "por", "--quiet", "--json", str(out)]) == 0
    assert "events deferred behind a dead delivery" in capsys.readouterr().out
    document = json.loads(out.read_text())
    assert document["distinct_states"] == 1141 and document["pruned"]["actions"] > 0
    assert main(["check", "--mutant", "quorum-2f", "--reduce", "all", "--quiet", "--out", str(tmp_path / "cx.json")]) == 1
    assert main(["check", "--views", "2", "--liveness", "--reduce", "por", "--quiet"]) == 2
    assert "safety verdicts only" in capsys.readouterr().err


def test_memory_limit_stops_the_search_incomplete(tmp_path, capsys):
    out = tmp_path / "result.json"
    assert main(["check", "--views", "3", "--byzantine", "silent", "--max-memory", "1", "--quiet", "--json", str(out)]) == 3
    printed = capsys.readouterr().out
    assert "INCOMPLETE: the --max-memory limit was reached" in printed and "not a verdict" in printed
    document = json.loads(out.read_text())
    assert (document["complete"], document["stopped"], document["result"]) == (False, "memory", "inconclusive")
    assert main(["check", "--max-memory", "0"]) == 2


def test_a_mutant_without_a_bounded_scenario_is_a_usage_error(monkeypatch, capsys):
    from model_check import corpus

    entries = dict(corpus.CORPUS)
    del entries["quorum-2f"]
    monkeypatch.setattr(corpus, "CORPUS", entries)
    monkeypatch.setattr(corpus, "NOT_CAUGHT", {"quorum-2f": "found by `hotswarm fuzz` only"})
    assert main(["check", "--mutant", "quorum-2f"]) == 2
    assert "no bounded check scenario: found by `hotswarm fuzz` only" in capsys.readouterr().err


def test_bad_input_exits_2(tmp_path, capsys):
    assert main(["check", "--mutant", "no-such-mutant"]) == 2
    assert main(["check", "--network", "carrier-pigeon"]) == 2
    (tmp_path / "junk.json").write_text("{}")
    assert main(["replay", str(tmp_path / "junk.json")]) == 2
    assert main(["replay", str(tmp_path / "missing.json")]) == 2


def test_mutants_lists_the_corpus(capsys):
    assert main(["mutants", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 14 and {r["name"] for r in rows if r["caught_by"]} >= {"quorum-2f", "no-timeout-view-change", "two-chain-no-tc"}


def test_replay_accepts_the_fuzzers_schedules(capsys):
    from pathlib import Path

    import pytest

    files = sorted((Path(__file__).resolve().parents[2] / "corpus" / "fuzz").glob("*.json"))
    if not files:
        pytest.skip("no fuzzer schedules in corpus/fuzz")
    for path in files:
        assert main(["replay", "--quiet", str(path)]) == 1, path.name
        assert "reproduced" in capsys.readouterr().out


def test_the_saved_model_check_counterexamples_still_reproduce(capsys):
    from pathlib import Path

    files = sorted((Path(__file__).resolve().parents[2] / "corpus" / "model_check").glob("*.json"))
    assert len(files) >= 6
    for path in files:
        assert main(["replay", "--quiet", str(path)]) == 1, path.name
        assert "reproduced" in capsys.readouterr().out
