"""The study in a real browser: Debian's Chromium, driven by Playwright.

(a) JupyterLab: open each explorer of ``EXPLORERS`` (the notebook's explorer cell on its own:
    nbval runs the notebooks' other cells), run its cells, move the k_f slider
    and a pole slider with the keyboard; after every press the ipympl figure must redraw with
    new pixels and the readout must equal what forcepos computes for the kernel's new values.
    Prints the median keypress-to-redraw latency (target <= 300 ms; a warning above it).
(b) The offline HTML report: every page loads with no console error and no request beyond
    file:// (any other is refused and fails the test), and every image decodes. The study's
    pages are exported with the saved outputs (``--executed``: nbval has run the notebooks);
    a fixture notebook with an explorer is executed for its static snapshot.

Screenshots and the latency numbers go to ``artifacts/browser/`` (ignored by git). Skipped only
when Chromium is missing (``/usr/bin/chromium``, or ``FORCEPOS_CHROMIUM``).
"""

import ast
import contextlib
import dataclasses
import json
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from browser import (
    ARTIFACTS,
    REPO,
    ExplorerSpec,
    JupyterLabServer,
    chromium_context,
    chromium_missing,
    drive_explorer,
    explorer_notebook,
)

pytestmark = pytest.mark.skipif(chromium_missing() is not None, reason=str(chromium_missing()))

NOTEBOOKS = sorted((REPO / "notebooks").glob("[0-9]*.ipynb"))


def _beyond_options(values):
    from forcepos.widgets import beyond_options

    return beyond_options(values)


#: Explorers with controls of their own: which sliders to press besides k_f and p1, and what
#: their widget values mean for the readout (notebook 06: section IV's options).
SPECS = {
    "06_beyond_the_report": {
        "extra": ("k_i", "f_res", "obs_a", "tau"),
        "options": _beyond_options,
    },
}

#: Explorers the browser contract (pole sliders p1..p5 and k_f against the readout's bounds)
#: does not fit, with the reason; test_07_and_08_in_the_browser drives them on their own.
NOT_DRIVEN = {
    # no pole sliders: it chooses its design from the trade-off map; the readout, map, step and
    # run panels are recomputed from the core in tests/widgets/test_digital_widgets.py
    "07_digital_controller",
    # sliders that act on release, no pole sliders, a readout bound taken at the stiffest
    # barrier; its histograms and readout are recomputed from the core in
    # tests/widgets/test_robustness_widgets.py
    "08_robustness",
}

#: The live explorers to drive: every notebook that has one (02 position design, 03 force loop,
#: 04 and 05 simulation, 06 beyond the report); all but 06 start from pole set #1,
#: k_E = 1e5 N/m, T = 10 ms (06 from Fig. 14, its pole values read from its sliders), with the
#: run-length and delta sliders and the integrator choice where the explorer has them.
#: Notebook 08's RobustnessExplorer is not driven: its sliders update on release (each move is a
#: Monte Carlo of seconds), it has no pole sliders, and its readout's bound is at the stiffest
#: barrier of its k_E range (tests/widgets/test_robustness_widgets.py checks it against the core).
EXPLORERS = [
    ExplorerSpec.of(nb, **SPECS.get(nb.stem, {}))
    for nb in NOTEBOOKS
    if "Explorer(" in nb.read_text() and nb.stem not in NOT_DRIVEN
]

#: Notebooks exported to HTML and loaded offline: the study's own.
REPORT_NOTEBOOKS = NOTEBOOKS
#: A notebook with a live explorer, executed for its report page (the snapshot).
EXPLORER_FIXTURE = REPO / "tests" / "data" / "explorer_fixture.ipynb"

LATENCY_TARGET_MS = 300.0


@pytest.fixture(scope="module")
def context():
    with chromium_context() as ctx:
        yield ctx


@pytest.fixture(scope="module")
def explorer_notebooks(tmp_path_factory):
    """Each explorer notebook's explorer on its own (:func:`browser.explorer_notebook`): the
    study's notebooks run once per test run, under nbval."""
    directory = tmp_path_factory.mktemp("explorers")
    return {spec.notebook: explorer_notebook(spec.notebook, directory) for spec in EXPLORERS}


@pytest.fixture(scope="module")
def lab_server(explorer_notebooks):
    server = JupyterLabServer(sorted(explorer_notebooks.values())).start()
    yield server
    if not server.stop():
        pytest.fail(f"JupyterLab did not shut down cleanly; log:\n{server.log()[-3000:]}")


@pytest.mark.parametrize("spec", EXPLORERS, ids=lambda s: s.id)
def test_explorer_redraws_and_readout_matches_core(
    context, lab_server, explorer_notebooks, spec, capsys
):
    spec = dataclasses.replace(spec, notebook=explorer_notebooks[spec.notebook])
    page = context.new_page()
    try:
        run = drive_explorer(
            page, lab_server, spec, screenshot=ARTIFACTS / f"lab-{spec.notebook.stem}.png"
        )
    finally:
        page.close()
    median = run.median_redraw_ms()
    readout = run.median_readout_ms()
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    (ARTIFACTS / f"latency-{spec.notebook.stem}.json").write_text(
        json.dumps(
            {
                "median_keypress_to_redraw_ms": median,
                "median_keypress_to_readout_ms": readout,
                "presses": [p.__dict__ for p in run.presses],
            },
            indent=2,
        )
    )
    with capsys.disabled():
        print(
            f"\n{spec.id}: keypress -> redraw median {median:.0f} ms over {len(run.presses)} presses "
            f"(min {min(p.redraw_ms for p in run.presses):.0f}, "
            f"max {max(p.redraw_ms for p in run.presses):.0f}); "
            f"keypress -> readout median {readout:.0f} ms; target <= {LATENCY_TARGET_MS:g} ms"
        )
    if median > LATENCY_TARGET_MS:
        warnings.warn(
            f"{spec.id}: median keypress-to-redraw {median:.0f} ms > {LATENCY_TARGET_MS:g} ms",
            stacklevel=1,
        )
    assert len(run.presses) == 2 * len(spec.presses)
    assert len(run.extras) == len(spec.extra) and len(run.choices) == len(spec.choices)
    assert len(run.drags) == 1  # the k_f slider dragged with the mouse, checked like the presses
    for move in run.checked:  # every move redrew the figure
        assert move.redraw_ms is not None, f"{spec.id}: {move.key} on {move.slider}: no redraw"
    assert not run.console_errors, f"console errors in JupyterLab: {run.console_errors}"
    assert not run.failed_requests, f"failed requests in JupyterLab: {run.failed_requests}"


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


# ----------------------------------------------------------------------------- 07 and 08
#: Notebooks 07's and 08's explorers on their own (a small Monte Carlo for 08): what a user of
#: those notebooks meets, without the notebooks' minutes of other cells.
SMALL_EXPLORERS = {
    "07_explorer": "explorer = widgets.DigitalExplorer()\nexplorer",
    "08_explorer": (
        "explorer = widgets.RobustnessExplorer(pole_set=1, k_f=0.002, n=20, t_end=3.0)\nexplorer"
    ),
}


def _small_notebook(directory: Path, name: str) -> Path:
    from browser import explorer_code_notebook

    return explorer_code_notebook(directory / f"{name}.ipynb", SMALL_EXPLORERS[name])


def _expected_07(values: dict) -> dict:
    """07's readout for the kernel's values: the chosen design (the map's best for the spec,
    rebuilt here) and forcepos's verdict and bounds of it."""
    import forcepos
    from forcepos.widgets import DigitalExplorer

    # 07's checkbox and damping slider show the pole sliders' labels: their keys are those
    pair, zeta = values["pair"], float(values["zeta"])
    T = None if values["continuous"] else float(values["T"])
    ex = DigitalExplorer(
        k_E=float(values["k_E"]),
        k_f=float(values["k_f"]),
        T=T,
        delay=int(values["delay"]),
        settling_time=float(values["settling"]),
        domain=values["domain"],
        damping=zeta if pair else None,
    )
    st = ex.state
    ex.close()
    k_E, k_f = float(values["k_E"]), float(values["k_f"])
    extra = {} if T is None else {"delay": int(values["delay"])}
    want = {
        "fp-g": f"{k_f * k_E:.6g}",
        "fp-verdict": forcepos.stability(st.ctl, k_E, k_f, T=T, **extra).message,
    }
    if T is not None:
        want["fp-g-max-sampled"] = (
            f"{forcepos.force_gain_bound(st.ctl, k_E, T=T, **extra).g_max:.6g}"
        )
    return want


def _expected_08(values: dict) -> dict:
    """08's readout: forcepos's verdict of the loop at the range's stiffest barrier."""
    import forcepos
    from forcepos.study import paper

    hi = max(float(values["k_E_low"]), float(values["k_E_high"]))
    k_f = float(values["k_f"])
    ctl = paper.controller(int(values["pole_set"]))
    return {
        "fp-g": f"{k_f * hi:.6g}",
        "fp-verdict": forcepos.stability(ctl, hi, k_f, T=paper.T).message,
        "fp-g-max-sampled": f"{forcepos.max_force_gain(ctl, hi, T=paper.T):.6g}",
    }


def _open_explorer(page, server, notebook):
    """Open ``notebook``, run it, watch its explorer: ``(nb, cell, readout, canvas, index)``."""
    from browser import LabNotebook, watch

    nb = LabNotebook(page, server, notebook).open().run_all()
    cell = nb.panel.locator(".jp-Notebook .jp-Cell").filter(has=page.locator(".fp-readout")).first
    readout = cell.locator(".fp-readout").first
    readout.locator(".fp-verdict").wait_for(timeout=120_000)
    canvas = cell.locator(".jupyter-matplotlib-canvas-div > canvas").first
    canvas.wait_for(timeout=60_000)
    watch(canvas, readout)
    index = cell.evaluate("(el) => window.__fp.panel.content.widgets.findIndex(w => w.node === el)")
    return nb, cell, readout, canvas, index


@pytest.mark.parametrize("name", sorted(SMALL_EXPLORERS))
def test_07_and_08_in_the_browser(context, tmp_path, name, capsys):
    """Each control kind moved as a user would (a slider by keyboard, a dropdown, a checkbox
    for 07), the figure redrawn after each, the readout equal to forcepos's numbers for the
    kernel's values, no "cannot compute", no console error."""
    import time

    from browser import dropdown, quiesce, slider_handle, time_action

    notebook = _small_notebook(tmp_path, name)
    expected = _expected_07 if name.startswith("07") else _expected_08
    moves = [
        ("k_f", "ArrowRight", lambda cell: slider_handle(cell, "k_f").press("ArrowRight")),
    ]
    if name.startswith("07"):
        moves += [
            ("domain", "discrete", lambda cell: dropdown(cell, "domain").select_option(
                label="discrete design")),
            ("pair", "tick", lambda cell: cell.locator(".widget-checkbox").filter(
                has_text="complex pair").locator("input").click()),
        ]  # fmt: skip
    else:
        moves += [
            ("pole_set", "set #2", lambda cell: dropdown(cell, "pole_set").select_option(
                label="set #2")),
        ]  # fmt: skip
    with JupyterLabServer([notebook]) as server:
        page = context.new_page()
        try:
            nb, cell, readout, canvas, index = _open_explorer(page, server, notebook)
            quiesce(page)
            for control, what, act in moves:
                before = nb.kernel_values(index)

                def push_and_act(act=act):
                    page.evaluate("() => window.__fp.keys.push({t: performance.now(), key: 'act'})")
                    act(cell)

                timing = time_action(
                    page, push_and_act, canvas, what=f"{name}: {control}", timeout_ms=120_000
                )
                after = nb.kernel_values(index)
                assert after[control] != before[control], (control, after[control])
                want = expected(after)
                deadline = time.monotonic() + 30
                while True:
                    got = {k: readout.locator(f".{k}").first.inner_text() for k in want}
                    if got == want or time.monotonic() > deadline:
                        break
                    time.sleep(0.2)
                assert got == want, (control, after)
                text = readout.inner_text()
                assert "cannot compute" not in text and "internal error" not in text
                with capsys.disabled():
                    print(f"\n{name}: {control} -> {what}: redraw {timing.redraw_ms:.0f} ms")
            # the new map or batch of runs ran in a worker thread (the kernel kept reading the
            # browser's moves meanwhile, so a next move could supersede it)
            assert int(nb.kernel_eval("explorer.background_updates")) >= 1
            assert nb.kernel_eval("explorer.last_error") == "None"
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            cell.scroll_into_view_if_needed()
            page.screenshot(path=str(ARTIFACTS / f"lab-{name}.png"))
            assert not nb.console_errors, nb.console_errors
            assert not nb.failed_requests, nb.failed_requests
        finally:
            page.close()


def test_08_a_second_move_supersedes_the_running_batch(context, tmp_path):
    """Two quick presses on 08's k_f slider while a batch of 400 runs (four chunks) runs: the
    kernel reads the second while the first computes, the first stops at a chunk (the
    explorer's ``superseded`` says after how many runs), and the readout is the second
    setting's, as forcepos computes it."""
    import time

    from browser import explorer_code_notebook, quiesce, slider_handle

    notebook = explorer_code_notebook(
        tmp_path / "08_supersede.ipynb",
        "explorer = widgets.RobustnessExplorer(pole_set=1, k_f=0.002, n=400, t_end=10.0)\nexplorer",
    )
    with JupyterLabServer([notebook]) as server:
        page = context.new_page()
        try:
            nb, cell, readout, _, index = _open_explorer(page, server, notebook)
            quiesce(page)
            before = nb.kernel_values(index)["k_f"]
            handle = slider_handle(cell, "k_f")
            handle.focus()
            handle.press("ArrowRight")
            page.wait_for_timeout(50)  # the first batch under way
            handle.press("ArrowRight")
            quiesce(page, timeout_ms=300_000)
            deadline = time.monotonic() + 120
            while nb.kernel_eval("explorer.busy") == "True" and time.monotonic() < deadline:
                time.sleep(0.2)
            quiesce(page, timeout_ms=60_000)
            values = nb.kernel_values(index)
            assert values["k_f"] > before
            stopped = ast.literal_eval(nb.kernel_eval("explorer.superseded"))
            assert len(stopped) == 1, stopped
            key, done, total = stopped[0]
            assert key == "k_f" and done < total, stopped  # stopped before its last chunk
            assert nb.kernel_eval("explorer.state.k_f") == repr(values["k_f"])
            want = _expected_08(values)
            got = {k: readout.locator(f".{k}").first.inner_text() for k in want}
            assert got == want
            assert not nb.console_errors, nb.console_errors
        finally:
            page.close()
