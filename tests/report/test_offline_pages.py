"""The offline HTML report in a real browser: Debian's Chromium, driven by Playwright.

Every page loads with no console error and no request beyond file:// (any other is refused and
fails the test), and every image decodes. The study's pages are exported with the saved outputs
(``--executed``: nbval has run the notebooks); a fixture notebook with an explorer is executed
for its static snapshot; the API reference's pages and their links are checked the same way.

Screenshots go to ``artifacts/browser/`` (ignored by git). Skipped only when Chromium is missing
(``/usr/bin/chromium``, or ``FORCEPOS_CHROMIUM``).
"""

import contextlib
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from browser import ARTIFACTS, REPO, chromium_context, chromium_missing

pytestmark = pytest.mark.skipif(chromium_missing() is not None, reason=str(chromium_missing()))

#: Notebooks exported to HTML and loaded offline: the study's own.
REPORT_NOTEBOOKS = sorted((REPO / "notebooks").glob("[0-9]*.ipynb"))
#: A notebook with a live explorer, executed for its report page (the snapshot).
EXPLORER_FIXTURE = REPO / "tests" / "data" / "explorer_fixture.ipynb"


@pytest.fixture(scope="module")
def context():
    with chromium_context() as ctx:
        yield ctx


def _report_command(*args):
    """``python -m forcepos.report ARGS`` in a subprocess, as a user runs it; must succeed."""
    proc = subprocess.run(
        [sys.executable, "-m", "forcepos.report", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def report(saved_report):
    """The offline report of the study's notebooks (``REPORT_NOTEBOOKS``) with the outputs
    saved in them (``saved_report`` of tests/conftest.py: ``--executed``, which nbval checks
    against a fresh run of each): this test checks what a browser makes of the pages. A live
    explorer's snapshot needs a run: ``explorer_report`` has one."""
    out, results, _ = saved_report
    assert all(r.ok for r in results), [r.error.describe() for r in results if not r.ok]
    return out


@pytest.fixture(scope="module")
def explorer_report(tmp_path_factory):
    """The report of ``tests/data/explorer_fixture.ipynb`` (an explorer of forcepos.widgets),
    executed through the report path: its page holds the explorer's static snapshot."""
    src = tmp_path_factory.mktemp("explorer-notebook")
    shutil.copy(EXPLORER_FIXTURE, src / "01_explorer_fixture.ipynb")
    out = tmp_path_factory.mktemp("explorer-report")
    _report_command("--no-api", "--notebooks", src, "--out", out)
    return out


#: Every URL but file:// ones: refused by the offline tab.
NOT_FILE = re.compile(r"^(?!file://)")


class OfflineTab:
    """One Chromium tab loading the report's pages in turn, with every request beyond file://
    refused. The pages have no scripts, so every request starts before ``load``."""

    def __init__(self, context):
        self.page = context.new_page()
        self.errors, self.refused, self.failed = [], [], []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda exc: self.errors.append(f"pageerror: {exc}"))
        self.page.on("requestfailed", lambda r: self.failed.append(f"{r.url[:120]}: {r.failure}"))
        self.page.route(NOT_FILE, self._refuse)

    def _refuse(self, route):
        self.refused.append(route.request.url[:200])
        route.abort()

    @contextlib.contextmanager
    def load(self, path: Path):
        """The tab with ``path`` loaded; on leaving, the page must have asked for nothing beyond
        file://, failed no request and logged no console error."""
        for seen in (self.errors, self.refused, self.failed):
            seen.clear()
        self.page.goto(path.as_uri(), wait_until="load")
        yield self.page
        assert not self.refused, f"{path.name} asked for non-file resources: {self.refused}"
        assert not self.failed, f"{path.name}: failed requests: {self.failed}"
        assert not self.errors, f"{path.name}: console errors: {self.errors}"


@pytest.fixture(scope="module")
def tab(context):
    tab = OfflineTab(context)
    yield tab
    tab.page.close()


def test_report_pages_load_offline(tab, report):
    pages = [
        report / "index.html",
        *sorted(p for p in report.glob("*.html") if p.name != "index.html"),
    ]
    assert len(pages) == 1 + len(REPORT_NOTEBOOKS)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    for path in pages:
        with tab.load(path) as page:
            images = _decoded_images(page)
            page.screenshot(path=str(ARTIFACTS / f"report-{path.stem}.png"), full_page=True)
            if path.name == "index.html":
                links = _links(page, "tr.fp-notebook a[href]")
                assert len(links) == len(REPORT_NOTEBOOKS)
                for link in links:
                    assert Path(link.removeprefix("file://")).is_file(), link
                # the API reference, linked above the table (test_report_api_pages_load_offline)
                assert _links(page, "a.fp-api") == [(report / "api" / "index.html").as_uri()]
            else:
                assert images, f"{path.name}: no images"
            # exported with the saved outputs (--executed), and saying so
            assert page.locator(".fp-saved").count() == 1, path.name
        bad = [i for i in images if not (i["complete"] and i["width"] > 0 and i["height"] > 0)]
        assert not bad, f"{path.name}: images that did not decode: {bad}"


def test_report_explorer_snapshot_loads_offline(tab, explorer_report):
    """A notebook executed through the report: its explorer is a static snapshot (the note,
    the figure drawn by the kernel at the end of the run) and loads offline like the others."""
    pages = [explorer_report / "index.html", explorer_report / "01_explorer_fixture.html"]
    for path in pages:
        with tab.load(path) as page:
            images = _decoded_images(page)
            assert page.locator(".fp-saved").count() == 0, path.name  # executed, not saved
            if path.name != "index.html":
                page.screenshot(path=str(ARTIFACTS / "report-explorer.png"), full_page=True)
                assert page.locator(".fp-widget-note").count() >= 1
                assert page.locator(".fp-widget-static img.fp-static-figure").count() >= 1
        bad = [i for i in images if not (i["complete"] and i["width"] > 0 and i["height"] > 0)]
        assert not bad, f"{path.name}: images that did not decode: {bad}"


def _decoded_images(page) -> list[dict]:
    """Each image of the page after decoding it: its src, whether complete, its size."""
    return page.evaluate(
        """async () => Promise.all(Array.from(document.images).map(async (img) => {
            try { await img.decode(); } catch (e) {}
            return {src: img.src.slice(0, 40), complete: img.complete,
                    width: img.naturalWidth, height: img.naturalHeight};
        }))"""
    )


def _links(page, selector: str) -> list[str]:
    return page.eval_on_selector_all(selector, "as => as.map(a => a.href)")


def test_report_api_pages_load_offline(tab, report):
    """Every page of the API reference (``out/api/``): no request beyond file://, no console
    error, every image decoded, and every link between the pages leads to a file."""
    api = report / "api"
    pages = [api / "index.html", *sorted(p for p in api.rglob("*.html") if p.name != "index.html")]
    modules = _links_of_index(tab, api / "index.html")
    assert len(modules) == len(pages) - 1 and any(
        m.endswith("/forcepos/loop.html") for m in modules
    )
    for path in pages:
        with tab.load(path) as page:
            images = _decoded_images(page)
            local = [u for u in _links(page, "a[href]") if u.startswith("file://")]
            if path.name != "index.html" or path.parent != api:
                assert (api / "index.html").as_uri() in local, f"{path}: no link to the API index"
            for link in local:
                assert Path(link.removeprefix("file://").split("#")[0]).is_file(), (path, link)
            if path.name == "loop.html":
                assert page.locator("#Loop\\.gain_bound").count() == 1
                page.screenshot(path=str(ARTIFACTS / "report-api-loop.png"))
        bad = [i for i in images if not (i["complete"] and i["width"] > 0 and i["height"] > 0)]
        assert not bad, f"{path}: images that did not decode: {bad}"


def _links_of_index(tab, index: Path) -> list[str]:
    with tab.load(index) as page:
        page.screenshot(path=str(ARTIFACTS / "report-api-index.png"), full_page=True)
        return _links(page, "a.fp-module")
