"""`hotswarm twins --stepping`: the kernel by default for the hotstuff rules, else packed stepping for
enumeration, else the question trie (samples, and wherever packed stepping does not cover the rules),
said in the output; same results."""

from __future__ import annotations

import json

import pytest

import adversaries.twins_kernel
import model_check.twins_packed
from hotswarm.cli import main


def _summary(tmp_path, capsys, *argv) -> tuple[int, str, dict]:
    path = tmp_path / "summary.json"
    status = main(["twins", *argv, "--quiet", "--jobs", "1", "--json", str(path), "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out
    summary = json.loads(path.read_text())
    for varying in ("seconds", "scenarios_per_second", "stepping"):
        summary.pop(varying)
    if summary["violation"] is not None:
        summary["violation"].pop("file")
    return status, out, summary


def test_the_kernel_is_the_default_for_hotstuff_and_agrees_with_packed_stepping_and_the_trie(tmp_path, capsys):
    for argv in (["--views", "2"], ["--views", "6", "--sample", "40", "--seed", "3"],
                 ["--views", "5", "--sample", "40", "--seed", "3", "--twins", "2", "--all"]):  # unsafe: 2 twins, f = 1
        auto, packed, trie = (_summary(tmp_path, capsys, *argv, *stepping)
                              for stepping in ([], ["--stepping", "packed"], ["--stepping", "trie"]))
        assert "stepping: kernel (the hotstuff handlers on numbers)" in auto[1]
        assert "stepping: packed" in packed[1] and "stepping: trie (as asked)" in trie[1]
        for summary in (auto[2], packed[2], trie[2]):
            for shrunk in ("raw_length", "shrunk_length", "shrunk_property"):  # the shrinker's, on a wall-clock budget
                (summary["violation"] or {}).pop(shrunk, None)
        assert (auto[0], auto[2]) == (packed[0], packed[2]) == (trie[0], trie[2])
    assert auto[0] == 1 and auto[2]["unsafe"] > 0


@pytest.mark.parametrize("argv", [
    ["--views", "2", "--mutant", "twin-votes-per-node"],
    ["--views", "2", "--mutant", "quorum-2f", "--all"],
])
def test_packed_stepping_is_the_default_for_enumeration_the_kernel_does_not_cover(tmp_path, capsys, argv):
    packed = _summary(tmp_path, capsys, *argv)
    trie = _summary(tmp_path, capsys, *argv, "--stepping", "trie")
    assert "stepping: packed (node steps remembered across scenarios)" in packed[1]
    assert "stepping: trie (as asked)" in trie[1]
    assert (packed[0], packed[2]) == (trie[0], trie[2])


def test_samples_the_kernel_does_not_cover_run_on_the_trie_unless_packed_is_asked_for(tmp_path, capsys):
    argv = ["--views", "6", "--sample", "40", "--seed", "3", "--mutant", "commit-two-chain"]
    auto = _summary(tmp_path, capsys, *argv)
    packed = _summary(tmp_path, capsys, *argv, "--stepping", "packed")
    assert "stepping: trie (the kernel does not cover this: it transcribes the hotstuff rules only, not " \
           "commit-two-chain; samples share few steps)" in auto[1]
    assert "stepping: packed" in packed[1]
    assert (auto[0], auto[2]) == (packed[0], packed[2])


def test_the_kernel_asked_for_rules_it_does_not_cover_is_a_usage_error(capsys):
    assert main(["twins", "--views", "1", "--quiet", "--jobs", "1", "--stepping", "kernel", "--mutant", "quorum-2f"]) == 2
    assert "--stepping kernel does not cover this: it transcribes the hotstuff rules only" in capsys.readouterr().err


def test_rules_packed_stepping_does_not_cover_fall_back_to_the_trie(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(adversaries.twins_kernel, "unsupported", lambda space, rules, sync_views: "another reason")
    monkeypatch.setattr(model_check.twins_packed, "unsupported", lambda space, rules, sync_views: "a reason")
    status, out, _ = _summary(tmp_path, capsys, "--views", "1")
    assert status == 0 and "stepping: trie (packed stepping does not cover this: a reason)" in out
    assert main(["twins", "--views", "1", "--quiet", "--jobs", "1", "--stepping", "packed"]) == 2
    assert "--stepping packed does not cover this: a reason" in capsys.readouterr().err
