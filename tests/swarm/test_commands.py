"""`hotswarm trials` and `hotswarm explore`: files, determinism, and bad input (exit 2, one line)."""

import json

import pytest

import swarm.campaign
from hotswarm.cli import main

SMALL = ["--trials", "2", "--grid", "8x8", "--no-progress"]


def test_trials_writes_results_table_and_plot_deterministically(tmp_path, capsys):
    assert main(["trials", *SMALL, "--jobs", "1", "--out", str(tmp_path / "one")]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("seed 0: 2 trials x 2 environments x 4 situations, n=4, k=1, grid 8x8, rules hotstuff\n")
    assert "open       A        2" in printed and "open       A-f      2" in printed and "obstacles  C        2" in printed
    assert "the paper's comparisons (B against A) and the cost of consensus (B against A-f)" in printed
    files = sorted(p.name for p in (tmp_path / "one").iterdir())
    assert files == ["results.csv", "results.json", "rounds.png", "summary.txt"]
    assert main(["trials", *SMALL, "--jobs", "2", "--out", str(tmp_path / "two")]) == 0
    first = (tmp_path / "one" / "results.json").read_text()
    assert first == (tmp_path / "two" / "results.json").read_text()  # same seed, any executor: same bytes
    document = json.loads(first)
    assert len(document["trials"]) == 16 and [r["situation"] for r in document["summary"]] == ["A", "A-f", "B", "C"] * 2
    assert document["parameters"]["rules"] == "hotstuff" and {row["rules"] for row in document["trials"]} == {"hotstuff"}
    assert [row["environment"] for row in document["comparisons"]] == ["open", "obstacles"]
    csv_lines = (tmp_path / "one" / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 17 and csv_lines[0].startswith("environment,situation,index,") and csv_lines[0].endswith(",rules")
    assert all(row["false_completions"] == 0 for row in document["trials"] if row["situation"] != "C")


def test_a_failed_campaign_leaves_nothing_in_out(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(swarm.campaign, "write_results", broken)
    with pytest.raises(OSError):
        main(["trials", *SMALL, "--jobs", "1", "--situations", "A", "--envs", "open", "--out", str(tmp_path / "out")])
    assert list(tmp_path.iterdir()) == []


def test_explore_draws_the_map(tmp_path, capsys):
    png = tmp_path / "map.png"
    assert main(["explore", "--seed", "3", "--grid", "10x10", "--situation", "B", "--out", str(png)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("seed 3: trial 0, environment obstacles, situation B, n=4, k=1, grid 10x10")
    assert "target_confirmed" in printed and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("map_text, extra, message", [
    ("S..\n.x.\n..T\n", [], "bad character 'x' at line 2, column 2"),
    ("S..\n..\n..T\n", [], "ragged rows: line 2 has 2 cells"),
    ("..#T\nS.#.\n", [], "target cell (1, 3) is unreachable"),
    ("S..\n.#.\n...\n", ["--target", "1,1"], "target cell (1, 1) is inside an obstacle"),
])
def test_bad_map_files_exit_2_naming_the_problem(tmp_path, capsys, map_text, extra, message):
    path = tmp_path / "bad.map"
    path.write_text(map_text)
    out = tmp_path / "out"
    assert main(["trials", "--map", str(path), *extra, "--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--n", "3", "--byzantine", "1"], "n = 3 < 3k+1 = 4"),
    (["--grid=-4x5"], "grid size must be positive"),
    (["--grid", "20by20"], "grid must be WIDTHxHEIGHT"),
    (["--trials", "0"], "--trials must be at least 1"),
    (["--situations", "A,D"], "--situations takes a comma-separated subset of A,A-f,B,C"),
    (["--strategy", "nonsense"], "unknown strategy 'nonsense'"),
    (["--target", "30,30"], "outside the 20x20 grid"),
    (["--density", "-0.1"], "--density must be in [0, 1)"),
    (["--rules", "hotstuff,nonsense"], "unknown rules 'nonsense'"),
    (["--rules", ","], "--rules names no rules"),
])
def test_bad_arguments_exit_2(tmp_path, capsys, args, message):
    assert main(["trials", *args, "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_explore_hands_its_flight_to_mavlink_output(tmp_path, capsys):
    tlog, plans = tmp_path / "flight.tlog", tmp_path / "plans"
    args = ["explore", "--seed", "1", "--grid", "8x8", "--out", str(tmp_path / "m.png"), "--mavlink", f"tlog:{tlog}", "--plan", str(plans)]
    assert main(args) == 0
    assert "MAVLink: 1 flight, 4 vehicles" in capsys.readouterr().out
    assert tlog.stat().st_size > 0 and len(list(plans.glob("*.plan"))) == 4


A_F_OPEN, A_F_OBSTACLES = 129.067, 149.067
# Per environment: share of B trials below A's slowest, B / A, A-f / A, B / A-f (mean rounds).
COMPARED = {"open": (0.7333, 1.5657, 1.2954, 1.2087), "obstacles": (0.8667, 1.5267, 1.0755, 1.4195)}


@pytest.mark.slow
def test_default_replication_figures_are_pinned(tmp_path):
    """A, B and C as before A-f joined the default replication; A-f and the comparisons pinned since."""
    assert main(["trials", "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    document = json.loads((tmp_path / "out" / "results.json").read_text())
    means = {(row["environment"], row["situation"]): row["mean"] for row in document["summary"]}
    assert means == {("open", "A"): 99.633, ("open", "A-f"): A_F_OPEN, ("open", "B"): 156.0, ("open", "C"): 760.267,
                     ("obstacles", "A"): 138.6, ("obstacles", "A-f"): A_F_OBSTACLES, ("obstacles", "B"): 211.6,
                     ("obstacles", "C"): 614.267}
    assert all(row["false_completions"] == 0 for row in document["summary"] if row["situation"] != "C")
    compared = {row["environment"]: (row["b_below_a_max"], row["b_over_a"], row["a_f_over_a"], row["b_over_a_f"])
                for row in document["comparisons"]}
    assert compared == COMPARED


def test_results_do_not_depend_on_the_hash_seed(tmp_path):
    import os
    import subprocess
    import sys

    outputs = []
    for hash_seed in ("1", "4242"):
        out = tmp_path / f"out-{hash_seed}"
        command = [sys.executable, "-m", "hotswarm.cli", "trials", "--trials", "2", "--grid", "10x10", "--radio-range", "4",
                   "--jobs", "1", "--no-progress", "--out", str(out)]
        subprocess.run(command, check=True, capture_output=True, env={**os.environ, "PYTHONHASHSEED": hash_seed})
        outputs.append((out / "results.json").read_bytes())
    assert outputs[0] == outputs[1]


def test_trials_under_several_protocols_pairs_their_trials_and_records_the_rules(tmp_path, capsys):
    argv = ["trials", "--trials", "1", "--envs", "open", "--situations", "A,A-f,B", "--grid", "6x6", "--jobs", "1", "--no-progress"]
    assert main([*argv, "--rules", "hotstuff,commit-two-chain", "--out", str(tmp_path / "both")]) == 0
    printed = capsys.readouterr().out
    assert "1 trials x 1 environments x 3 situations x 2 protocols, n=4, k=1, grid 6x6, rules hotstuff,commit-two-chain" in printed
    assert printed.count("\ncommit-two-chain open ") == 4  # three situations and one line of comparisons
    both = json.loads((tmp_path / "both" / "results.json").read_text())
    assert both["parameters"]["rules"] == ["hotstuff", "commit-two-chain"]
    assert [t["rules"] for t in both["trials"]] == ["hotstuff"] * 3 + ["commit-two-chain"] * 3
    assert main([*argv, "--out", str(tmp_path / "alone")]) == 0
    alone = json.loads((tmp_path / "alone" / "results.json").read_text())
    assert both["trials"][:3] == alone["trials"]  # hotstuff's trials are a hotstuff-only run's, byte for byte
    assert [(t["world_seed"], t["agent_seed"]) for t in both["trials"][3:]] == [(t["world_seed"], t["agent_seed"]) for t in alone["trials"]]


def test_explore_runs_one_trial_under_one_named_protocol(tmp_path, capsys):
    argv = ["explore", "--grid", "6x6", "--env", "open", "--situation", "A-f", "--out", str(tmp_path / "m.png")]
    assert main([*argv, "--rules", "commit-two-chain"]) == 0
    assert capsys.readouterr().out.splitlines()[0].endswith(", rules commit-two-chain")
    assert main([*argv, "--force", "--rules", "hotstuff,commit-two-chain"]) == 2
    error = capsys.readouterr().err
    assert "--rules takes one name, got 'hotstuff,commit-two-chain'" in error and error.count("\n") == 1
