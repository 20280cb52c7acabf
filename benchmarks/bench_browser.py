"""Benchmark: keypress-to-redraw latency of a live explorer in JupyterLab (target <= 300 ms).

Drives the stand-in explorer (tests/data/explorer_fixture.ipynb: k_f and pole sliders, the
readout contract, an ipympl figure of the force-loop poles) in Debian's Chromium through
Playwright, exactly as tests/report/test_browser.py does, and prints from one run, each as the median
over the presses (time from the browser's keydown event to the canvas showing new pixels, both
on the page's performance.now() clock):

- the explorer: keydown -> new figure pixels, and keydown -> readout text changed;
- baseline "echo": a slider whose observer copies its value into an HTML widget (no figure, no
  computation): the bare browser -> kernel -> browser round trip of ipywidgets;
- baseline "draw": a slider whose observer moves one marker on an ipympl figure of the
  explorer's size and calls draw_idle: the round trip plus ipympl's draw protocol (draw request,
  Agg render, PNG transfer, decode, drawImage), without forcepos;
- for reference, the explorer's Python update (controller design, poles, both bounds, verdict)
  timed in this process.

With ``--explorers 02 06 ...`` it drives those notebooks' explorers instead, as
tests/test_browser.py does (every move checked against forcepos), and prints each control's
keypress -> redraw median beside its budget: 150 ms for the pole, k_E and k_f sliders, 300 ms
for the others (issue "the explorers as a user meets them").

Run: python benchmarks/bench_browser.py [--presses N] [--explorers NN ...]
(needs /usr/bin/chromium)
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_notebook

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from browser import (  # noqa: E402
    FIXTURE,
    ExplorerSpec,
    JupyterLabServer,
    LabNotebook,
    chromium_context,
    chromium_missing,
    drive_explorer,
    press_and_time,
    quiesce,
    slider_handle,
    watch,
)

import forcepos  # noqa: E402
from forcepos.study import paper  # noqa: E402

BASELINES = [
    new_code_cell(
        "%matplotlib widget\n"
        "import ipywidgets as widgets\n"
        "import matplotlib.pyplot as plt\n"
        "from IPython.display import display\n"
        "\n"
        "echo = widgets.FloatSlider(value=0, min=0, max=1000, step=1, description='echo')\n"
        "echo_out = widgets.HTML('0.0')\n"
        "echo_out.add_class('fp-echo')\n"
        "echo.observe(lambda change: setattr(echo_out, 'value', repr(change['new'])), 'value')\n"
        "display(widgets.VBox([echo, echo_out]))"
    ),
    new_code_cell(
        "draw = widgets.FloatSlider(value=0, min=0, max=100, step=1, description='draw')\n"
        "with plt.ioff():\n"
        "    fig, ax = plt.subplots(figsize=(8, 3.5), layout='constrained')\n"
        "ax.set(xlim=(-5, 105), ylim=(-1, 1))\n"
        "(dot,) = ax.plot([0], [0], 'o')\n"
        "\n"
        "\n"
        "def move(change):\n"
        "    dot.set_data([change['new']], [0])\n"
        "    fig.canvas.draw_idle()\n"
        "\n"
        "\n"
        "draw.observe(move, 'value')\n"
        "fig.canvas.header_visible = False\n"
        "fig.canvas.toolbar_visible = False\n"
        "display(widgets.VBox([draw, fig.canvas]))"
    ),
]


def baselines(page, server, notebook, presses):
    nb = LabNotebook(page, server, notebook).open().run_all()
    cells = nb.panel.locator(".jp-Notebook .jp-Cell")
    echo_cell = cells.filter(has=page.locator(".fp-echo")).first
    draw_cell = cells.filter(has=page.locator(".jupyter-matplotlib-canvas-div")).first
    canvas = draw_cell.locator(".jupyter-matplotlib-canvas-div > canvas").first
    canvas.wait_for()
    watch(canvas, readout=echo_cell.locator(".fp-echo"))
    quiesce(page)
    echo, draw = [], []
    for _ in range(presses):
        # the echo: keydown -> the HTML widget's text; the draw: keydown -> new canvas pixels
        echo.append(press_and_time(page, slider_handle(echo_cell, "echo"), "ArrowRight").readout_ms)
        draw.append(
            press_and_time(page, slider_handle(draw_cell, "draw"), "ArrowRight", canvas).redraw_ms
        )
    if nb.console_errors:
        print(f"console errors in the baseline notebook: {nb.console_errors}")
    return echo, draw


def explorer(page, server, presses):
    """As the browser test drives it (each press checked against forcepos), without the drag:
    ``presses // 2`` ArrowRight presses on the k_f slider, as many on the pole slider."""
    spec = ExplorerSpec(FIXTURE, presses=("ArrowRight",) * max(1, presses // 2))
    runs = drive_explorer(page, server, spec, drag=False).presses
    return [p.redraw_ms for p in runs], [p.readout_ms for p in runs if p.readout_ms is not None]


def python_update_ms(repeat=50):
    k_E, T = 1e5, paper.T
    times = []
    for i in range(repeat):
        k_f = 0.002 * 10 ** (0.05 * (i % 10))
        t0 = time.perf_counter()
        ctl = forcepos.design_position_controller(paper.PLANT, paper.POLE_SETS[1])
        forcepos.open_loop_poles(ctl, k_E)
        forcepos.force_loop_poles(ctl, k_E, k_f)
        forcepos.max_force_gain(ctl, k_E)
        forcepos.max_force_gain(ctl, k_E, T=T)
        forcepos.stability(ctl, k_E, k_f, T=T)
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


#: Keypress -> redraw budgets (ms): the sliders a user moves most, and every other control.
FAST_CONTROLS = ("p1", "p2", "p3", "p4", "p5", "k_E", "k_f")
FAST_BUDGET_MS, BUDGET_MS = 150.0, 300.0


def control_medians(runs) -> list:
    """``(control, median ms, moves, budget ms)`` per control over the moves of ``runs``."""
    moves = {}
    for move in runs:
        if move.redraw_ms is not None:
            moves.setdefault(move.slider, []).append(move.redraw_ms)
    return [
        (
            name,
            statistics.median(ms),
            len(ms),
            FAST_BUDGET_MS if name in FAST_CONTROLS else BUDGET_MS,
        )
        for name, ms in moves.items()
    ]


def explorers(numbers, presses) -> int:
    """Drive the notebooks ``numbers`` (e.g. ``["02", "06"]``) and print each control's median."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    import test_browser  # the specs the browser test drives

    specs = [s for s in test_browser.EXPLORERS if s.notebook.stem[:2] in numbers]
    missing = sorted(set(numbers) - {s.notebook.stem[:2] for s in specs})
    if missing:
        print(f"not driven (no browser spec): {', '.join(missing)}")
    specs = [
        ExplorerSpec.of(s.notebook, **{**test_browser.SPECS.get(s.notebook.stem, {}),
                                       "presses": ("ArrowRight",) * max(1, presses)})
        for s in specs
    ]  # fmt: skip
    print(f"{'explorer':24s} {'control':12s} {'median':>9s} {'budget':>8s}  moves")
    with chromium_context() as ctx, JupyterLabServer([s.notebook for s in specs]) as server:
        for spec in specs:
            page = ctx.new_page()
            try:
                run = drive_explorer(page, server, spec)
            finally:
                page.close()
            for name, median, n, budget in control_medians(run.checked):
                verdict = "met" if median <= budget else "NOT met"
                print(f"{spec.id:24s} {name:12s} {median:6.0f} ms {budget:5.0f} ms  {n}  {verdict}")
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--presses", type=int, default=10, help="key presses per slider kind")
    parser.add_argument(
        "--explorers", nargs="*", default=None, help="notebook numbers whose explorers to drive"
    )
    args = parser.parse_args(argv)
    reason = chromium_missing()
    if reason:
        print(f"skipped: {reason}")
        return 0
    if args.explorers:
        return explorers(args.explorers, args.presses)
    with tempfile.TemporaryDirectory() as tmp:
        base_nb = Path(tmp) / "bench_baselines.ipynb"
        nb = new_notebook(cells=BASELINES)
        nb.metadata["kernelspec"] = {
            "name": "python3",
            "display_name": "Python 3",
            "language": "python",
        }
        nbformat.write(nb, base_nb)
        with chromium_context() as ctx, JupyterLabServer([FIXTURE, base_nb]) as server:
            page = ctx.new_page()
            redraw, readout = explorer(page, server, args.presses)
            page.close()
            page = ctx.new_page()
            echo, draw = baselines(page, server, base_nb, args.presses)
            page.close()
    py = python_update_ms()
    rows = [
        ("explorer: keydown -> new figure pixels", redraw),
        ("explorer: keydown -> readout text", readout),
        ("baseline echo: keydown -> HTML widget text", echo),
        ("baseline draw: keydown -> new pixels, 1 marker", draw),
    ]
    print(f"{'latency (median over presses)':48s} {'median':>9s} {'min':>7s} {'max':>7s}  n")
    for name, ms in rows:
        print(
            f"{name:48s} {statistics.median(ms):6.0f} ms {min(ms):4.0f} ms {max(ms):4.0f} ms  {len(ms)}"
        )
    print(f"{'explorer update in Python (this process)':48s} {py:6.1f} ms")
    m = statistics.median(redraw)
    print(
        f"\nkeypress -> redraw: {m:.0f} ms median (target <= 300 ms): "
        f"{'met' if m <= 300 else 'NOT met'}; the bare round trip is "
        f"{statistics.median(echo):.0f} ms, a trivial ipympl redraw {statistics.median(draw):.0f} ms"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
