"""hotswarm serve in a real browser: Playwright drives Debian's Chromium against the server on loopback.

Screenshots are saved under $HOTSWARM_TEST_ARTIFACTS (default test-artifacts/serve) for people to look at."""

from __future__ import annotations

import os
import shutil
import threading
from pathlib import Path

import pytest
from counterexample_corpus import root as corpus_root

from adversaries.scenario import Scenario
from hotswarm.web.server import Explorer, discover, make_server
from hotswarm.web.views import Walk, node_fields

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# Debian's Chromium as root on a machine with no outside network: no sandbox, no background connections
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
AGREEMENT = corpus_root() / "model_check" / "no-lock-check-Agreement.json"
ARTIFACTS = Path(os.environ.get("HOTSWARM_TEST_ARTIFACTS", "test-artifacts")) / "serve"

playwright_api = pytest.importorskip("playwright.sync_api")
if not Path(CHROMIUM).exists():
    if os.environ.get("CI"):
        raise RuntimeError("Chromium is missing: .ci/run installs Debian's chromium package")
    pytest.skip("Debian's chromium is not installed (apt-get install chromium)", allow_module_level=True)


@pytest.fixture(scope="module")
def trials_folder(tmp_path_factory):
    from hotswarm.cli import main

    out = tmp_path_factory.mktemp("trials") / "small"
    assert main(["trials", "--trials", "2", "--envs", "obstacles", "--situations", "B", "--grid", "10x10",
                 "--jobs", "1", "--out", str(out), "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def site(tmp_path_factory, trials_folder):
    broken = tmp_path_factory.mktemp("bad") / "broken.json"
    broken.write_text('{"format": "hotstuff-schedule/1", "events": [[')
    explorer = Explorer(discover([str(AGREEMENT), str(broken), str(trials_folder)]), Walk(Scenario.make(4).model(), "n=4"))
    server = make_server(explorer, "127.0.0.1", 0, quiet=True)
    threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}", {s.name: s.id for s in explorer.sources}
    server.shutdown()
    server.server_close()


@pytest.fixture(scope="module")
def browser():
    with playwright_api.sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield launched
        launched.close()


@pytest.fixture()
def page(browser):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    opened = context.new_page()
    yield opened
    context.close()


def _shot(page, name: str) -> None:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=True)


def _committed_cells(page) -> list[str]:
    return page.locator('table.nodes tr[data-field="committed"] td').all_inner_texts()


def test_a_corpus_agreement_counterexample_stepped_to_the_violation(site, page):
    base, ids = site
    page.goto(f"{base}/#/s/{ids[AGREEMENT.name]}?step=0")
    page.wait_for_selector("#step-title")
    assert "Step 0 of 37" in page.inner_text("#step-title")
    page.keyboard.press("j")
    assert "Step 1 of 37" in page.inner_text("#step-title") and page.url.endswith("step=1")
    page.keyboard.press("v")  # jump to the violating step
    assert "Step 37 of 37" in page.inner_text("#step-title")
    committed = _committed_cells(page)
    # nodes 0 and 2 committed conflicting blocks at position 0 (the corpus entry's Agreement violation)
    assert committed[0].startswith("v1 c9fff3") and committed[2].startswith("v4 cf3831")
    assert page.locator('.verdicts .fails[data-property="Agreement"]').count() == 1
    assert "conflicting blocks" in page.inner_text("#summary")
    page.wait_for_selector("#diagram svg rect.selected-step")  # the chart comes after the steps, with the step marked
    _shot(page, "counterexample-agreement")
    page.goto(f"{base}/#/s/{ids[AGREEMENT.name]}?step=12")  # a link opens the exact moment
    page.reload()
    page.wait_for_selector("#step-title")
    assert "Step 12 of 37" in page.inner_text("#step-title")


def test_three_interactive_steps_show_what_the_spec_apply_gives(site, page):
    base, _ = site
    model = Scenario.make(4).model()
    state = model.initial_state()
    page.goto(f"{base}/#/explore")
    page.wait_for_selector("#enabled a")
    for choice in (0, 1, 0):
        page.locator(f'#enabled li[data-index="{choice}"] a').click()
        state = model.apply(state, model.enabled_events(state)[choice])[0]
        page.wait_for_function("n => document.querySelectorAll('#trail li').length === n", arg=len(page.url.split("path=")[-1].split(".")) + 1)
        for node, node_state in enumerate(state.nodes):
            cells = page.locator(f'table.nodes td[data-node="{node}"]').all_inner_texts()
            assert cells == list(node_fields(node_state).values())
    assert page.url.endswith("path=0.1.0")
    _shot(page, "explore-three-steps")
    page.click("#back")
    page.wait_for_function("() => location.hash.endsWith('path=0.1')")


def test_a_trial_replay_moves_with_the_slider_and_the_event_log(site, page, trials_folder):
    base, ids = site
    page.goto(f"{base}/#/trial/{ids[trials_folder.name]}/0")
    page.wait_for_selector("#round-slider")
    assert "round 0 of" in page.inner_text("#round-label")
    page.locator("#round-slider").fill("5")
    assert "round 5 of" in page.inner_text("#round-label") and page.url.endswith("round=5")
    event = page.locator("#log li").last
    target_round = event.get_attribute("data-round")
    event.click()
    assert f"round {target_round} of" in page.inner_text("#round-label")
    assert page.locator("#log li.current").count() >= 1
    _shot(page, "trial-replay")


def test_a_malformed_file_and_an_unknown_path_give_error_pages(site, page):
    base, ids = site
    page.goto(f"{base}/#/s/{ids['broken.json']}")
    page.wait_for_selector("#error")
    assert "broken.json" in page.inner_text("#error")
    _shot(page, "malformed-file")
    response = page.goto(f"{base}/no/such/page")
    assert response.status == 404
    page.goto(f"{base}/#/s/{ids[AGREEMENT.name]}")  # and the server still serves
    page.wait_for_selector("#step-title")


@pytest.fixture(scope="module")
def audit_report(tmp_path_factory):
    """A real failing audit: a mutant of the rules, stopped at its first failed check."""
    from hotswarm.cli import main

    out = tmp_path_factory.mktemp("audit") / "audit-out"
    assert main(["audit", "--profile", "quick", "--rules", "vote-twice", "--fail-fast", "--quiet", "--out", str(out),
                 "--json", str(out / "report.json")]) == 1
    return out / "report.json"


def test_an_audit_shows_failures_first_and_links_its_counterexamples(browser, audit_report):
    explorer = Explorer.from_paths([str(audit_report)])
    server = make_server(explorer, "127.0.0.1", 0, quiet=True)
    threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True).start()
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    page = context.new_page()
    try:
        page.goto(f"http://127.0.0.1:{server.server_address[1]}/")  # one PATH: / opens it
        page.wait_for_selector("#checks")
        assert "failed" in page.inner_text("#summary")
        first = page.locator("#checks tbody tr").first
        assert first.get_attribute("class") == "failed" and "FAIL" in first.inner_text()
        links = page.locator("#counterexamples a")
        assert links.count() >= 1
        _shot(page, "audit")
        links.first.click()
        page.wait_for_selector("#step-title")
        assert "reproduced" in page.inner_text("#summary")
    finally:
        context.close()
        server.shutdown()
        server.server_close()
