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

With ``--explorers [NN ...]`` (none given: 02 to 08) it drives every control of those
notebooks' explorers instead (each explorer built as its notebook builds it, alone in a
notebook): a slider by keyboard, a dropdown through its options, a checkbox ticked and
unticked, ``--presses`` moves each, and the controls a ticked box enables while it is ticked.
It prints per control the median, min and max keypress -> redraw beside its budget, 150 ms for
the pole, k_E and k_f sliders and 300 ms for the others (issue "the explorers as a user meets
them"), and OK or OVER. A move that starts a new map or batch of runs (07's map, 08's Monte
Carlo: the moves the explorer's ``long_updates`` counts) has its own line, the time to the
finished redraw, with no budget. 02-06's first choice of the analog integrator is a bound scan
of seconds under load: it shows in that dropdown's max.

Run: python benchmarks/bench_browser.py [--presses N] [--explorers [NN ...]]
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

#: The explorer of each notebook, as its notebook builds it: driven alone (a notebook of two
#: cells), without the notebook's other cells.
NOTEBOOK_EXPLORERS = {
    "02": "widgets.PositionDesignExplorer(pole_set=1)",
    "03": "widgets.ForceLoopExplorer(pole_set=1, k_E=1e5, k_f=0.02, T=paper.T)",
    "04": "widgets.SimulationExplorer(scenario=paper.FIG8)",
    "05": "widgets.SimulationExplorer(scenario=paper.FIG13)",
    "06": "widgets.BeyondExplorer()",
    "07": "widgets.DigitalExplorer()",
    "08": "widgets.RobustnessExplorer(pole_set=1, k_f=0.02, n=100)",
}

#: The notebooks whose explorers start long updates (a map, a batch of runs).
LONG_UPDATES = ("07", "08")

# In the kernel: each control's key, kind, label, state and (sliders) position in its range.
_CONTROLS_PY = r"""
def _fp_bench_controls():
    import json, math
    out = []
    for key, c in explorer.controls.items():
        kind = type(c).__name__
        row = dict(key=key, kind=kind, label=c.description, disabled=bool(c.disabled))
        if kind.endswith("Slider"):
            log = kind == "FloatLogSlider"
            pos = math.log10(c.value) if log else c.value
            row.update(left=(pos - c.min) / c.step, right=(c.max - pos) / c.step)
        if kind == "Dropdown":
            row["options"] = [o[0] if isinstance(o, tuple) else str(o) for o in c.options]
            row["value"] = c.label
        if kind == "Checkbox":
            row["value"] = bool(c.value)
        out.append(row)
    return json.dumps(out)
"""


def _explorer_notebook(directory: Path, number: str) -> Path:
    from browser import explorer_code_notebook

    return explorer_code_notebook(
        directory / f"bench_{number}_explorer.ipynb",
        f"explorer = {NOTEBOOK_EXPLORERS[number]}\nexplorer",
        imports="from forcepos import widgets\nfrom forcepos.study import paper",
    )


class _Driven:
    """One explorer open in JupyterLab: its controls found by their labels, each move timed
    from its key event to the canvas's new pixels."""

    def __init__(self, page, server, notebook, timeout_ms):
        from browser import Explorer

        self.nb = LabNotebook(page, server, notebook).open().run_all()
        self.explorer = Explorer(self.nb, ExplorerSpec(notebook))
        ex = self.explorer
        ex.readout.locator(".fp-verdict").wait_for(timeout=120_000)
        ex.canvas.wait_for(timeout=60_000)
        watch(ex.canvas, ex.readout)
        self.page, self.cell, self.timeout_ms = page, ex.cell, timeout_ms
        self.nb.kernel_eval("exec(" + repr(_CONTROLS_PY) + ")")

    def controls(self) -> dict:
        import ast
        import json

        text = self.nb.kernel_eval("_fp_bench_controls()")
        return {row["key"]: row for row in json.loads(ast.literal_eval(text))}

    def batches(self) -> int:
        return int(self.nb.kernel_eval("explorer.long_updates"))

    def _time(self, act, what) -> tuple:
        """``(ms or None, started a map or batch)`` of one move."""
        from browser import time_action

        before = self.batches()
        try:
            ms = time_action(
                self.page, act, self.explorer.canvas, what=what, timeout_ms=self.timeout_ms
            ).redraw_ms
        except AssertionError:  # the figure did not change (a value the figure does not show)
            ms = None
        quiesce(self.page, timeout_ms=300_000)
        return ms, self.batches() > before

    def _mark(self, key):
        self.page.evaluate(f"() => window.__fp.keys.push({{t: performance.now(), key: {key!r}}})")

    def press(self, row, key):
        handle = self.cell.locator(".widget-slider").filter(has=self._label(row)).first
        handle = handle.locator(".noUi-handle").first

        def act():
            handle.focus()
            handle.press(key)

        return self._time(act, f"{row['key']} {key}")

    def choose(self, row, option):
        select = self.cell.locator(".widget-dropdown").filter(has=self._label(row))
        select = select.locator("select").first

        def act():
            self._mark("choose")
            select.select_option(label=option)

        return self._time(act, f"{row['key']} -> {option}")

    def toggle(self, row):
        box = self.cell.locator(".widget-checkbox").filter(has_text=row["label"]).first

        def act():
            self._mark("toggle")
            box.locator("input").click()

        return self._time(act, f"{row['key']} toggled")

    def _label(self, row):
        import re

        return self.page.locator(
            ".widget-label", has_text=re.compile(rf"^\s*{re.escape(row['label'])}\s*$")
        )


def _slider_moves(driven, row, presses, out):
    # every press a new value: the way the slider has room for, or, on a short slider (07's
    # delay, 0-3 samples), to and fro
    if row["right"] >= presses + 1 or row["left"] >= presses + 1:
        keys = ["ArrowRight" if row["right"] >= presses + 1 else "ArrowLeft"] * presses
    else:
        first = "ArrowRight" if row["right"] >= 1 else "ArrowLeft"
        back = "ArrowLeft" if first == "ArrowRight" else "ArrowRight"
        keys = [first if k % 2 == 0 else back for k in range(presses)]
    for key in keys:
        out.append((row["key"], "slider", *driven.press(row, key)))


def drive_every_control(driven, presses) -> list:
    """Every enabled control moved ``presses`` times: a slider by keyboard, a dropdown through
    its options (not "custom": the preset the values match), a checkbox ticked and unticked;
    the controls a ticked box enables are moved while it is ticked. ``[(key, kind, ms, batch)]``."""
    out = []
    rows = driven.controls()
    for row in rows.values():
        if row["disabled"]:
            continue
        if row["kind"].endswith("Slider"):
            _slider_moves(driven, row, presses, out)
        elif row["kind"] == "Dropdown":
            options = [o for o in row["options"] if o != "custom"]
            i = options.index(row["value"]) if row["value"] in options else 0
            for k in range(presses):  # the next option each time, round the list
                option = options[(i + 1 + k) % len(options)]
                out.append((row["key"], "dropdown", *driven.choose(row, option)))
            if options[(i + presses) % len(options)] != row["value"] and row["value"] in options:
                driven.choose(row, row["value"])  # back to the start (untimed)
    for row in rows.values():
        if row["kind"] != "Checkbox" or row["disabled"]:
            continue
        for k in range(presses):
            out.append((row["key"], "checkbox", *driven.toggle(row)))
            if k == 0:  # the controls this box enables (p2 off with the pair, zeta on, ...)
                now = driven.controls()
                for key, other in now.items():
                    if rows[key]["disabled"] and not other["disabled"]:
                        if other["kind"].endswith("Slider"):
                            _slider_moves(driven, other, presses, out)
        if presses % 2:
            driven.toggle(row)  # back to the start (untimed)
    return out


def explorers(numbers, presses, timeout_ms=180_000) -> int:
    """Drive every control of the explorers of notebooks ``numbers`` (``"02"`` .. ``"08"``) and
    print, per control, the median, min and max keypress -> redraw over its moves beside its
    budget. A move that started a new map or batch of runs (07, 08) is printed on its own line,
    as the time to the finished redraw, with no budget."""
    numbers = numbers or sorted(NOTEBOOK_EXPLORERS)
    unknown = sorted(set(numbers) - set(NOTEBOOK_EXPLORERS))
    if unknown:
        print(f"no explorer in notebooks {', '.join(unknown)}")
        return 2
    header = (
        f"{'nb':3s} {'control':12s} {'kind':9s} {'median':>8s} {'min':>6s} {'max':>6s}  n  budget"
    )
    with tempfile.TemporaryDirectory() as tmp:
        notebooks = [_explorer_notebook(Path(tmp), n) for n in numbers]
        with chromium_context() as ctx, JupyterLabServer(notebooks) as server:
            for number, notebook in zip(numbers, notebooks):
                page = ctx.new_page()
                try:
                    # a move the figure does not show waits out the timeout: short where no
                    # move starts a map or a batch of runs
                    wait = timeout_ms if number in LONG_UPDATES else 20_000
                    driven = _Driven(page, server, notebook, wait)
                    moves = drive_every_control(driven, presses)
                finally:
                    page.close()
                print(header if number == numbers[0] else "", flush=True)
                _print_moves(number, moves)
    return 0


def _print_moves(number, moves):
    groups = {}
    for key, kind, ms, batch in moves:
        groups.setdefault((key, kind, batch), []).append(ms)
    for (key, kind, batch), values in groups.items():
        ms = [v for v in values if v is not None]
        missed = len(values) - len(ms)
        note = f"  ({missed} moves without new pixels)" if missed else ""
        if not ms:
            print(f"{number:3s} {key:12s} {kind:9s} {'-':>8s} {'':>6s} {'':>6s} {0:2d}{note}")
            continue
        line = (
            f"{number:3s} {key:12s} {kind:9s} {statistics.median(ms):5.0f} ms {min(ms):6.0f} "
            f"{max(ms):6.0f} {len(ms):2d}"
        )
        if batch:
            print(f"{line}  new map/batch: to the finished redraw, no budget{note}")
        else:
            budget = FAST_BUDGET_MS if key in FAST_CONTROLS else BUDGET_MS
            verdict = "OK" if statistics.median(ms) <= budget else "OVER"
            print(f"{line}  {budget:3.0f} ms {verdict}{note}", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--presses", type=int, default=10, help="key presses per slider kind")
    parser.add_argument(
        "--explorers",
        nargs="*",
        default=None,
        help="drive every control of these notebooks' explorers (02 .. 08; none given: all)",
    )
    args = parser.parse_args(argv)
    reason = chromium_missing()
    if reason:
        print(f"skipped: {reason}")
        return 0
    if args.explorers is not None:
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
