"""Offline HTML report: ``python -m forcepos report [--out reports/] [--with-code] [--notebooks DIR]``.

Executes every notebook ``DIR/[0-9]*.ipynb`` (sorted by name) top to bottom in a fresh kernel of
the running Python (the ``python3`` kernel of this environment, whatever kernelspecs are
installed elsewhere), then writes one self-contained HTML page per notebook and an ``index.html``
that links them, each with a one-line summary.

The pages load nothing from the network and need no JavaScript:

- figures are embedded as ``data:`` URIs (PNG);
- nbconvert's CDN scripts (require.js, MathJax, Mermaid, the Jupyter widgets HTML manager) are
  left out of the template;
- LaTeX math in Markdown is converted to MathML by latex2mathml, which browsers render natively
  (no MathJax from a CDN), ``\tag{}`` as an equation number; the TeX stays in a ``data-tex``
  attribute, and whatever latex2mathml cannot convert is shown as TeX source in a code font;
- a live widget (an ipywidgets explorer, an ipympl figure) appears as a static snapshot of its
  state at the end of the run: the figure as a PNG drawn by the kernel from the figure itself,
  the readouts' HTML, each slider's name and value, and a note that the sliders need JupyterLab.

Every page is checked before it is written: a ``<script src>``, ``<link href>``, ``<img src>``
(or other embedded resource), CSS ``@import`` or ``url(...)`` that is not a ``data:`` URI or an
in-page reference makes that notebook fail.

Summary convention
------------------
The index shows one line per notebook, taken from the notebook itself, first match wins:

1. the first line of executed output (stdout, or a ``text/plain`` / ``text/markdown`` result)
   that starts with ``Summary:``, e.g. ``print(f"Summary: Figs. 8-12 reproduced; ...")``.
   Printed by the notebook, it can state what the run actually computed;
2. else the first Markdown paragraph that starts with ``Summary:`` (emphasis allowed:
   ``**Summary:** both tables reproduced ...``), joined into one line;
3. else the first paragraph of the first Markdown cell tagged ``summary``;
4. else "no summary".

Cell tags honoured: ``remove-cell`` (left out), ``remove-input`` (code hidden even with
``--with-code``), ``remove-output`` (outputs left out), ``raises-exception`` (an error there is
expected and does not fail the notebook), ``skip-execution`` (not run).

The command line is :func:`add_arguments` + :func:`run`; :func:`build_report` does the work.
"""

from __future__ import annotations

import argparse
import ast
import copy
import datetime as _dt
import html
import json
import re
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "NotebookResult",
    "ReportError",
    "add_arguments",
    "run",
    "build_report",
    "find_notebooks",
    "execute_notebook",
    "export_html",
    "find_summary",
    "remote_resources",
    "save_executed",
]

NOTEBOOK_GLOB = "[0-9]*.ipynb"
SUMMARY_PREFIX = "Summary:"
SUMMARY_TAG = "summary"
NO_SUMMARY = "no summary (print a line or write a Markdown paragraph starting with 'Summary:')"
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
WIDGET_STATE = "application/vnd.jupyter.widget-state+json"
WIDGET_NOTE_CLASS = "fp-widget-note"


# ----------------------------------------------------------------------------- results
@dataclass
class ReportError:
    """Why one notebook failed: where (cell index, 0-based into the notebook's cells) and what."""

    notebook: str
    message: str
    cell_index: int | None = None
    cell_first_line: str | None = None

    def describe(self) -> str:
        """E.g. ``02_x.ipynb: cell 6 ('ctl = design(...)'): ZeroDivisionError: division by zero``."""
        where = self.notebook
        if self.cell_index is not None:
            where += f": cell {self.cell_index} (0-based, first line {self.cell_first_line!r})"
        return f"{where}: {self.message}"


@dataclass
class NotebookResult:
    """One notebook of the report."""

    name: str
    source: Path
    page: Path | None
    summary: str
    seconds: float
    error: ReportError | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


# ----------------------------------------------------------------------------- discovery
def find_notebooks(directory: Path | str) -> list[Path]:
    """The study's notebooks in ``directory``: ``[0-9]*.ipynb``, sorted by name."""
    directory = Path(directory)
    return sorted(p for p in directory.glob(NOTEBOOK_GLOB) if p.is_file())


# ----------------------------------------------------------------------------- execution
# Run in the kernel after the last cell: every ipympl canvas drawn to PNG from its figure as it
# stands now (the PNG that ipympl puts in a bundle is from display time; a canvas shown inside a
# VBox has none at all).
_SNAPSHOT_SOURCE = r"""
def _forcepos_report_snapshots():
    import base64, io, json, sys
    nbagg = sys.modules.get("ipympl.backend_nbagg")
    if nbagg is None:
        return "{}"
    from ipywidgets.widgets.widget import _instances
    out = {}
    for w in list(_instances.values()):
        if isinstance(w, nbagg.Canvas) and getattr(w, "figure", None) is not None:
            buf = io.BytesIO()
            w.figure.savefig(buf, format="png", dpi="figure")
            out[w.model_id] = base64.b64encode(buf.getvalue()).decode("ascii")
    return json.dumps(out)
"""


def _kernel_manager():
    """A kernel manager whose ``python3`` is this interpreter (``sys.executable``)."""
    from ipykernel.kernelspec import RESOURCES, get_kernel_dict
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import AsyncKernelManager

    class _ThisPython(KernelSpecManager):
        def get_kernel_spec(self, kernel_name):
            if kernel_name == "python3":
                return self.kernel_spec_class(resource_dir=RESOURCES, **get_kernel_dict())
            return super().get_kernel_spec(kernel_name)

    return AsyncKernelManager(kernel_name="python3", kernel_spec_manager=_ThisPython())


def _first_line(source: str) -> str:
    for line in source.splitlines():
        if line.strip():
            return line.strip()[:120]
    return ""


def _cell_error_message(exc: BaseException) -> str:
    from nbclient.exceptions import CellExecutionError, CellTimeoutError, DeadKernelError

    if isinstance(exc, CellExecutionError):
        return f"{exc.ename}: {exc.evalue}"
    if isinstance(exc, CellTimeoutError):
        return f"timed out: {str(exc).splitlines()[0]}"
    if isinstance(exc, DeadKernelError):
        return "the kernel died"
    return f"{type(exc).__name__}: {exc}"


async def _execute(nb, cwd: Path, timeout: float | None, kernel_log, widgets: bool = True):
    """Run ``nb`` in place; returns (snapshots, failing cell's index or None, its exception or None).

    ``widgets=False``: no widget state, canvas snapshots or execution timestamps are recorded.

    The body follows ``NotebookClient.async_execute`` (kernel info, then each cell, then the
    widget state) rather than calling it, for two reasons: the canvas snapshots must be taken in
    the live kernel after the last cell, and nbclient's only hook after the last cell,
    ``on_notebook_complete``, runs once the kernel has been shut down; and a failing cell
    must end the run with its index and message, not an exception out of the kernel context.
    """
    from nbclient import NotebookClient

    client = NotebookClient(
        nb,
        km=_kernel_manager(),
        timeout=timeout,
        allow_errors=False,
        store_widget_state=widgets,
        record_timing=widgets,
        resources={"metadata": {"path": str(cwd)}},
    )
    client.reset_execution_trackers()
    snapshots: dict[str, str] = {}
    failed_at = failure = None
    async with client.async_setup_kernel(stderr=kernel_log, stdout=kernel_log):
        msg_id = client.kc.kernel_info()
        info = await client.async_wait_for_reply(msg_id)
        if info is not None and "language_info" in info["content"]:
            nb.metadata["language_info"] = info["content"]["language_info"]
        for index, cell in enumerate(nb.cells):
            try:
                await client.async_execute_cell(
                    cell, index, execution_count=client.code_cells_executed + 1
                )
            except Exception as exc:  # the failing cell: report it, run no further
                failed_at, failure = index, exc
                break
        if failed_at is None and widgets:
            msg_id = client.kc.execute(
                _SNAPSHOT_SOURCE,
                silent=True,
                store_history=False,
                user_expressions={"png": "_forcepos_report_snapshots()"},
            )
            reply = await client.async_wait_for_reply(msg_id)
            expr = (reply or {}).get("content", {}).get("user_expressions", {}).get("png", {})
            if expr.get("status") == "ok":
                snapshots = json.loads(ast.literal_eval(expr["data"]["text/plain"]))
        client.set_widgets_metadata()
    return snapshots, failed_at, failure


def execute_notebook(path: Path | str, *, timeout: float | None = 600, widgets: bool = True):
    """Execute the notebook at ``path`` in a fresh kernel, in the notebook's directory.

    Returns ``(nb, snapshots, error)``: the executed notebook (outputs filled in up to a failing
    cell), the PNG (base64) of every ipympl canvas by widget model id, and a
    :class:`ReportError` or ``None``. With ``widgets=False`` neither the widget state
    (``nb.metadata.widgets``) nor the cells' execution timestamps are recorded and
    ``snapshots`` is empty: for saving the notebook, where they would be thrown away.
    """
    import nbformat
    from jupyter_core.utils import run_sync  # nbclient's: also from inside a running event loop
    from nbclient.exceptions import DeadKernelError

    path = Path(path)
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryFile(mode="w+", encoding="utf-8", errors="replace") as log:
        try:
            snapshots, index, failure = run_sync(_execute)(
                nb, path.parent.resolve(), timeout, log, widgets
            )
            message = None if failure is None else _cell_error_message(failure)
        except Exception as exc:  # kernel start-up failure and the like
            snapshots, index, failure, message = {}, None, exc, f"{type(exc).__name__}: {exc}"
        if message is not None and (index is None or isinstance(failure, DeadKernelError)):
            log.seek(0)
            tail = log.read()[-2000:].strip()
            if tail:
                message += f"\nkernel output:\n{tail}"
    error = None
    if message is not None:
        first = _first_line(nb.cells[index].source) if index is not None else None
        error = ReportError(path.name, message, index, first)
    return nb, snapshots, error


def save_executed(path: Path | str, *, timeout: float | None = 600) -> ReportError | None:
    """Execute the notebook at ``path`` in a fresh kernel and save it in place with its outputs.

    What nbval compares later is what this run printed. Machine-specific noise is neither
    recorded nor saved: the widget state and the widget views that would need it (model ids,
    canvas snapshots), and the cells' execution timestamps (also those an earlier run left in
    the file).
    Returns the error if a cell failed (the notebook is then left unchanged).
    """
    import nbformat

    path = Path(path)
    nb, _, error = execute_notebook(path, timeout=timeout, widgets=False)
    if error is not None:
        return error
    nb.metadata.pop("widgets", None)  # recorded by an earlier run, perhaps
    for cell in nb.cells:
        cell.metadata.pop("execution", None)
        for output in cell.get("outputs", ()):
            # Without the widget state a view can only render as "model not found", and its
            # random model id changes on every run; the text/plain beside it stays.
            output.get("data", {}).pop(WIDGET_VIEW, None)
    nbformat.write(nb, path)
    return None


# ----------------------------------------------------------------------------- summary
def _summary_in_text(text: str) -> str | None:
    for line in text.splitlines():
        line = line.strip()
        if line.startswith(SUMMARY_PREFIX):
            return line[len(SUMMARY_PREFIX) :].strip()
    return None


def _strip_markdown(line: str) -> str:
    line = re.sub(r"^\s*(#+|[-+>]|\*(?=\s)|\d+\.)\s*", "", line)
    line = re.sub(r"\*\*|__(?=\w)|(?<=\w)__|[*`$]", "", line)  # emphasis, code, math; k_f stays
    line = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", line)
    return line.strip()


def _paragraphs(markdown: str):
    """Markdown paragraphs (blank-line separated), each joined into one plain-text line."""
    for block in re.split(r"\n\s*\n", markdown):
        text = " ".join(_strip_markdown(line) for line in block.splitlines())
        text = re.sub(r"\s+", " ", text).strip()
        if text:
            yield text


def find_summary(nb) -> str | None:
    """The notebook's one-line summary by the convention above, or ``None``."""
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            texts = []
            if out.get("output_type") == "stream" and out.get("name") == "stdout":
                texts.append(_join(out.get("text", "")))
            data = out.get("data", {})
            for mime in ("text/markdown", "text/plain"):
                if mime in data:
                    texts.append(_join(data[mime]))
                    break
            for text in texts:
                found = _summary_in_text(text)
                if found:
                    return found
    markdown = [c for c in nb.cells if c.cell_type == "markdown"]
    for cell in markdown:
        for para in _paragraphs(cell.source):
            if para.startswith(SUMMARY_PREFIX):
                return para[len(SUMMARY_PREFIX) :].strip()
    for cell in markdown:
        if SUMMARY_TAG in cell.get("metadata", {}).get("tags", []):
            for para in _paragraphs(cell.source):
                return para
    return None


# ----------------------------------------------------------------------------- static widgets
def _fmt_value(value, spec: str | None) -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return html.escape(str(value))
    if spec:
        try:
            return html.escape(format(value, spec.lstrip("~")))
        except (ValueError, TypeError):
            pass
    return html.escape(f"{value:.6g}" if isinstance(value, float) else str(value))


class _StaticWidgets:
    """Static HTML for a widget tree, from the widget state nbclient recorded."""

    def __init__(self, state: dict, snapshots: dict[str, str]):
        self.state = state
        self.snapshots = snapshots

    def render(self, model_id: str, depth: int = 0) -> str | None:
        model = self.state.get(model_id)
        if model is None or depth > 20:
            return None
        name = model.get("model_name", "")
        s = model.get("state", {})
        classes = " ".join(html.escape(c) for c in s.get("_dom_classes", []))
        desc = s.get("description") or ""
        label = f'<span class="fp-static-label">{html.escape(desc)}</span> ' if desc else ""
        if name == "MPLCanvasModel":
            return self._canvas(model_id, s)
        if "children" in s:
            kids = [self.render(_ref(c), depth + 1) for c in s["children"]]
            kind = "fp-static-hbox" if name == "HBoxModel" else "fp-static-vbox"
            inner = "".join(f"<div>{k}</div>" for k in kids if k)
            return f'<div class="{kind} {classes}">{inner}</div>'
        if name in ("HTMLModel", "HTMLMathModel"):
            return f'<div class="fp-static-html {classes}">{label}{s.get("value", "")}</div>'
        if name == "LabelModel":
            return f'<div class="fp-static-html {classes}">{html.escape(str(s.get("value", "")))}</div>'
        if name == "OutputModel":
            return self._outputs(s.get("outputs", []), depth)
        if name == "ButtonModel":
            return f'<span class="fp-static-control {classes}">[{html.escape(desc)}]</span>'
        if "_options_labels" in s and "index" in s:
            labels, index = s["_options_labels"], s["index"]
            if isinstance(index, int) and 0 <= index < len(labels):
                value = html.escape(str(labels[index]))
            elif isinstance(index, list | tuple):
                value = html.escape(", ".join(str(labels[i]) for i in index))
            else:
                value = ""
            return f'<span class="fp-static-control {classes}">{label}{value}</span>'
        if "value" in s:
            value = s["value"]
            if isinstance(value, list) and len(value) == 2:
                text = " – ".join(_fmt_value(v, s.get("readout_format")) for v in value)
            else:
                text = _fmt_value(value, s.get("readout_format"))
            return f'<span class="fp-static-control {classes}">{label}<b>{text}</b></span>'
        return None

    def _canvas(self, model_id: str, s: dict) -> str:
        png = self.snapshots.get(model_id)
        if png is None and isinstance(s.get("_data_url"), str):
            png = s["_data_url"].split("base64,", 1)[-1]
        if not png:
            return '<div class="fp-static-missing">(figure not available)</div>'
        alt = html.escape(s.get("_figure_label") or "figure")
        width = ""
        size = s.get("_size")
        if isinstance(size, list | tuple) and len(size) == 2 and size[0]:
            width = f' width="{int(size[0])}"'
        return (
            f'<img class="fp-static-figure" alt="{alt}"{width} src="data:image/png;base64,{png}">'
        )

    def _outputs(self, outputs: list, depth: int) -> str:
        parts = []
        for out in outputs:
            data = out.get("data", {})
            if WIDGET_VIEW in data:
                parts.append(self.render(data[WIDGET_VIEW].get("model_id", ""), depth + 1) or "")
            elif "image/png" in data:
                parts.append(f'<img alt="output" src="data:image/png;base64,{data["image/png"]}">')
            elif "text/html" in data:
                parts.append(_join(data["text/html"]))
            elif "text/plain" in data:
                parts.append(f"<pre>{html.escape(_join(data['text/plain']))}</pre>")
            elif out.get("output_type") == "stream":
                parts.append(f"<pre>{html.escape(_join(out.get('text', '')))}</pre>")
        return '<div class="fp-static-output">' + "".join(parts) + "</div>"


def _ref(child) -> str:
    return child[len("IPY_MODEL_") :] if isinstance(child, str) else ""


def _join(text) -> str:
    return text if isinstance(text, str) else "".join(text)


def _widget_note(notebook_hint: str) -> str:
    return (
        f'<p class="{WIDGET_NOTE_CLASS}">Live widget, shown as a static snapshot of its state at the '
        "end of the run. The sliders (and the figure's zoom and pan) need JupyterLab: "
        f"<code>{html.escape(notebook_hint)}</code></p>"
    )


def _staticize_widgets(nb, snapshots: dict[str, str], notebook_hint: str) -> None:
    """Replace every widget output by static HTML; drop the widget state."""
    state = nb.metadata.get("widgets", {}).get(WIDGET_STATE, {}).get("state", {})
    static = _StaticWidgets(state, snapshots)
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            data = out.get("data")
            if not data or WIDGET_VIEW not in data:
                continue
            body = static.render(data[WIDGET_VIEW].get("model_id", ""))
            if body is None and "image/png" in data:
                body = f'<img alt="figure" src="data:image/png;base64,{data["image/png"]}">'
            if body is None:
                body = f"<pre>{html.escape(_join(data.get('text/plain', 'widget')))}</pre>"
            out["data"] = {
                "text/html": f'<div class="fp-widget-static">{_widget_note(notebook_hint)}{body}</div>',
                "text/plain": data.get("text/plain", ""),
            }
            out["metadata"] = {}
    nb.metadata.pop("widgets", None)


# ----------------------------------------------------------------------------- HTML export
_CSS = """
body { max-width: 1100px; margin: 0 auto; }
.fp-header { font-family: var(--jp-ui-font-family, sans-serif); border-bottom: 1px solid #ccc;
  padding: 0.6em 1em 0.8em; margin-bottom: 1em; }
.fp-header h1 { font-size: 1.3em; margin: 0.3em 0; }
.fp-header p { margin: 0.25em 0; }
.fp-summary { font-weight: 600; }
.fp-meta { color: #666; font-size: 0.85em; }
.fp-failed { color: #a00; font-weight: 600; white-space: pre-wrap; }
code.fp-tex, pre.fp-tex { font-family: var(--jp-code-font-family, monospace); background: #f4f4f8;
  color: #223; border-radius: 3px; }
code.fp-tex { padding: 0 0.2em; }
pre.fp-tex, code.fp-tex-display { display: block; padding: 0.4em 0.8em; margin: 0.5em 2em;
  white-space: pre-wrap; }
.fp-math-display { display: flex; align-items: center; justify-content: center; gap: 2em;
  margin: 0.6em 0; overflow-x: auto; }
.fp-math-display math { font-size: 1.1em; }
.fp-eqno { color: #555; }
.fp-widget-static { border-left: 3px solid #8ab; padding: 0.2em 0 0.4em 0.8em; }
.fp-widget-note { font-family: var(--jp-ui-font-family, sans-serif); font-size: 0.85em;
  color: #456; background: #eef5f8; padding: 0.3em 0.6em; margin: 0.2em 0 0.6em; }
.fp-static-hbox { display: flex; flex-wrap: wrap; gap: 1.5em; align-items: baseline; }
.fp-static-vbox { display: flex; flex-direction: column; gap: 0.4em; }
.fp-static-control { font-family: var(--jp-code-font-family, monospace); }
.fp-static-label { color: #555; }
.fp-static-figure { max-width: 100%; height: auto; }
"""

# The codecell block is lab/base.html.j2's, with ``jp-mod-noInput`` also on a cell whose source is
# removed per cell (``metadata.transient.remove_source``, as TagRemovePreprocessor marks it), not
# only when every input is excluded; ``super.super()`` is the cell body of base/null.j2.
_TEMPLATE = r"""{%- extends 'index.html.j2' -%}
{% from 'celltags.j2' import celltags %}
{% from 'cell_id_anchor.j2' import cell_id_anchor %}
{% block codecell %}
{%- if not cell.outputs -%}
{%- set no_output_class="jp-mod-noOutputs" -%}
{%- endif -%}
{%- if not resources.global_content_filter.include_input
      or cell.metadata.get("transient", {}).get("remove_source", false) -%}
{%- set no_input_class="jp-mod-noInput" -%}
{%- endif -%}
<div {{ cell_id_anchor(cell) }} class="jp-Cell jp-CodeCell jp-Notebook-cell {{ no_output_class }} {{ no_input_class }} {{ celltags(cell) }}">
{{ super.super() }}
</div>
{%- endblock codecell %}
{%- block html_head_js -%}{%- endblock html_head_js -%}
{%- block jupyter_widgets -%}{%- endblock jupyter_widgets -%}
{%- block html_head_js_mathjax -%}{%- endblock html_head_js_mathjax -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
{%- block extra_css -%}<style type="text/css">{{ resources.forcepos.css }}</style>{%- endblock extra_css -%}
{%- block body_header -%}
{{ super() }}
{{ resources.forcepos.header }}
{%- endblock body_header -%}
{% block data_latex scoped %}
<div class="jp-RenderedLatex jp-OutputArea-output {{ extra_class }}" data-mime-type="text/latex">
<pre class="fp-tex">{{ output.data['text/latex'] | e }}</pre>
</div>
{%- endblock data_latex %}
"""


_TAG = re.compile(r"\\tag\{([^{}]*)\}")


def tex_to_html(tex: str, display: bool = False) -> str:
    """LaTeX math as MathML (rendered by the browser, nothing to load), its TeX kept alongside.

    ``\\tag{13}`` becomes an equation number at the right. If latex2mathml cannot convert the
    input, the TeX source is shown in a code font instead.
    """
    from latex2mathml.converter import convert

    tex = tex.strip()
    tags = _TAG.findall(tex)
    body = _TAG.sub("", tex).strip()
    source = html.escape(tex, quote=True)
    try:
        mathml = convert(body, display="block" if display else "inline")
    except Exception:  # latex2mathml covers most of LaTeX math, not all of it
        cls = "fp-tex fp-tex-display" if display else "fp-tex"
        return f'<code class="{cls}">{html.escape(tex, quote=False)}</code>'
    if not display:
        return f'<span class="fp-math" data-tex="{source}">{mathml}</span>'
    number = f'<span class="fp-eqno">({html.escape(", ".join(tags))})</span>' if tags else ""
    return f'<div class="fp-math fp-math-display" data-tex="{source}">{mathml}{number}</div>'


def _tex_renderer_class():
    from nbconvert.filters.markdown_mistune import IPythonRenderer

    class TexAsMathML(IPythonRenderer):
        """Math as MathML, which Chromium, Firefox and Safari render natively, offline."""

        def inline_math(self, body: str) -> str:
            return tex_to_html(body)

        def block_math(self, body: str) -> str:
            return tex_to_html(body, display=True)

        def latex_environment(self, name: str, body: str) -> str:
            return tex_to_html(f"\\begin{{{name}}}{body}\\end{{{name}}}", display=True)

    return TexAsMathML


def _exporter(with_code: bool):
    from jinja2 import pass_context
    from nbconvert import HTMLExporter
    from nbconvert.filters.markdown_mistune import MarkdownWithMath
    from nbconvert.preprocessors import TagRemovePreprocessor

    renderer_class = _tex_renderer_class()

    class OfflineHTMLExporter(HTMLExporter):
        def markdown2html(self, context, source):
            cell = context.get("cell", {})
            path = context.get("resources", {}).get("metadata", {}).get("path", "")
            renderer = renderer_class(
                escape=False,
                attachments=cell.get("attachments", {}),
                embed_images=self.embed_images,
                path=path,
                anchor_link_text=self.anchor_link_text,
                exclude_anchor_links=self.exclude_anchor_links,
                **self.lexer_options,
            )
            return MarkdownWithMath(renderer=renderer).render(source)

    # markdown2html is a Jinja context filter in nbconvert: keep that marking on the override
    OfflineHTMLExporter.markdown2html = pass_context(OfflineHTMLExporter.markdown2html)

    exporter = OfflineHTMLExporter(template_name="lab", embed_images=True)
    exporter.raw_template = _TEMPLATE
    exporter.exclude_input_prompt = not with_code
    exporter.exclude_output_prompt = not with_code
    tags = TagRemovePreprocessor(
        remove_cell_tags={"remove-cell"},
        remove_input_tags={"remove-input"},
        remove_all_outputs_tags={"remove-output"},
    )
    exporter.register_preprocessor(tags, enabled=True)
    return exporter


def _header(title: str, summary: str, error: ReportError | None, with_code: bool) -> str:
    from . import __version__

    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    code = (
        "code shown"
        if with_code
        else "code hidden (run <code>python -m forcepos report --with-code</code> to show it)"
    )
    failed = ""
    if error is not None:
        failed = f'<p class="fp-failed">FAILED: {html.escape(error.describe())}</p>'
    return (
        '<header class="fp-header">'
        '<p class="fp-meta"><a href="index.html">&larr; all notebooks</a></p>'
        f"<h1>{html.escape(title)}</h1>"
        f'<p class="fp-summary">{html.escape(summary)}</p>{failed}'
        f'<p class="fp-meta">Executed {now} with forcepos {html.escape(__version__)}, '
        f"Python {sys.version.split()[0]}; {code}. This page loads nothing from the network; "
        "math is MathML, rendered by the browser.</p>"
        "</header>"
    )


def export_html(
    nb,
    *,
    name: str,
    snapshots: dict[str, str] | None = None,
    with_code: bool = False,
    summary: str = "",
    error: ReportError | None = None,
    notebook_hint: str | None = None,
    path: Path | str = ".",
) -> str:
    """One self-contained HTML page for the executed notebook ``nb`` (which is left unchanged).

    Without ``with_code`` the code cells' source is left out, each cell marked as
    TagRemovePreprocessor marks a ``remove-input`` cell; the cell at ``error.cell_index`` keeps
    its source (even if tagged ``remove-input``), so a failed notebook's page shows the code that
    failed above its traceback.
    """
    nb = copy.deepcopy(nb)
    failed_at = error.cell_index if error is not None else None
    for index, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        if index == failed_at:
            tags = cell.metadata.get("tags", [])
            if "remove-input" in tags:
                cell.metadata["tags"] = [t for t in tags if t != "remove-input"]
        elif not with_code:
            cell.metadata["transient"] = {"remove_source": True}
    _staticize_widgets(nb, snapshots or {}, notebook_hint or f"jupyter lab {name}")
    exporter = _exporter(with_code)
    title = name.removesuffix(".ipynb")
    resources = {
        "metadata": {"name": title, "path": str(path)},
        "forcepos": {"css": _CSS, "header": _header(name, summary, error, with_code)},
    }
    body, _ = exporter.from_notebook_node(nb, resources=resources)
    return body


# ----------------------------------------------------------------------------- offline check
_RESOURCE_ATTRS = {
    "script": ("src",),
    "link": ("href",),
    "img": ("src", "srcset"),
    "iframe": ("src",),
    "frame": ("src",),
    "embed": ("src",),
    "object": ("data",),
    "video": ("src", "poster"),
    "audio": ("src",),
    "source": ("src", "srcset"),
    "track": ("src",),
    "input": ("src",),
    "image": ("href", "xlink:href"),
    "use": ("href", "xlink:href"),
}
_CSS_URL = re.compile(r"""url\(\s*(['"]?)(.*?)\1\s*\)""", re.I)
_CSS_IMPORT = re.compile(r"""@import\s+(?:url\()?\s*['"]?([^'")\s;]+)""", re.I)


def _is_local(ref: str) -> bool:
    ref = ref.strip()
    return ref.startswith(("data:", "#")) or ref == ""


def remote_resources(page: str) -> list[str]:
    """Every resource the page would load that is not inline: ``tag attr=value`` strings.

    Resources are what a browser fetches by itself: ``<script src>``, ``<link href>``,
    ``<img src>`` and the other embedding tags, CSS ``@import`` and ``url(...)`` in ``<style>``
    blocks and ``style`` attributes. Anything but a ``data:`` URI or an in-page ``#ref`` counts
    (a relative file path would break the page once copied elsewhere). Plain ``<a href>`` links
    are not resources.
    """
    from bs4 import BeautifulSoup

    soup = BeautifulSoup(page, "html.parser")
    found = []
    for tag in soup.find_all(list(_RESOURCE_ATTRS)):
        for attr in _RESOURCE_ATTRS[tag.name]:
            value = tag.get(attr)
            if value is None:
                continue
            refs = (
                [v.split()[0] for v in value.split(",") if v.strip()]
                if "srcset" in attr
                else [value]
            )
            for ref in refs:
                if not _is_local(ref):
                    found.append(f"<{tag.name} {attr}={ref[:100]!r}>")
    css = [s.get_text() for s in soup.find_all("style")]
    css += [t["style"] for t in soup.find_all(style=True)]
    for text in css:
        imported = set()
        for m in _CSS_IMPORT.finditer(text):
            if not _is_local(m.group(1)):
                imported.add(m.group(1))
                found.append(f"@import {m.group(1)[:100]!r}")
        for m in _CSS_URL.finditer(text):
            if not _is_local(m.group(2)) and m.group(2) not in imported:
                found.append(f"url({m.group(2)[:100]!r})")
    return found


# ----------------------------------------------------------------------------- index
_INDEX_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1000px; margin: 2em auto; padding: 0 1em;
  color: #222; }
h1 { font-size: 1.5em; }
table { border-collapse: collapse; width: 100%; }
th, td { text-align: left; vertical-align: top; padding: 0.45em 0.7em; border-bottom: 1px solid #ddd; }
th { background: #f3f3f3; }
td.fp-time { white-space: nowrap; }
td.fp-status-ok { color: #070; }
td.fp-status-failed { color: #a00; font-weight: 600; }
.fp-meta { color: #666; font-size: 0.9em; }
.fp-failed { color: #a00; }
"""


def _index_html(results: list[NotebookResult], with_code: bool) -> str:
    from . import __version__

    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    rows = []
    for r in results:
        link = (
            f'<a href="{html.escape(r.page.name)}">{html.escape(r.name)}</a>'
            if r.page
            else html.escape(r.name)
        )
        status = "ok" if r.ok else "FAILED"
        summary = html.escape(r.summary)
        if r.error is not None:
            summary += f'<br><span class="fp-failed">{html.escape(r.error.describe())}</span>'
        rows.append(
            f'<tr class="fp-notebook"><td>{link}</td><td class="fp-summary">{summary}</td>'
            f'<td class="fp-status-{status.lower()}">{status}</td><td class="fp-time">{r.seconds:.1f} s</td></tr>'
        )
    code = "with code" if with_code else "code hidden"
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1.0">\n'
        f"<title>forcepos report</title>\n<style>{_INDEX_CSS}</style>\n</head>\n<body>\n"
        "<h1>forcepos: combined position/force control of a one-dimensional manipulator</h1>\n"
        '<p class="fp-meta">Offline report: every notebook executed top to bottom in a fresh '
        f"kernel, {now}, forcepos {html.escape(__version__)}, Python {sys.version.split()[0]}, "
        f"{code}. The pages load nothing from the network; the live explorers appear as static "
        "snapshots (their sliders need JupyterLab).</p>\n"
        "<table>\n<thead><tr><th>notebook</th><th>summary</th><th>status</th><th>time</th></tr>"
        "</thead>\n<tbody>\n" + "\n".join(rows) + "\n</tbody>\n</table>\n</body>\n</html>\n"
    )


# ----------------------------------------------------------------------------- driver
def _print(*args, **kwargs):
    print(*args, **kwargs, flush=True)


def each_with_progress(
    paths: list[Path],
    work: Callable[[Path], tuple],
    *,
    done: str = "ok",
    progress: Callable[..., None] | None = _print,
) -> list[tuple]:
    """``work(path)`` for each of ``paths``, returning ``(value, ReportError or None)``, each
    with a progress line ``[i/n] name ... ok (3.1 s)`` (``done`` instead of ``ok``; ``FAILED``
    and an indented ``error:`` line on failure) through ``progress`` (called like ``print``,
    ``None`` for silence). Returns ``[(value, error, seconds)]`` in order."""
    say = progress or (lambda *a, **k: None)
    outcomes = []
    for i, path in enumerate(paths, 1):
        say(f"[{i}/{len(paths)}] {path.name} ... ", end="")
        t0 = time.perf_counter()
        value, error = work(path)
        seconds = time.perf_counter() - t0
        say(f"{done if error is None else 'FAILED'} ({seconds:.1f} s)")
        if error is not None:
            say(f"  error: {error.describe()}")
        outcomes.append((value, error, seconds))
    return outcomes


def build_report(
    notebooks: Path | str | Iterable[Path | str] = "notebooks",
    out: Path | str = "reports",
    *,
    with_code: bool = False,
    timeout: float | None = 600,
    progress: Callable[..., None] | None = _print,
) -> list[NotebookResult]:
    """Execute the notebooks and write ``out/<name>.html`` for each and ``out/index.html``.

    Parameters
    ----------
    notebooks : directory or iterable of notebook paths
        A directory is searched for ``[0-9]*.ipynb`` (sorted by name).
    out : directory
        Created if missing; existing pages of the same names are replaced.
    with_code : bool
        Show the code cells (hidden by default).
    timeout : float or None
        Per-cell time limit in seconds.
    progress : callable or None
        Called like ``print`` with ``[i/n] name ... ok (3.1 s)`` lines (``end=""`` then the
        outcome); ``None`` for silence.

    Returns one :class:`NotebookResult` per notebook; a failed notebook still gets a page (its
    outputs up to the failing cell, the cell's code and error shown) and is marked in the index.
    Raises ``FileNotFoundError`` when there is no notebook to run.
    """
    if isinstance(notebooks, str | Path):
        directory = Path(notebooks)
        if not directory.is_dir():
            raise FileNotFoundError(f"notebooks directory {str(directory)!r} does not exist")
        paths = find_notebooks(directory)
        if not paths:
            raise FileNotFoundError(
                f"no notebooks matching {NOTEBOOK_GLOB!r} in {str(directory)!r}"
            )
    else:
        paths = [Path(p) for p in notebooks]
        if not paths:
            raise FileNotFoundError("no notebooks given")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    def build_page(path: Path):
        nb, snapshots, error = execute_notebook(path, timeout=timeout)
        summary = find_summary(nb) or NO_SUMMARY
        page = out / (path.stem + ".html")
        try:
            text = export_html(
                nb,
                name=path.name,
                snapshots=snapshots,
                with_code=with_code,
                summary=summary,
                error=error,
                notebook_hint=_hint(path),
                path=path.parent,
            )
            remote = remote_resources(text)
            if remote:
                raise ValueError(
                    "the page would load resources that are not embedded: " + ", ".join(remote[:5])
                )
            page.write_text(text, encoding="utf-8")
        except Exception as exc:
            if error is None:
                error = ReportError(path.name, f"export failed: {type(exc).__name__}: {exc}")
            page = None
        return (page, summary), error

    outcomes = each_with_progress(paths, build_page, progress=progress)
    results = [
        NotebookResult(path.name, path, page, summary, seconds, error)
        for path, ((page, summary), error, seconds) in zip(paths, outcomes)
    ]
    (out / "index.html").write_text(_index_html(results, with_code), encoding="utf-8")
    return results


def _hint(path: Path) -> str:
    try:
        shown = path.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        shown = path
    return f"jupyter lab {shown}"


# ----------------------------------------------------------------------------- CLI
def parse_seconds(text: str, *, zero_means_none: bool = False) -> float | None:
    """An argparse ``type``: a finite number of seconds > 0. With ``zero_means_none``, 0 or less
    (or ``inf``) means no limit: ``None``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if zero_means_none and (value <= 0 or value == float("inf")):
        return None
    if not 0 < value < float("inf"):  # NaN too
        none = " (or 0 for no limit)" if zero_means_none else ""
        raise argparse.ArgumentTypeError(f"must be a finite number > 0{none}, got {text!r}")
    return value


def _timeout(text: str) -> float | None:
    return parse_seconds(text, zero_means_none=True)


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``report`` options to ``parser`` (the ``report`` subcommand's parser)."""
    if parser.description is None:
        parser.description = (
            "Execute every notebook [0-9]*.ipynb of the --notebooks directory (sorted by name) "
            "top to bottom in a fresh Python kernel of this environment and write an offline "
            "HTML report into the --out directory: one self-contained page per notebook "
            "(figures embedded as data: URIs, no scripts, styles or fonts from the network, "
            "math as MathML, live widgets as a static snapshot of their final state "
            "with a note that the sliders need JupyterLab) and index.html linking them with a "
            "one-line summary each. A notebook's summary is the first output line starting "
            "with 'Summary:', else the first Markdown paragraph starting with 'Summary:', else "
            "the first paragraph of a Markdown cell tagged 'summary'. Cell tags: remove-cell, "
            "remove-input, remove-output (left out of the page), raises-exception (an error "
            "there is expected), skip-execution (not run). Exit status: 0 if every notebook "
            "ran, 1 if one failed (the notebook, the cell and the error are printed, the other "
            "notebooks still run and the failed one still gets a page), 2 on a usage error "
            "such as no notebooks found."
        )
    if parser.epilog is None:
        parser.epilog = (
            "Examples: python -m forcepos report; "
            "python -m forcepos report --with-code --out /tmp/report"
        )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("reports"),
        metavar="DIR",
        help="directory for index.html and the pages, created if missing (default: reports/)",
    )
    parser.add_argument(
        "--with-code",
        action="store_true",
        help="show the code cells in the pages (default: hidden, outputs and Markdown only)",
    )
    parser.add_argument(
        "--notebooks",
        type=Path,
        default=Path("notebooks"),
        metavar="DIR",
        help="directory holding the notebooks [0-9]*.ipynb (default: notebooks/)",
    )
    parser.add_argument(
        "--timeout",
        type=_timeout,
        default=600.0,
        metavar="SECONDS",
        help="time limit per cell; 0 for none (default: 600)",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Build the report described by parsed ``args``; returns the exit status."""
    t0 = time.perf_counter()
    try:
        results = build_report(
            args.notebooks, args.out, with_code=args.with_code, timeout=args.timeout
        )
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    failed = [r for r in results if not r.ok]
    total = time.perf_counter() - t0
    index = Path(args.out) / "index.html"
    if failed:
        for r in failed:
            print(f"error: {r.error.describe()}", file=sys.stderr)
        print(
            f"{len(failed)} of {len(results)} notebooks failed ({total:.1f} s); report: {index}",
            file=sys.stderr,
        )
        return 1
    print(f"{len(results)} notebooks ok ({total:.1f} s); report: {index}")
    return 0


def main(argv=None) -> int:
    """``python -m forcepos.report`` (the same as ``python -m forcepos report``)."""
    parser = argparse.ArgumentParser(prog="python -m forcepos report")
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
