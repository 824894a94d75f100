"""--format and --dpi on every command that draws: they reach the file; bad values exit 2 before any work."""

from pathlib import Path

import pytest

from hotswarm.cli import main

SCHEDULE = Path(__file__).resolve().parents[2] / "corpus" / "model_check" / "quorum-2f-QuorumIntegrity.json"
SMALL_TRIALS = ["trials", "--trials", "1", "--grid", "6x6", "--envs", "open", "--situations", "A", "--no-progress"]
SMALL_EXPLORE = ["explore", "--seed", "2", "--grid", "6x6", "--env", "open"]


@pytest.mark.parametrize("format", ["svg", "pdf"])
def test_trials_writes_the_box_plot_in_the_format_asked(tmp_path, capsys, figures, format):
    assert main([*SMALL_TRIALS, "--format", format, "--out", str(tmp_path / "out")]) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["results.csv", "results.json", f"rounds.{format}", "summary.txt"]
    figures.assert_file(tmp_path / "out" / f"rounds.{format}", format)
    assert f"rounds.{format}" in capsys.readouterr().out


def test_explore_map_pixels_follow_dpi_and_the_format_follows_the_suffix(tmp_path, capsys, figures):
    assert main([*SMALL_EXPLORE, "--dpi", "60", "--out", str(tmp_path / "low.png")]) == 0
    assert main([*SMALL_EXPLORE, "--dpi", "120", "--out", str(tmp_path / "high.png")]) == 0
    low, high = figures.png_size(tmp_path / "low.png"), figures.png_size(tmp_path / "high.png")
    assert abs(high[0] - 2 * low[0]) <= 1 and abs(high[1] - 2 * low[1]) <= 1
    assert main([*SMALL_EXPLORE, "--out", str(tmp_path / "map.pdf")]) == 0
    figures.assert_file(tmp_path / "map.pdf", "pdf")
    assert main([*SMALL_EXPLORE, "--format", "svg", "--out", str(tmp_path / "map")]) == 0
    figures.assert_file(tmp_path / "map.svg", "svg")
    assert f"map: {tmp_path / 'map.svg'}" in capsys.readouterr().out


def test_replay_draws_the_chart_in_each_format(tmp_path, capsys, figures):
    assert main(["replay", str(SCHEDULE), "--quiet", "--figure", str(tmp_path / "chart.pdf"), "--svg", str(tmp_path / "chart.svg")]) == 1
    figures.assert_file(tmp_path / "chart.pdf", "pdf")
    figures.assert_file(tmp_path / "chart.svg", "svg")
    assert main(["replay", str(SCHEDULE), "--quiet", "--figure", str(tmp_path / "chart"), "--format", "png", "--dpi", "80"]) == 1
    figures.assert_file(tmp_path / "chart.png", "png")
    assert f"chart: {tmp_path / 'chart.png'}" in capsys.readouterr().out


@pytest.mark.parametrize("arguments", [
    [*SMALL_EXPLORE, "--dpi", "10"],
    [*SMALL_EXPLORE, "--dpi", "many"],
    [*SMALL_EXPLORE, "--format", "jpg"],
    [*SMALL_TRIALS, "--dpi", "5000"],
    ["replay", str(SCHEDULE), "--format", "gif", "--figure", "x"],
])
def test_bad_format_or_dpi_exits_2(tmp_path, capsys, arguments):
    with pytest.raises(SystemExit) as caught:
        main([*arguments, "--out", str(tmp_path / "out")] if arguments[0] != "replay" else arguments)
    error = capsys.readouterr().err
    assert caught.value.code == 2 and ("argument --dpi" in error or "argument --format" in error)


@pytest.mark.parametrize("arguments, complaint", [
    ([*SMALL_EXPLORE, "--out", "map.png", "--format", "pdf"], "ends in .png but the format asked for is pdf"),
    ([*SMALL_EXPLORE, "--out", "map.jpg"], "not .jpg"),
    (["replay", str(SCHEDULE), "--figure", "chart.gif"], "not .gif"),
    (["replay", str(SCHEDULE), "--svg", "chart.png"], "ends in .png but the format asked for is svg"),
    (["check", "--mutant", "quorum-2f", "--quiet", "--figure", "chart.svg", "--format", "pdf"], "ends in .svg"),
])
def test_a_figure_name_contradicting_its_format_exits_2_before_any_work(tmp_path, capsys, arguments, complaint):
    arguments = [str(tmp_path / a) if a.startswith(("map.", "chart.")) else a for a in arguments]
    assert main(arguments) == 2
    captured = capsys.readouterr()
    assert complaint in captured.err and not {"seed", "schedule", "states"} & set(captured.out.split())
    assert list(tmp_path.iterdir()) == []
