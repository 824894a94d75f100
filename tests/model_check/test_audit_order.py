"""The audit runs its checks cheapest first, and --fail-fast stops at the first failed one."""

from pathlib import Path

from hotstuff_spec import HOTSTUFF
from model_check.audit import MEASURED_SECONDS, PROFILES, check_units, run_audit


def _units(profile_name: str) -> list[str]:
    return [unit for unit, _ in check_units(PROFILES[profile_name], HOTSTUFF, "hotstuff", Path("unused"), 0, None)]


def test_every_unit_of_the_quick_and_ci_profiles_is_measured_and_runs_cheapest_first():
    for name in ("quick", "ci"):
        units = _units(name)
        assert set(units) == set(MEASURED_SECONDS[name]), name
        costs = [MEASURED_SECONDS[name][unit] for unit in units]
        assert costs == sorted(costs), name
    assert _units("quick")[:4] == ["hostile-input", "boundaries", "memo", "exhaustive/honest n=4 v<=1"]


def test_an_unmeasured_profile_keeps_its_listing_order():
    assert _units("deep") == ["proofs", "decisions", "hostile-input", "elections", "timers", "fifo", "step-contract", "step-contract/long walk",
                              "boundaries", "memo", *(f"exhaustive/{entry.label}" for entry in PROFILES["deep"].exhaustive),
                              "mutants", "fuzz", "twins", "corpus"]


def test_fail_fast_stops_at_the_first_failed_check(tmp_path):
    outcomes, summary = run_audit("quick", "quorum-2f", tmp_path, fail_fast=True)
    assert [o.key for o in outcomes] == ["hostile-input/malformed messages are rejected"]  # a 2-voter QC is a quorum to it
    assert not outcomes[0].passed and outcomes[0].message.startswith("QC below the quorum: accepted")
    assert summary["passed"] is False and summary["fail_fast"] is True and summary["checks"] == 1
