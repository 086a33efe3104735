"""The HTML reports in a real browser: headless Chromium loads each ``index.html`` from the file
system (the run report with its sweep section, the sweep's own page, the fleet's page), with no
console error or warning, no request off the file system, every chart drawn with a size, and a
screenshot that is not blank.

Skips, saying why, where no Chromium is installed (``apt-get install chromium`` on Debian;
``scripts/python-tests.sh`` tries it); ``WSNAV_CHROMIUM=/path/to/chrome`` picks another.
``WSNAV_SCREENSHOT=1`` also writes the run report's screenshot to ``docs/img/report.png``
(the README's picture).
"""

from __future__ import annotations

import os
import pathlib
import subprocess

import pytest

import wsnav

from browser import Browser, find_chromium, ink
from conftest import ROOT
from conftest import _cli, _cli_has_run

CHROMIUM = find_chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no Chromium on this machine (apt-get install chromium, or WSNAV_CHROMIUM=/path/to/chrome): the browser test cannot run",
)


@pytest.fixture(scope="module")
def browser():
    assert CHROMIUM is not None
    with Browser(CHROMIUM, width=1280, height=1600) as b:
        yield b


@pytest.fixture(scope="module")
def run_report(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("report")
    drive = wsnav.simulate("garage", seed=3, duration_s=240)
    # 240 s is shorter than the tyre monitor's learning phase: the run says so.
    with pytest.warns(wsnav.WsnavWarning, match="tyre monitor was still learning"):
        wsnav.run(drive, filter="fused,wheelspeed,gyro", gnss_outage_s=(120, 180), events=True, report=out, sweep_s=(10, 30, 60))
    return out / "index.html"


def _check(browser: Browser, page: pathlib.Path, sections: list) -> bytes:
    browser._events.clear()
    browser.load(page.resolve().as_uri())
    problems = browser.problems()
    assert problems == [], f"{page}: {problems}"
    assert browser.evaluate("document.title")
    for s in sections:
        assert browser.evaluate(f"!!document.getElementById({s!r})"), f"{page}: no #{s}"
    # Every chart laid out with a size, and drawn (lines, dots or a message saying why not).
    sizes = browser.evaluate("[...document.querySelectorAll('figure > svg')].map(s => { const r = s.getBoundingClientRect(); return [r.width, r.height, s.querySelectorAll('path,polyline,circle,text').length]; })")
    assert sizes, f"{page}: no chart"
    for w, h, drawn in sizes:
        assert w > 200 and h > 80 and drawn > 5, (page, sizes)
    png = browser.screenshot(scale=0.25)
    covered, colours = ink(png)
    assert covered > 0.03 and colours > 8, f"{page}: the screenshot looks blank ({covered:.1%} covered, {colours} colours)"
    return png


def test_the_run_report_with_its_sweep_loads_clean_and_draws(browser: Browser, run_report: pathlib.Path) -> None:
    _check(browser, run_report, ["verdict", "results", "trajectory", "outage", "calibration", "tyres", "sweep"])
    # The verdict is the first thing on the page, inside the first screen.
    top = browser.evaluate("document.getElementById('verdict').getBoundingClientRect().top")
    assert 0 < top < 400
    if os.environ.get("WSNAV_SCREENSHOT"):
        (ROOT / "docs" / "img" / "report.png").write_bytes(browser.screenshot())


def test_the_sweep_page_loads_clean(browser: Browser, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "sweep"
    s = wsnav.sweep(wsnav.simulate("garage", seed=4, duration_s=150), outage_s=(10, 30), step_s=20, report=out)
    assert s.filter is not None
    _check(browser, out / "index.html", ["verdict", "sweep"])


def test_the_fleet_page_loads_clean(browser: Browser, tmp_path: pathlib.Path) -> None:
    cli = _cli()
    if not _cli_has_run(cli):
        pytest.skip(f"{cli} is not built (cargo build --release -p wsnav-cli)")
    drives = tmp_path / "drives"
    drives.mkdir()
    for car in (1, 2):
        for day in (1, 2):
            sim = subprocess.run(
                [str(cli), "simulate", "--scenario", "garage", "--duration", "60", "--seed", f"{car}{day}",
                 "--vehicle-id", f"car{car}", "--out", str(drives / f"car{car}-day{day}.mcap")],
                capture_output=True, text=True, timeout=300,
            )
            assert sim.returncode == 0, sim.stderr
    out = tmp_path / "nightly"
    proc = subprocess.run([str(cli), "run", str(drives), "--out-dir", str(out), "--filter", "fused,both", "--gnss-outage", "30:-5"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    _check(browser, out / "index.html", ["verdict"])
