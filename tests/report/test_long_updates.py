"""Notebooks 07's and 08's explorers in JupyterLab (Debian's Chromium, through Playwright):
their long updates (07's map, 08's batch of runs) in a worker thread, superseded by a next move.

Each control kind is moved as a user would; the readout must equal what forcepos computes for
the kernel's values. Screenshots go to ``artifacts/browser/`` (ignored by git). Skipped only when
Chromium is missing (``/usr/bin/chromium``, or ``FORCEPOS_CHROMIUM``).
"""

import ast
from pathlib import Path

import pytest
from browser import ARTIFACTS, JupyterLabServer, chromium_context, chromium_missing

pytestmark = pytest.mark.skipif(chromium_missing() is not None, reason=str(chromium_missing()))


@pytest.fixture(scope="module")
def context():
    with chromium_context() as ctx:
        yield ctx


@pytest.fixture(scope="module")
def notebooks(tmp_path_factory):
    """The small notebooks of this module: 07's and 08's explorers, and 08's with a batch of 400
    runs for the supersede test, ``{name: path}``."""
    directory = tmp_path_factory.mktemp("long-updates")
    return {name: _small_notebook(directory, name) for name in (*SMALL_EXPLORERS, SUPERSEDE)}


@pytest.fixture(scope="module")
def server(notebooks):
    """One JupyterLab server for the module's notebooks (each test opens its own kernel)."""
    with JupyterLabServer(sorted(notebooks.values())) as server:
        yield server


#: Notebooks 07's and 08's explorers on their own (a small Monte Carlo for 08): what a user of
#: those notebooks meets, without the notebooks' minutes of other cells.
SMALL_EXPLORERS = {
    "07_explorer": "explorer = widgets.DigitalExplorer()\nexplorer",
    "08_explorer": (
        "explorer = widgets.RobustnessExplorer(pole_set=1, k_f=0.002, n=20, t_end=3.0)\nexplorer"
    ),
}


#: 08's explorer with a batch of 400 runs (four chunks): the second of two quick moves stops it.
SUPERSEDE = "08_supersede"
CODE = {
    **SMALL_EXPLORERS,
    SUPERSEDE: (
        "explorer = widgets.RobustnessExplorer(pole_set=1, k_f=0.002, n=400, t_end=10.0)\nexplorer"
    ),
}


def _small_notebook(directory: Path, name: str) -> Path:
    from browser import explorer_code_notebook

    return explorer_code_notebook(directory / f"{name}.ipynb", CODE[name])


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
def test_07_and_08_in_the_browser(context, server, notebooks, name, capsys):
    """Each control kind moved as a user would (a slider by keyboard, a dropdown, a checkbox
    for 07), the figure redrawn after each, the readout equal to forcepos's numbers for the
    kernel's values, no "cannot compute", no console error."""
    import time

    from browser import dropdown, quiesce, slider_handle, time_action

    notebook = notebooks[name]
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


def test_08_a_second_move_supersedes_the_running_batch(context, server, notebooks):
    """Two quick presses on 08's k_f slider while a batch of 400 runs (four chunks) runs: the
    kernel reads the second while the first computes, the first stops at a chunk (the
    explorer's ``superseded`` says after how many runs), and the readout is the second
    setting's, as forcepos computes it."""
    import time

    from browser import quiesce, slider_handle

    notebook = notebooks[SUPERSEDE]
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
