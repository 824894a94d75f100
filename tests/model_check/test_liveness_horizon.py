"""A liveness horizon counts views from the view at GST, so timeouts before GST never eat into the window.

With GST after 3 steps the GST adversary remembers the highest honest view at GST (the premise
window is sought from there, and the horizon counts from there: `GlobalStabilisation.last_view`),
so runs that differ only in it are distinct states."""

from adversaries.gst import GlobalStabilisation
from adversaries.scenario import Scenario
from model_check.checking import check_hotstuff
from model_check.hotstuff import Bounds, liveness_scenario

ASYNCHRONOUS = Scenario.make(byzantine={3: "silent"}, network={"lossy": True, "timeouts": "always"})


def _check(horizon: int, gst: int):
    # the model's own view bound leaves room for the gst pre-GST steps to raise the view at GST
    return check_hotstuff(liveness_scenario(ASYNCHRONOUS, horizon, gst), Bounds(max_view=horizon + gst + 1), liveness=True)


def test_spec_is_live_at_horizon_8_when_synchronous_from_the_start():
    report = _check(8, 0)
    assert report.verdict == "ok" and report.result.distinct_states == 816


def test_the_horizon_counts_from_the_view_at_gst():
    adversary = GlobalStabilisation(gst=3, horizon=8, remember_gst_view=True)
    assert adversary.last_view(2) is None  # before GST nothing freezes: the 3 steps bound the run
    assert adversary.last_view((3, 1)) == 8 and adversary.last_view((3, 3)) == 10
    assert GlobalStabilisation(gst=3, horizon=8).last_view(0) == 8  # safety checks: absolute
    assert GlobalStabilisation(gst=0, horizon=8, remember_gst_view=True).last_view(0) == 8


def test_a_horizon_too_short_for_the_window_after_gst_is_no_verdict_and_says_what_suffices():
    report = _check(8, 3)
    assert report.verdict == "inconclusive" and report.result.distinct_states == 52_556
    # from the view after GST on, the first 3 honest-led views start at 5 (4 is the silent replica's), due in 9
    assert "starts at view 5 and its commit is due in view 9; raise --views to 9" in report.inconclusive


def test_the_suggested_horizon_gives_a_verdict():
    report = _check(9, 3)
    assert report.verdict == "ok" and report.result.distinct_states == 59_921
