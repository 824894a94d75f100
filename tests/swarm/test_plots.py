"""The swarm figures: each format is a valid file; the box plot and the map name every marker and cell class in their legends."""

from dataclasses import replace

import pytest

from swarm.plots import box_plot, map_plot, reachable_cells
from swarm.trial import Trial, TrialResult, TrialSpec

# A ring of obstacles encloses the free cell (2, 2): a map with every cell class.
RING_MAP = "S....\n.###.\n.#.#.\n.###.\n....T\n"


def _result(environment, situation, index, rounds, success, bound=100) -> TrialResult:
    return TrialResult(situation=situation, environment=environment, index=index, world_seed=index, agent_seed=index, n=4, k=1,
                       width=8, height=8, byzantine_agents=[] if situation == "A" else [3], rounds=rounds, success=success,
                       failed_at_bound=not success, bound=bound, lower_bound=10, false_completions=0, messages_per_agent=[1] * 4,
                       bytes_per_agent=[1] * 4, consensus_latency=None, consensus_steps=0, rejected_reports=0)


# Failed trials stop at their bound: open C fails 2 of 4, obstacles C 3 of 4.
ROUNDS = {"open": {"A": (20, 25, 30, 80), "B": (30, 35, 40, 45), "C": (60, 100, 100, 95)},
          "obstacles": {"A": (22, 26, 31, 50), "B": (33, 36, 41, 47), "C": (90, 90, 70, 90)}}
BOUNDS = {"open": 100, "obstacles": 90}
CAMPAIGN = [_result(env, sit, i, rounds, rounds < BOUNDS[env], BOUNDS[env])
            for env, by_situation in ROUNDS.items() for sit, rounds_list in by_situation.items() for i, rounds in enumerate(rounds_list)]


@pytest.fixture(scope="module")
def ring_trial():
    spec = TrialSpec(environment="obstacles", situation="B", map_text=RING_MAP, width=5, height=5, world_seed=1, agent_seed=2)
    world = spec.validate().world()
    return Trial(spec, world).run(), world


@pytest.mark.parametrize("format", ["png", "svg", "pdf"])
def test_box_plot_writes_each_format(tmp_path, figures, format):
    written = box_plot(CAMPAIGN, tmp_path / f"rounds.{format}", title="campaign", dpi=72)
    figures.assert_file(written, format)


def test_box_plot_legend_names_every_marker_and_shows_failure_rates(tmp_path, figures):
    text = figures.svg_text(box_plot(CAMPAIGN, tmp_path / "rounds.svg"))
    for label in ("median", "mean", "quartiles (box)", "whiskers: 1.5 IQR", "outlier", "failed trial", "failure bound"):
        assert label in text
    assert text.count("failed 0/4") == 4 and "failed 2/4\n(50%)" in text and "failed 3/4\n(75%)" in text


def test_box_plot_panels_share_the_rounds_axis(tmp_path, figures, monkeypatch):
    import matplotlib.figure

    seen = {}
    original = matplotlib.figure.Figure.savefig

    def spy(self, *args, **kwargs):
        seen["limits"] = [axis.get_ylim() for axis in self.axes]
        return original(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    box_plot(CAMPAIGN, tmp_path / "rounds.png", dpi=60)
    first, second = seen["limits"]
    assert first == second and first[0] == 0 and first[1] >= 100


def test_box_plot_resolution_follows_dpi(tmp_path, figures):
    low = figures.png_size(box_plot(CAMPAIGN, tmp_path / "low.png", dpi=80))
    high = figures.png_size(box_plot(CAMPAIGN, tmp_path / "high.png", dpi=160))
    assert high == (2 * low[0], 2 * low[1])


@pytest.mark.parametrize("format", ["png", "svg", "pdf"])
def test_map_plot_writes_each_format(tmp_path, figures, ring_trial, format):
    result, world = ring_trial
    figures.assert_file(map_plot(result, world, tmp_path / f"map.{format}", dpi=72), format)


def test_map_legend_names_every_cell_class_and_agent(tmp_path, figures, ring_trial):
    result, world = ring_trial
    assert world.index((2, 2)) not in reachable_cells(world)
    text = figures.svg_text(map_plot(result, world, tmp_path / "map.svg"))
    for label in ("marked", "unmarked", "obstacle", "free, unreachable", "start (home)", "target", "final position"):
        assert label in text
    assert all(f"agent {i}" in text for i in range(result.n)) and f"agent {result.byzantine_agents[0]} (Byzantine)" in text


def test_map_ticks_are_whole_cells(tmp_path, figures, ring_trial):
    result, world = ring_trial
    lines = figures.svg_text(map_plot(result, world, tmp_path / "map.svg")).splitlines()
    numbers = [line for line in lines if line.strip().lstrip("-").replace(".", "", 1).isdigit()]
    assert numbers and all("." not in n for n in numbers)


def test_map_without_unreachable_cells_leaves_that_class_out(tmp_path, figures, ring_trial):
    result, world = ring_trial
    open_world = replace(world, free=tuple(True for _ in world.free))
    text = figures.svg_text(map_plot(result, open_world, tmp_path / "map.svg"))
    assert "free, unreachable" not in text and "unmarked" in text
