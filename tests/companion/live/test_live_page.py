"""The live page in a real headless browser (Debian's Chromium, driven by Playwright) during a
real `hil-landing land --view`: it loads, its image updates, its numbers change, it shows the
end of the landing."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

import pytest

sync_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# Flags of a headless Chromium on a machine with no network: no first-run, sync or update calls.
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed "
                                                          "(apt install chromium)")]


@pytest.fixture
def landing_with_view():
    """`hil-landing land --view` on a free port, and the page's address."""
    proc = subprocess.Popen([sys.executable, "-m", "companion.cli", "land", "--view",
                             "127.0.0.1:0", "--start", "1.5,-1,5,60", "--pace", "2", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = None
        for line in proc.stderr:
            found = re.search(r"live view: (http://\S+)", line)
            if found:
                url = found.group(1)
                break
        assert url is not None, "land --view printed no address"
        yield proc, url
    finally:
        if proc.poll() is None:
            proc.terminate()
        proc.wait(timeout=30)


@pytest.fixture
def browser():
    with sync_api.sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield chromium
        finally:
            chromium.close()


def test_the_page_follows_a_landing_live(landing_with_view, browser):
    proc, url = landing_with_view
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.goto(url)
    # the image updates: frames arrive one after another
    page.wait_for_function("window.liveStats.framesShown >= 5", timeout=60_000)
    assert page.evaluate("window.liveStats.frameWidth") == 640  # a decoded image
    shown = page.evaluate("window.liveStats.framesShown")
    altitude = page.text_content("#numbers")
    page.wait_for_function(f"window.liveStats.framesShown >= {shown + 10}", timeout=30_000)
    assert page.text_content("#numbers") != altitude  # the numbers change as it flies
    assert page.text_content("#trial") == "landing"
    assert "OFFBOARD" in page.text_content("#numbers")
    # to the end of the trial; the DUT's stages as the samples brought them, in order (waiting
    # for a stage on screen missed a short one on a loaded CI machine)
    page.wait_for_function("document.getElementById('phase').textContent.startsWith('ended')",
                           timeout=120_000)
    assert page.text_content("#phase") == "ended: success"
    assert page.text_content("#stage") == "landed"
    stages = page.evaluate("window.liveStats.stagesSeen")
    assert stages[0] == "align" and "descend" in stages and stages[-1] == "landed", stages
    assert page.evaluate("window.liveStats.lastAltitude") < 0.9  # below H_L at the end
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0 and json.loads(out)["outcome"] == "success"
