"""The study in a real browser: Debian's Chromium, driven by Playwright.

(a) JupyterLab: open each explorer of ``EXPLORERS`` (the notebook's explorer cell on its own:
    nbval runs the notebooks' other cells), run its cells, move the k_f slider
    and a pole slider with the keyboard; after every press the ipympl figure must redraw with
    new pixels and the readout must equal what forcepos computes for the kernel's new values.
    Prints the median keypress-to-redraw latency (target <= 300 ms; a warning above it).
The offline report's pages are checked in ``test_offline_pages.py``, 07's and 08's explorers
(their long updates) in ``test_long_updates.py``.

Screenshots and the latency numbers go to ``artifacts/browser/`` (ignored by git). Skipped only
when Chromium is missing (``/usr/bin/chromium``, or ``FORCEPOS_CHROMIUM``).
"""

import dataclasses
import json
import warnings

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
#: does not fit, with the reason; tests/report/test_long_updates.py drives them on their own.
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
#: Each slider pressed twice: one step (ArrowRight) and one page (PageUp), the two kinds of
#: keyboard move (the benchmark presses more, for its medians).
PRESSES = ("ArrowRight", "PageUp")

EXPLORERS = [
    ExplorerSpec.of(nb, presses=PRESSES, **SPECS.get(nb.stem, {}))
    for nb in NOTEBOOKS
    if "Explorer(" in nb.read_text() and nb.stem not in NOT_DRIVEN
]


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
