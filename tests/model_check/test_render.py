"""Sequence charts of counterexamples, in the terminal and as figures: glyphs per kind of step, views and partitions, the violating step, the lasso."""

from pathlib import Path

import pytest

from adversaries.scenario import Schedule
from model_check.render import chart_figure, sequence_chart
from model_check.replaying import replay_schedule

CORPUS = Path(__file__).resolve().parents[2] / "corpus"
SAFETY = CORPUS / "model_check" / "quorum-2f-QuorumIntegrity.json"  # 4 steps, the last one violates
CYCLE = CORPUS / "model_check" / "no-timeout-view-change-EveryHonestCommits.json"  # three timeouts, repeated forever
STUTTER = CORPUS / "model_check" / "lock-one-chain-EveryHonestCommits.json"  # ends where nothing is enabled
TWINS = CORPUS / "twins" / "commit-two-chain-CommitMonotone-twins-n4t1p2-26.40.19.54.27.50.17.51.json"  # partitions per view


def _verdict(path):
    return replay_schedule(Schedule.load(path))


def _figure_text(figures, tmp_path, path, **extra):
    verdict = _verdict(path)
    written = chart_figure(verdict.model, verdict.trace, tmp_path / "chart.svg", title=path.name, violated=verdict.property,
                           step=verdict.step, dpi=72, **extra)
    return figures.svg_text(written)


@pytest.mark.parametrize("format", ["png", "svg", "pdf"])
def test_chart_figure_writes_each_format(tmp_path, figures, format):
    verdict = _verdict(SAFETY)
    written = chart_figure(verdict.model, verdict.trace, tmp_path / "chart", format=format, dpi=72, violated=verdict.property,
                           step=verdict.step)
    assert written.suffix == f".{format}"
    figures.assert_file(written, format)


def test_chart_figure_resolution_follows_dpi(tmp_path, figures):
    verdict = _verdict(SAFETY)
    low = figures.png_size(chart_figure(verdict.model, verdict.trace, tmp_path / "low.png", dpi=60))
    high = figures.png_size(chart_figure(verdict.model, verdict.trace, tmp_path / "high.png", dpi=120))
    assert abs(high[0] - 2 * low[0]) <= 1 and abs(high[1] - 2 * low[1]) <= 1


def test_safety_chart_marks_the_violating_step_and_names_its_glyphs(tmp_path, figures):
    text = _figure_text(figures, tmp_path, SAFETY)
    assert "violating step (QuorumIntegrity)" in text and "\u25c0 QuorumIntegrity violated" in text
    assert "sent to itself" in text and "proposal" in text and "vote" in text
    assert "timeout" not in text and "lasso" not in text and "view boundary" not in text  # the legend lists what the chart shows


def test_cycle_chart_draws_the_loop_and_timeouts(tmp_path, figures):
    text = _figure_text(figures, tmp_path, CYCLE)
    assert "steps 1..3 repeat forever" in text and "lasso: loops forever" in text and "timeout" in text
    assert "violating step" not in text  # a lasso's violation is its whole cycle, no single step


def test_stutter_chart_draws_its_end_and_view_boundaries(tmp_path, figures):
    text = _figure_text(figures, tmp_path, STUTTER)
    assert "stutters forever: nothing is enabled" in text and "view boundary" in text
    assert all(f"view {v}" in text for v in range(1, 7)) and "Byzantine node (red name)" in text


def test_twins_chart_shows_each_views_partition(tmp_path, figures):
    text = _figure_text(figures, tmp_path, TWINS)
    assert "partition block (lifeline colour)" in text and "{0 2 0'} | {1 3}" in text and "{0 1 2 3} | {0'}" in text
    assert "commit" in text and "\u25c0 CommitMonotone violated" in text


def test_terminal_chart_tells_timeouts_self_deliveries_views_and_the_violation_apart():
    verdict = _verdict(TWINS)
    chart = sequence_chart(verdict.model, verdict.trace, violated=verdict.property, step=verdict.step).splitlines()
    timeout = next(line for line in chart if line.endswith("  timeout"))
    to_self = next(line for line in chart if "Proposal v1" in line and "o->self" in line)
    assert "~timeout~" in timeout and "o->self" not in timeout and "~timeout~" not in to_self
    assert any(line.strip().startswith("--- view 3, partition {0 1 2} | {3 0'}") for line in chart)
    assert chart[-1].startswith("  60") and chart[-1].endswith("<== CommitMonotone violated")


def test_terminal_chart_ends_a_stutter_and_marks_a_cycle():
    verdict = _verdict(STUTTER)
    assert sequence_chart(verdict.model, verdict.trace).endswith("(the run ends here and stutters forever: nothing is enabled)")
    verdict = _verdict(CYCLE)
    chart = sequence_chart(verdict.model, verdict.trace).splitlines()
    assert chart[2].endswith("<- cycle starts") and chart[-1].strip() == "(steps 1..3 repeat forever)"
