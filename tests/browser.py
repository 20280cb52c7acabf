"""Helpers for the browser tests: Debian's Chromium through Playwright, a throw-away JupyterLab
server, and a driver for the study's live explorers in it.

Used by ``tests/report/test_browser.py``, ``test_long_updates.py``, ``test_offline_pages.py``
and ``benchmarks/bench_browser.py``. Nothing here downloads a
browser: Playwright drives the system's ``/usr/bin/chromium`` (``FORCEPOS_CHROMIUM`` overrides).

The explorers follow the readout contract of ``forcepos.widgets``: an ``ipywidgets.HTML`` with
CSS class ``fp-readout`` holding ``<span class="fp-g">`` (k_f k_E), ``fp-g-max`` (continuous
bound), ``fp-g-max-sampled`` (bound at ``T``) and ``fp-verdict``
(``forcepos.stability(...).message``); sliders are found by their ``description`` (the key, or
the label with its unit that ``forcepos.widgets.controls.control_label`` gives it, e.g.
``"k_f (m/N)"`` for ``k_f``), and the kernel's values are read back by key; the figure is an
ipympl canvas.
"""

from __future__ import annotations

import ast
import contextlib
import json
import math
import os
import re
import secrets
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FIXTURE = REPO / "tests" / "data" / "explorer_fixture.ipynb"
ARTIFACTS = REPO / "artifacts" / "browser"

CHROMIUM = Path(os.environ.get("FORCEPOS_CHROMIUM", "/usr/bin/chromium"))
#: Flags for Chromium on this machine's closed network: without the background-networking ones
#: Chromium's own connections (updates, sync, field trials) are refused, many at a time.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

#: Settings of the test server only (written to a temporary ``overrides.json``).
#: ``windowingMode: "none"``: JupyterLab >= 4.2 otherwise leaves off-screen cells out of the DOM
#: or unpainted ("defer", "full", 4.6's default "contentVisibility"), so outputs far down a
#: notebook would never appear. The others keep JupyterLab from asking the network for news and
#: beyond.
LAB_OVERRIDES = {
    "@jupyterlab/notebook-extension:tracker": {"windowingMode": "none"},
    "@jupyterlab/apputils-extension:notification": {
        "fetchNews": "false",
        "checkForUpdates": False,
    },
    "@jupyterlab/extensionmanager-extension:plugin": {"enabled": False},
}


def chromium_missing() -> str | None:
    """Why the browser tests cannot run here, or ``None``."""
    if not CHROMIUM.exists():
        return (
            f"{CHROMIUM} is missing: install Debian's Chromium (apt-get install -y chromium) "
            "or set FORCEPOS_CHROMIUM; no browser is ever downloaded"
        )
    return None


@contextlib.contextmanager
def chromium_context(**context_options) -> Iterator:
    """A Playwright browser context in Debian's Chromium with a fresh ``--user-data-dir``."""
    from playwright.sync_api import sync_playwright

    options = {"viewport": {"width": 1400, "height": 1000}, **context_options}
    with tempfile.TemporaryDirectory(prefix="fp-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile,
            executable_path=str(CHROMIUM),
            headless=True,
            args=CHROMIUM_FLAGS,
            **options,
        )
        try:
            yield context
        finally:
            context.close()


# ----------------------------------------------------------------------------- JupyterLab
def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class JupyterLabServer:
    """``jupyter lab`` on 127.0.0.1, a free port and a random token, over a temporary copy of
    the directories holding ``notebooks``; its settings, runtime and config directories are
    temporary too, so neither the user's settings nor the repository are touched.

    Use as a context manager; :meth:`stop` shuts it down through ``/api/shutdown`` (kernels
    included), then terminates it if it has not exited.
    """

    def __init__(self, notebooks, *, startup_timeout: float = 90.0):
        self.notebooks = [Path(p).resolve() for p in notebooks]
        self.startup_timeout = startup_timeout
        self.token = secrets.token_hex(16)
        self.port: int | None = None
        self.proc: subprocess.Popen | None = None
        self._tmp = tempfile.TemporaryDirectory(prefix="fp-lab-")
        self.tmp = Path(self._tmp.name)
        self.root = self.tmp / "root"
        self.paths: dict[Path, str] = {}  # notebook -> path in the server
        self.log_path = self.tmp / "server.log"

    # -- set-up
    def _copy_notebooks(self):
        self.root.mkdir()
        dirs: dict[Path, str] = {}
        for nb in self.notebooks:
            if not nb.is_file():
                raise FileNotFoundError(nb)
            if nb.parent not in dirs:
                name = nb.parent.name or "notebooks"
                while name in dirs.values():
                    name += "_"
                shutil.copytree(
                    nb.parent,
                    self.root / name,
                    ignore=shutil.ignore_patterns(".ipynb_checkpoints", "__pycache__"),
                )
                dirs[nb.parent] = name
            self.paths[nb] = f"{dirs[nb.parent]}/{nb.name}"

    def _write_settings(self) -> dict[str, str]:
        dirs = {k: self.tmp / k for k in ("app-settings", "user-settings", "workspaces")}
        dirs |= {k: self.tmp / k for k in ("config", "data", "runtime", "ipython")}
        for d in dirs.values():
            d.mkdir()
        (dirs["app-settings"] / "overrides.json").write_text(json.dumps(LAB_OVERRIDES, indent=2))
        return {k: str(v) for k, v in dirs.items()}

    def start(self) -> JupyterLabServer:
        self._copy_notebooks()
        dirs = self._write_settings()
        env = dict(os.environ)
        env.update(
            JUPYTER_CONFIG_DIR=dirs["config"],
            JUPYTER_DATA_DIR=dirs["data"],
            JUPYTER_RUNTIME_DIR=dirs["runtime"],
            IPYTHONDIR=dirs["ipython"],
            JUPYTER_PREFER_ENV_PATH="1",
            PYDEVD_DISABLE_FILE_VALIDATION="1",
        )
        for _attempt in range(3):
            self.port = _free_port()
            cmd = [
                sys.executable,
                "-m",
                "jupyterlab",
                "--no-browser",
                "--ServerApp.ip=127.0.0.1",
                f"--ServerApp.port={self.port}",
                "--ServerApp.port_retries=0",
                f"--IdentityProvider.token={self.token}",
                f"--ServerApp.root_dir={self.root}",
                "--ServerApp.allow_root=True",
                f"--LabApp.app_settings_dir={dirs['app-settings']}",
                f"--LabApp.user_settings_dir={dirs['user-settings']}",
                f"--LabApp.workspaces_dir={dirs['workspaces']}",
                "--LabApp.extension_manager=readonly",
                # window.jupyterapp: run cells, read the kernel's widget values
                "--LabApp.expose_app_in_browser=True",
            ]
            log = open(self.log_path, "ab")  # noqa: SIM115 - closed in stop()
            self._log = log
            self.proc = subprocess.Popen(
                cmd,
                cwd=self.root,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
            if self._wait_ready():
                return self
            self._kill()
            if "address already in use" not in self.log().lower():
                break
        raise RuntimeError(f"JupyterLab did not start; its log:\n{self.log()[-4000:]}")

    def _wait_ready(self) -> bool:
        deadline = time.monotonic() + self.startup_timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                return False
            try:
                with self._request("/api/status", timeout=2) as r:
                    if r.status == 200:
                        return True
            except (urllib.error.URLError, OSError):
                pass
            time.sleep(0.2)
        return False

    # -- use
    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def url(self, notebook: Path | str) -> str:
        """The JupyterLab URL that opens ``notebook`` (one of those given), token included."""
        path = self.paths[Path(notebook).resolve()]
        return f"{self.base_url}/lab/tree/{path}?token={self.token}"

    def _request(self, path: str, method: str = "GET", timeout: float = 10):
        req = urllib.request.Request(
            self.base_url + path,
            method=method,
            headers={"Authorization": f"token {self.token}"},
            data=b"" if method == "POST" else None,
        )
        return urllib.request.urlopen(req, timeout=timeout)

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    # -- tear-down
    def _kill(self):
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)
        with contextlib.suppress(AttributeError):
            self._log.close()

    def stop(self) -> bool:
        """Shut down cleanly (``POST /api/shutdown``); returns whether it exited by itself."""
        clean = False
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(urllib.error.URLError, OSError):
                self._request("/api/shutdown", method="POST").close()
            try:
                self.proc.wait(20)
                clean = True
            except subprocess.TimeoutExpired:
                pass
        self._kill()
        self._tmp.cleanup()
        return clean

    def __enter__(self) -> JupyterLabServer:
        return self.start()

    def __exit__(self, *exc):
        self.stop()


# ----------------------------------------------------------------------------- explorers
#: Where every explorer starts: pole set #1, k_E = 1e5 N/m, T = 10 ms. The readout is recomputed
#: from these where the explorer has no slider of that name.
def explorer_code_notebook(
    path: Path, explorer: str, imports: str = "from forcepos import widgets"
):
    """Write a notebook of two cells at ``path``: ``%matplotlib widget`` with ``imports``, then
    ``explorer`` (the code that builds and shows one explorer); return ``path``."""
    import nbformat
    from nbformat.v4 import new_code_cell, new_notebook

    nb = new_notebook(
        cells=[new_code_cell(f"%matplotlib widget\n{imports}"), new_code_cell(explorer)]
    )
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nbformat.write(nb, path)
    return path


START_POLE_SET = 1
START_K_E = 1e5
START_T = 0.01


@dataclass
class ExplorerSpec:
    """One live explorer to drive (the first cell of the notebook holding an ``.fp-readout``):
    which notebook, which sliders, which keys. The readout must show :func:`contract_expected`
    of the kernel's widget values after every press."""

    notebook: Path
    k_f: str = "k_f"
    pole: str = "p1"
    #: keys pressed on each slider; every press must change the figure
    presses: tuple[str, ...] = ("ArrowRight", "ArrowRight", "ArrowRight", "PageUp")
    #: further sliders, each pressed once (ArrowRight), checked like the presses
    extra: tuple[str, ...] = ()
    #: dropdowns set, ``(key, option label)``, checked like the presses (not timed against the
    #: latency target: the analog integrator's bound is a scan)
    choices: tuple[tuple[str, str], ...] = ()
    #: the loop options the explorer's widget values mean (``{description: value}`` -> the
    #: keywords of ``forcepos.max_force_gain`` and ``forcepos.stability``); none by default
    options: object = None

    @classmethod
    def of(cls, notebook: Path, **overrides) -> ExplorerSpec:
        """The spec of a notebook's explorer: its run-length and position-error sliders and the
        integrator choice too, where the explorer has them (forcepos.widgets); ``overrides``
        replace those fields (an explorer with controls of its own)."""
        text = Path(notebook).read_text()
        fields = {}
        if "SimulationExplorer(" in text:
            fields = dict(extra=("t_end", "delta"), choices=(("integrator", "analog"),))
        elif "ForceLoopExplorer(" in text:
            fields = dict(choices=(("integrator", "analog"),))
        return cls(notebook, **{**fields, **overrides})

    @property
    def id(self) -> str:
        return self.notebook.stem


def explorer_notebook(notebook: Path, directory: Path) -> Path:
    """A copy of ``notebook`` holding only its explorer: ``%matplotlib widget``, the study's
    import and the notebook's own explorer cell (its first code cell that makes one), written
    to ``directory`` under the same name. The browser drives the explorer a user of the notebook
    meets without running the notebook's other cells again (nbval has run them)."""
    import nbformat
    from nbformat.v4 import new_code_cell, new_notebook

    source = nbformat.read(notebook, as_version=4)
    cell = next(c for c in source.cells if c.cell_type == "code" and "Explorer(" in c.source)
    nb = new_notebook(
        cells=[
            new_code_cell("%matplotlib widget\nfrom forcepos.study import paper"),
            new_code_cell(cell.source),
        ],
        metadata=source.metadata,
    )
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / Path(notebook).name
    nbformat.write(nb, path)
    return path


def contract_expected(values: dict, spec: ExplorerSpec) -> dict:
    """The readout spans for the explorer's widget values (``{key: value}``, from the kernel),
    recomputed with forcepos: a ``str`` must match the span's text exactly, a ``float`` to the
    precision the span prints. Pole ``p<i>`` comes from slider ``p<i>`` when there is one,
    ``k_E``, ``T`` and ``integrator`` from controls keyed so, else from ``START_*`` (and the
    forward sum).

    Pole sliders may hold the pole or its magnitude (``forcepos.widgets`` shows ``|p_i|``):
    the pole is ``-abs(value)``. A ``continuous`` checkbox that is ticked means ``T = None``
    (``fp-g-max-sampled`` then reads ``n/a``); a design that fails reads ``n/a`` twice.
    """
    import forcepos
    from forcepos.study import paper

    base = paper.POLE_SETS[START_POLE_SET]
    poles = tuple(-abs(float(values.get(f"p{i + 1}", p))) for i, p in enumerate(base))
    k_E = float(values.get("k_E", START_K_E))
    k_f = float(values[spec.k_f])
    T = None if values.get("continuous") is True else values.get("T", START_T)
    how = {} if T is None else {"integrator": values.get("integrator", "forward")}
    try:
        ctl = forcepos.design_position_controller(paper.PLANT, poles)
    except ValueError as err:
        return {
            "fp-g": k_f * k_E,
            "fp-g-max": "n/a",
            "fp-g-max-sampled": "n/a",
            "fp-verdict": f"no design: {err}",
        }
    T = None if T is None else float(T)
    opts = {} if spec.options is None else spec.options({**values, "k_E": k_E})
    how = {**how, **opts}
    sampled = "n/a" if T is None else f"{forcepos.max_force_gain(ctl, k_E, T=T, **how):.6g}"
    return {
        "fp-g": k_f * k_E,
        "fp-g-max": f"{forcepos.max_force_gain(ctl, k_E, **opts):.6g}",
        "fp-g-max-sampled": sampled,
        "fp-verdict": forcepos.stability(ctl, k_E, k_f, T=T, **how).message,
    }


def parse_number(text: str) -> tuple[float, float]:
    """A number as a page prints it (d3-format: U+2212 minus, thin spaces) and half a unit of
    its last printed digit: ``"−4.5"`` -> ``(-4.5, 0.05)``, ``"0.00224"`` -> ``(0.00224, 5e-06)``."""
    t = text.strip().replace("\u2212", "-").replace("\u2009", "").replace(",", "")
    m = re.fullmatch(r"([-+]?)(\d*)(?:\.(\d*))?(?:[eE]([-+]?\d+))?", t)
    if not m or not (m.group(2) or m.group(3)):
        raise ValueError(f"not a number: {text!r}")
    decimals = len(m.group(3) or "")
    exponent = int(m.group(4) or 0)
    return float(t), 0.5 * 10.0 ** (exponent - decimals)


# JavaScript put in every page before it loads: a timestamp for each key press, and for every
# drawImage onto the watched canvas (how ipympl puts a new frame on screen) the time and a hash
# of the canvas pixels after it. performance.now() on both sides: one clock.
HOOK_JS = r"""
(() => {
  if (window.__fp) return;
  const fp = window.__fp = {draws: [], keys: [], readouts: [], watched: null};
  fp.hash = (c) => {
    const ctx = c.getContext('2d');
    const u = new Uint32Array(ctx.getImageData(0, 0, c.width, c.height).data.buffer);
    let h = 2166136261 >>> 0;
    for (let i = 0; i < u.length; i++) h = Math.imul(h ^ u[i], 16777619) >>> 0;
    return h;
  };
  const drawImage = CanvasRenderingContext2D.prototype.drawImage;
  CanvasRenderingContext2D.prototype.drawImage = function (...args) {
    const out = drawImage.apply(this, args);
    if (fp.watched !== null && this.canvas === fp.watched) {
      const t = performance.now();
      fp.draws.push({t, hash: fp.hash(this.canvas)});
    }
    return out;
  };
  window.addEventListener('keydown', (e) => fp.keys.push({t: performance.now(), key: e.key}), true);
  fp.watchReadout = (el) => {
    new MutationObserver(() => fp.readouts.push({t: performance.now(), text: el.textContent}))
      .observe(el, {subtree: true, childList: true, characterData: true});
  };
})();
"""

#: The notebook panel of the page, set by LabNotebook.open (other notebooks may be open too).
_PANEL_JS = "window.__fp.panel"

# Python run in the explorer's kernel (silently, no history): the values (numbers, booleans,
# strings) of every widget with a description, walking from the cell's displayed widgets
# through children and Output widgets.
_VALUES_PY = r"""
def _fp_browser_test_values(model_ids):
    import json
    from ipywidgets.widgets.widget import _instances
    values, seen, todo = {}, set(), [m for m in model_ids]
    while todo:
        w = _instances.get(todo.pop(0))
        if w is None or w.model_id in seen:
            continue
        seen.add(w.model_id)
        d, v = getattr(w, "description", ""), getattr(w, "value", None)
        if d and isinstance(v, (bool, int, float, str)):
            values.setdefault(d, v)
        todo += [c.model_id for c in (getattr(w, "children", None) or ())]
        for out in getattr(w, "outputs", None) or ():
            view = out.get("data", {}).get("application/vnd.jupyter.widget-view+json")
            if view:
                todo.append(view["model_id"])
    return json.dumps(values)
"""


@dataclass
class Press:
    """One key press on a slider and what followed."""

    slider: str
    key: str
    before: float
    after: float
    redraw_ms: float
    readout_ms: float | None
    draws: int


@dataclass
class ExplorerRun:
    spec: ExplorerSpec
    presses: list[Press] = field(default_factory=list)
    extras: list[Press] = field(default_factory=list)
    choices: list[Press] = field(default_factory=list)
    drags: list[Press] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    failed_requests: list[str] = field(default_factory=list)

    def median_redraw_ms(self) -> float:
        return statistics.median(p.redraw_ms for p in self.presses)

    def median_readout_ms(self) -> float | None:
        ms = [p.readout_ms for p in self.presses if p.readout_ms is not None]
        return statistics.median(ms) if ms else None

    @property
    def checked(self) -> list[Press]:
        """Every move checked: presses, extra sliders, choices and drags."""
        return [*self.presses, *self.extras, *self.choices, *self.drags]


class LabNotebook:
    """A notebook open in JupyterLab in a Playwright page."""

    def __init__(self, page, server: JupyterLabServer, notebook: Path, *, timeout_ms=60_000):
        self.page = page
        self.server = server
        self.notebook = Path(notebook)
        self.timeout_ms = timeout_ms
        self.console_errors: list[str] = []
        self.failed_requests: list[str] = []
        page.on("console", self._console)
        page.on("pageerror", lambda exc: self.console_errors.append(f"pageerror: {exc}"))
        page.on("requestfailed", self._request_failed)

    def _console(self, msg):
        if msg.type == "error":
            self.console_errors.append(msg.text)

    def _request_failed(self, request):
        if request.failure != "net::ERR_ABORTED":  # cancelled by the page itself
            self.failed_requests.append(f"{request.url[:120]}: {request.failure}")

    def open(self):
        """Open the notebook and wait for its kernel to be idle."""
        self.page.add_init_script(HOOK_JS)
        # ?reset: start from an empty workspace, not with the tabs another page left open
        self.page.goto(self.server.url(self.notebook) + "&reset", timeout=self.timeout_ms)
        self.page.wait_for_function(
            f"""() => {{
                const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;
                if (!(w && w.context && w.context.path === {json.dumps(self.server.paths[self.notebook.resolve()])}
                      && w.context.isReady && w.sessionContext.session?.kernel?.status === 'idle'))
                    return false;
                window.__fp.panel = w;
                return true;
            }}""",
            timeout=self.timeout_ms,
        )
        panel_id = self.page.evaluate(f"{_PANEL_JS}.id")
        self.panel = self.page.locator(f'[id="{panel_id}"]')
        return self

    def run_all(self):
        """Run every cell (the Run > Run All Cells command) and wait until the kernel is idle
        with every code cell executed; raise on an error output."""
        self.page.evaluate(
            "async () => await window.jupyterapp.commands.execute('notebook:run-all-cells')"
        )
        self.page.wait_for_function(
            f"""() => {{
                const w = {_PANEL_JS};
                if (w.sessionContext.session?.kernel?.status !== 'idle') return false;
                return w.content.widgets.every(c => c.model.type !== 'code'
                    || c.model.sharedModel.getSource().trim() === ''
                    || (c.model.executionCount !== null && !c.promptNode?.textContent.includes('*')));
            }}""",
            timeout=self.timeout_ms * 3,
        )
        errors = self.page.evaluate(
            f"""() => {{
                const errs = [];
                {_PANEL_JS}.content.widgets.forEach((c, i) => {{
                    if (c.model.type !== 'code') return;
                    for (let j = 0; j < c.model.outputs.length; j++) {{
                        const o = c.model.outputs.get(j).toJSON();
                        if (o.output_type === 'error')
                            errs.push(`cell ${{i}}: ${{o.ename}}: ${{o.evalue}}`);
                    }}
                }});
                return errs;
            }}"""
        )
        if errors:
            raise AssertionError(f"{self.notebook.name}: error outputs: {errors}")
        return self

    def kernel_eval(self, expr: str) -> str:
        """The ``repr`` of ``expr`` evaluated in the notebook's kernel (silently, no history)."""
        content = self.page.evaluate(
            f"""async (expr) => {{
                const k = {_PANEL_JS}.sessionContext.session.kernel;
                const f = k.requestExecute({{code: '', silent: true, store_history: false,
                    user_expressions: {{v: expr}}, allow_stdin: false, stop_on_error: false}});
                return (await f.done).content;
            }}""",
            expr,
        )
        result = content.get("user_expressions", {}).get("v", {})
        if content.get("status") != "ok" or result.get("status") != "ok":
            raise AssertionError(f"evaluating {expr!r} in the kernel failed: {content}")
        return result["data"]["text/plain"]

    def kernel_values(self, cell_index: int) -> dict:
        """``{key: value}`` of the widgets displayed by cell ``cell_index``, exactly, from the
        kernel (a description is turned into its control's key, see :func:`label_key`)."""
        model_ids = self.page.evaluate(
            f"""(i) => {{
                const c = {_PANEL_JS}.content.widgets[i], ids = [];
                for (let j = 0; j < c.model.outputs.length; j++) {{
                    const v = c.model.outputs.get(j).data['application/vnd.jupyter.widget-view+json'];
                    if (v) ids.push(v.model_id);
                }}
                return ids;
            }}""",
            cell_index,
        )
        content = self.page.evaluate(
            f"""async ([code, expr]) => {{
                const k = {_PANEL_JS}.sessionContext.session.kernel;
                const f = k.requestExecute({{code, silent: true, store_history: false,
                    user_expressions: {{v: expr}}, allow_stdin: false, stop_on_error: false}});
                return (await f.done).content;
            }}""",
            [_VALUES_PY, f"_fp_browser_test_values({model_ids!r})"],
        )
        result = content.get("user_expressions", {}).get("v", {})
        if content.get("status") != "ok" or result.get("status") != "ok":
            raise AssertionError(f"reading the widget values from the kernel failed: {content}")
        values = json.loads(ast.literal_eval(result["data"]["text/plain"]))
        return {label_key(d): v for d, v in values.items()}


def control_label(name: str) -> str:
    """The label forcepos's explorers give the control keyed ``name`` (``name`` itself for one
    they do not label, e.g. the stand-in explorer's)."""
    from forcepos.widgets.controls import control_label as label

    return label(name)


def label_key(description: str) -> str:
    """The key of the control that shows ``description`` (the inverse of :func:`control_label`)."""
    from forcepos.widgets.controls import control_key

    return control_key(description)


# The page-side conditions and readings of quiesce and time_action (JavaScript, over window.__fp).
_QUIET_JS = f"""(q) => {{
                const fp = window.__fp, d = fp.draws, r = fp.readouts;
                const last = Math.max(d.length ? d[d.length - 1].t : 0, r.length ? r[r.length - 1].t : 0);
                return {_PANEL_JS}.sessionContext.session.kernel.status === 'idle'
                    && performance.now() - last > q;
            }}"""
_STATE_JS = """(c) => ({hash: window.__fp.hash(c), draws: window.__fp.draws.length,
                        readouts: window.__fp.readouts.length, keys: window.__fp.keys.length})"""
_STATE_NO_CANVAS_JS = """() => ({hash: null, draws: window.__fp.draws.length,
                        readouts: window.__fp.readouts.length, keys: window.__fp.keys.length})"""
_REDRAWN_JS = """([h, n, k]) => {
                    const fp = window.__fp;
                    if (fp.keys.length <= k) return false;
                    const t0 = fp.keys[k].t;
                    return fp.draws.slice(n).some(d => d.t >= t0 && d.hash !== h);
                }"""
_READOUT_CHANGED_JS = """([r, k]) => {
                    const fp = window.__fp;
                    if (fp.keys.length <= k) return false;
                    const t0 = fp.keys[k].t;
                    return fp.readouts.slice(r).some(x => x.t >= t0);
                }"""
_SINCE_JS = """([n, r, k]) => ({key: window.__fp.keys[k], draws: window.__fp.draws.slice(n),
                                readouts: window.__fp.readouts.slice(r)})"""


def quiesce(page, quiet_ms: float = 400, timeout_ms: float = 30_000):
    """Wait until the kernel is idle and the watched canvas and readout have not changed for
    ``quiet_ms``."""
    page.wait_for_function(
        _QUIET_JS,
        arg=quiet_ms,
        timeout=timeout_ms,
        polling=50,
    )


def watch(canvas=None, readout=None):
    """Record the draws onto ``canvas`` (a locator; waits until it has a size) and the changes
    of ``readout`` (a locator) in ``window.__fp``."""
    if canvas is not None:
        canvas.page.wait_for_function(
            "(c) => c.width > 0 && c.height > 0", arg=canvas.element_handle()
        )
        canvas.evaluate("(c) => { window.__fp.watched = c; }")
    if readout is not None:
        readout.evaluate("(el) => window.__fp.watchReadout(el)")


def _label(cell, name: str):
    """The label of control ``name`` in ``cell``: ``name`` itself or :func:`control_label`."""
    names = "|".join(re.escape(n) for n in {name, control_label(name)})
    return cell.page.locator(".widget-label", has_text=re.compile(rf"^\s*(?:{names})\s*$"))


def slider(cell, name: str):
    """The slider of control ``name`` in ``cell`` (a locator), found by its label."""
    return cell.locator(".widget-slider").filter(has=_label(cell, name)).first


def dropdown(cell, name: str):
    """The ``<select>`` of dropdown ``name`` in ``cell`` (a locator), found by its label."""
    return cell.locator(".widget-dropdown").filter(has=_label(cell, name)).locator("select").first


def slider_handle(cell, name: str):
    """The handle of :func:`slider` ``(cell, name)``."""
    return slider(cell, name).locator(".noUi-handle").first


def press_key(handle, key: str):
    handle.focus()
    handle.press(key)


@dataclass
class Timing:
    """From an action's key event (``window.__fp.keys``) to the first redraw with new pixels
    and to the first readout change, in ms (``None``: none), and the draws that followed."""

    redraw_ms: float | None
    readout_ms: float | None
    draws: int


def time_action(page, act, canvas=None, *, what: str = "", timeout_ms: float = 20_000) -> Timing:
    """Wait for quiet, run ``act()`` (which must cause a key event, or push one itself), then
    wait for the watched ``canvas`` to show new pixels after it, or, without a canvas, for the
    watched readout to change; wait for quiet again and return the :class:`Timing`."""
    quiesce(page)
    if canvas is None:
        state = page.evaluate(_STATE_NO_CANVAS_JS)
    else:
        state = page.evaluate(_STATE_JS, canvas.element_handle())
    act()
    if canvas is not None:
        try:
            page.wait_for_function(
                _REDRAWN_JS,
                arg=[state["hash"], state["draws"], state["keys"]],
                timeout=timeout_ms,
                polling="raf",
            )
        except Exception as exc:
            draws = page.evaluate("(n) => window.__fp.draws.slice(n)", state["draws"])
            raise AssertionError(
                f"{what}: the figure did not change within "
                f"{timeout_ms / 1e3:g} s ({len(draws)} draws, none with new pixels)"
            ) from exc
    else:
        page.wait_for_function(
            _READOUT_CHANGED_JS,
            arg=[state["readouts"], state["keys"]],
            timeout=timeout_ms,
            polling="raf",
        )
    quiesce(page)
    fp = page.evaluate(
        _SINCE_JS,
        [state["draws"], state["readouts"], state["keys"]],
    )
    t0 = fp["key"]["t"]
    redraw = next(
        (d["t"] for d in fp["draws"] if d["t"] >= t0 and d["hash"] != state["hash"]), None
    )
    readout = next((r["t"] for r in fp["readouts"] if r["t"] >= t0), None)
    return Timing(
        redraw_ms=None if redraw is None else redraw - t0,
        readout_ms=None if readout is None else readout - t0,
        draws=len(fp["draws"]),
    )


def press_and_time(page, handle, key: str, canvas=None, timeout_ms: float = 20_000) -> Timing:
    """Press ``key`` on a slider ``handle``; see :func:`time_action`."""
    return time_action(
        page, lambda: press_key(handle, key), canvas, what=key, timeout_ms=timeout_ms
    )


class Explorer:
    """One explorer (a cell holding an ``.fp-readout``) of an open notebook."""

    def __init__(self, nb: LabNotebook, spec: ExplorerSpec):
        self.nb = nb
        self.page = nb.page
        self.spec = spec
        page = self.page
        self.cell = (
            nb.panel.locator(".jp-Notebook .jp-Cell").filter(has=page.locator(".fp-readout")).first
        )
        self.readout = self.cell.locator(".fp-readout").first
        self.canvas = self.cell.locator(".jupyter-matplotlib-canvas-div > canvas").first

    def attach(self, timeout_ms: float = 60_000):
        """Wait for the readout, the sliders and the figure; watch the canvas."""
        self.readout.locator(".fp-verdict").wait_for(timeout=timeout_ms)
        for name in (self.spec.k_f, self.spec.pole, *self.spec.extra):
            try:
                self.handle(name).wait_for(timeout=10_000)
            except Exception:
                names = self.cell.locator(".widget-slider .widget-label").all_inner_texts()
                raise AssertionError(
                    f"{self.spec.id}: no slider {name!r} in the explorer's cell; sliders: {names}"
                ) from None
        try:
            self.canvas.wait_for(timeout=timeout_ms)
        except Exception:
            raise AssertionError(
                f"{self.spec.id}: no ipympl canvas in the explorer's cell"
            ) from None
        watch(self.canvas, self.readout)
        self.cell_index = self.cell.evaluate(
            f"(el) => {_PANEL_JS}.content.widgets.findIndex(w => w.node === el)"
        )
        assert self.cell_index >= 0
        self.quiesce()
        return self

    def slider(self, name: str):
        return slider(self.cell, name)

    def handle(self, name: str):
        return slider_handle(self.cell, name)

    def slider_text(self, name: str) -> str:
        return self.slider(name).locator(".widget-readout").first.inner_text()

    def spans(self) -> dict[str, str]:
        return {
            cls: self.readout.locator(f".{cls}").first.inner_text()
            for cls in ("fp-g", "fp-g-max", "fp-g-max-sampled", "fp-verdict")
        }

    def quiesce(self, quiet_ms: float = 400, timeout_ms: float = 30_000):
        """Wait until the kernel is idle and the canvas has not been drawn for ``quiet_ms``."""
        quiesce(self.page, quiet_ms, timeout_ms)

    def press(self, name: str, key: str, timeout_ms: float = 20_000) -> Press:
        """Press ``key`` on slider ``name``; wait for the canvas pixels and the readout to change;
        check the readout against the kernel's new values. Returns the timings."""
        return self._act(name, key, lambda: press_key(self.handle(name), key), timeout_ms)

    def choose(self, name: str, option: str, timeout_ms: float = 30_000) -> Press:
        """Choose ``option`` (its label) in dropdown ``name``, then check as for :meth:`press`
        (timed from the choice)."""

        def act():
            self.page.evaluate("() => window.__fp.keys.push({t: performance.now(), key: 'choose'})")
            dropdown(self.cell, name).select_option(label=option)

        return self._act(name, f"choose {option!r}", act, timeout_ms, number=False)

    def drag(self, name: str, dx: float = 40.0, timeout_ms: float = 20_000) -> Press:
        """Drag the handle of slider ``name`` by ``dx`` pixels with the mouse, as a user would,
        then check as for :meth:`press` (timed from the mouse press)."""

        def act():
            box = self.handle(name).bounding_box()
            x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            self.page.mouse.move(x, y)
            self.page.evaluate("() => window.__fp.keys.push({t: performance.now(), key: 'drag'})")
            self.page.mouse.down()
            self.page.mouse.move(x + dx / 2, y, steps=4)
            self.page.mouse.move(x + dx, y, steps=4)
            self.page.mouse.up()

        return self._act(name, f"drag {dx:+g} px", act, timeout_ms)

    def _act(self, name: str, key: str, act, timeout_ms: float, number: bool = True) -> Press:
        self.quiesce()
        before = self.nb.kernel_values(self.cell_index)
        timing = time_action(
            self.page,
            act,
            self.canvas,
            what=f"{self.spec.id}: {key} on {name}",
            timeout_ms=timeout_ms,
        )
        after = self.nb.kernel_values(self.cell_index)
        self.check_readout(after, name, before, number=number)
        return Press(
            slider=name,
            key=key,
            before=before[name],
            after=after[name],
            redraw_ms=timing.redraw_ms,
            readout_ms=timing.readout_ms,
            draws=timing.draws,
        )

    def check_readout(
        self, values: dict, name: str, before: dict, timeout_s: float = 10.0, number: bool = True
    ):
        """The control moved, a slider's readout shows the kernel's value, and the readout spans
        equal what forcepos computes for the kernel's values."""
        assert values[name] != before[name], f"{name}: value did not change ({values[name]!r})"
        if number:
            shown, tol = parse_number(self.slider_text(name))
            assert abs(shown - values[name]) <= tol * 1.01 + 1e-12 * abs(values[name]), (
                f"{name}: the slider shows {self.slider_text(name)!r}, "
                f"the kernel has {values[name]!r}"
            )
        want = contract_expected(values, self.spec)
        deadline = time.monotonic() + timeout_s
        while True:
            got = self.spans()
            bad = {k: (got[k], v) for k, v in want.items() if not _span_matches(got[k], v)}
            if not bad or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert not bad, (
            f"{self.spec.id}: after {name} -> {values[name]!r} ({values}) the readout shows "
            + "; ".join(f"{k} = {g!r}, expected {w!r}" for k, (g, w) in bad.items())
        )


def _span_matches(text: str, want) -> bool:
    if isinstance(want, str):
        return text.strip() == want
    try:
        shown, tol = parse_number(text)
    except ValueError:
        return False
    return math.isclose(shown, want, rel_tol=1e-9) or abs(shown - want) <= tol * 1.01


def drive_explorer(
    page, server: JupyterLabServer, spec: ExplorerSpec, screenshot=None, drag: bool = True
) -> ExplorerRun:
    """Open ``spec.notebook``, run all cells, press each key of ``spec.presses`` on the k_f slider,
    then on the pole slider, ArrowRight once on each of ``spec.extra``, set each dropdown of
    ``spec.choices``, then (``drag``) drag the k_f slider with the mouse, checking the figure and
    the readout after every move."""
    nb = LabNotebook(page, server, spec.notebook).open().run_all()
    explorer = Explorer(nb, spec).attach()
    run = ExplorerRun(spec)
    for name in (spec.k_f, spec.pole):
        for key in spec.presses:
            run.presses.append(explorer.press(name, key))
    for name in spec.extra:
        run.extras.append(explorer.press(name, "ArrowRight"))
    for name, option in spec.choices:
        run.choices.append(explorer.choose(name, option))
    if drag:
        run.drags.append(explorer.drag(spec.k_f))
    if screenshot is not None:
        Path(screenshot).parent.mkdir(parents=True, exist_ok=True)
        explorer.cell.scroll_into_view_if_needed()
        page.screenshot(path=str(screenshot))
    run.console_errors = list(nb.console_errors)
    run.failed_requests = list(nb.failed_requests)
    return run
