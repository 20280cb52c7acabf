"""The report's HTML: one self-contained page per executed notebook, and the index page."""

from __future__ import annotations

import copy
import datetime as _dt
import html
import sys
from collections.abc import Sequence
from pathlib import Path

from .. import __version__
from .api import API_NAME, ApiResult
from .execute import NotebookResult, ReportError
from .mathml import tex_renderer_class
from .notebooks import index_order
from .templates_text import template
from .widgets_static import staticize_widgets

__all__ = ["export_html", "index_html"]


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def _exporter(with_code: bool):
    from jinja2 import pass_context
    from nbconvert import HTMLExporter
    from nbconvert.filters.markdown_mistune import MarkdownWithMath
    from nbconvert.preprocessors import TagRemovePreprocessor

    renderer_class = tex_renderer_class()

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
    exporter.raw_template = template("page.html.j2")
    exporter.exclude_input_prompt = not with_code
    exporter.exclude_output_prompt = not with_code
    tags = TagRemovePreprocessor(
        remove_cell_tags={"remove-cell"},
        remove_input_tags={"remove-input"},
        remove_all_outputs_tags={"remove-output"},
    )
    exporter.register_preprocessor(tags, enabled=True)
    return exporter


#: How the pages' outputs were obtained, by ``executed`` (see :func:`export_html`).
_HOW_RUN = {
    False: "Executed {now}",
    True: '<span class="fp-saved">Outputs as saved in the notebook (not executed for this '
    "page; exported {now}; live widgets appear as their saved text)</span>",
}


def _header(
    title: str, summary: str, error: ReportError | None, with_code: bool, executed: bool = False
) -> str:
    now = _now()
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
        f'<p class="fp-meta">{_HOW_RUN[executed].format(now=now)} with forcepos {html.escape(__version__)}, '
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
    executed: bool = False,
) -> str:
    """One self-contained HTML page for the executed notebook ``nb`` (which is left unchanged).

    Without ``with_code`` the code cells' source is left out, each cell marked as
    TagRemovePreprocessor marks a ``remove-input`` cell; the cell at ``error.cell_index`` keeps
    its source (even if tagged ``remove-input``), so a failed notebook's page shows the code that
    failed above its traceback.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        The executed notebook, with its widget state if it has widgets.
    name : str
        The notebook's file name; the page's title is its stem.
    snapshots : dict of str to str, optional
        The PNG (base64) of each ipympl canvas by widget model id, drawn at the end of the run.
    with_code : bool
        Show the code cells' source and prompts.
    summary : str
        The one-line summary shown in the page's header.
    error : ReportError or None
        Why the notebook failed, shown in the header; its cell keeps its code.
    notebook_hint : str or None
        How to open the notebook live, shown above each widget snapshot (default
        ``jupyter lab <name>``).
    path : path
        The notebook's directory, where Markdown images by relative path are looked up.
    executed : bool
        ``nb`` holds the outputs saved in the file, not those of a run for this page: the
        header says so.

    Returns
    -------
    str
        The page: HTML with every figure embedded, no scripts, math as MathML.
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
    staticize_widgets(nb, snapshots or {}, notebook_hint or f"jupyter lab {name}")
    exporter = _exporter(with_code)
    title = name.removesuffix(".ipynb")
    resources = {
        "metadata": {"name": title, "path": str(path)},
        "forcepos": {
            "css": template("page.css"),
            "header": _header(name, summary, error, with_code, executed),
        },
    }
    body, _ = exporter.from_notebook_node(nb, resources=resources)
    return body


def _index_row(link: str, summary: str, status: str, time: str) -> str:
    return (
        f'<tr class="fp-notebook"><td>{link}</td><td class="fp-summary">{summary}</td>'
        f'<td class="fp-status-{status.lower()}">{status}</td><td class="fp-time">{time}</td></tr>'
    )


def _api_line(api: ApiResult | None) -> str:
    """The index's line about the API reference: its link, or why there is none."""
    if api is None:
        return ""
    if api.page is None:
        return f'<p class="fp-api fp-failed">{API_NAME}: FAILED: {html.escape(api.error.message)}</p>\n'
    link = f"{api.page.parent.name}/{api.page.name}"
    failed = ""
    if api.error is not None:
        failed = f' <span class="fp-failed">FAILED: {html.escape(api.error.message)}</span>'
    return (
        f'<p class="fp-api"><a class="fp-api" href="{html.escape(link)}">{API_NAME}</a>: the '
        f"docstrings of forcepos, one page per public module ({len(api.modules)} modules, "
        f"{api.seconds:.1f} s).{failed}</p>\n"
    )


_INDEX_HOW_RUN = {
    False: "every notebook executed top to bottom in a fresh kernel",
    True: '<span class="fp-saved">every notebook exported with the outputs saved in it, '
    "not executed (python -m forcepos report --executed)</span>",
}
_INDEX_WIDGETS = {False: "static snapshots", True: "the text saved with them"}


def index_html(
    results: list[NotebookResult],
    with_code: bool,
    *,
    pending: Sequence[str] = (),
    api: ApiResult | None = None,
    executed: bool = False,
) -> str:
    """The index page: one row per notebook with its link, summary, status and time.

    Parameters
    ----------
    results : list of NotebookResult
        The notebooks done, in order (the findings page is listed first, see
        :func:`forcepos.report.notebooks.index_order`); a notebook without a page is named
        without a link.
    with_code : bool
        Whether the pages show the code (said in the page's header line).
    pending : sequence of str
        The names of the notebooks not done yet. If there are any, the page says that the
        report is incomplete, and lists them as pending.
    api : ApiResult or None
        The API reference, linked above the table (or why it failed); ``None``: not mentioned.
    executed : bool
        The pages hold the outputs saved in the notebooks (``build_report(executed=True)``),
        not those of a run: said in the page's header line.

    Returns
    -------
    str
        The page, self-contained like the notebooks' pages.
    """
    now = _now()
    rows = []
    results = [results[i] for i in index_order([r.name for r in results])]  # findings first
    pending = [pending[i] for i in index_order(list(pending))]
    for r in results:
        link = (
            f'<a href="{html.escape(r.page.name)}">{html.escape(r.name)}</a>'
            if r.page
            else html.escape(r.name)
        )
        summary = html.escape(r.summary)
        if r.error is not None:
            failed = f'<span class="fp-failed">{html.escape(r.error.describe())}</span>'
            summary = f"{summary}<br>{failed}" if summary else failed
        rows.append(_index_row(link, summary, "ok" if r.ok else "FAILED", f"{r.seconds:.1f} s"))
    rows += [_index_row(html.escape(name), "not run yet", "PENDING", "") for name in pending]
    code = "with code" if with_code else "code hidden"
    incomplete = ""
    if pending:
        incomplete = (
            f'<p class="fp-failed">This report is incomplete: {len(pending)} of its '
            f"{len(results) + len(pending)} notebooks have not run yet (the run that started "
            f"{now} is still going, or it was interrupted).</p>\n"
        )
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1.0">\n'
        f"<title>forcepos report</title>\n<style>\n{template('index.css')}</style>\n</head>\n<body>\n"
        "<h1>forcepos: combined position/force control of a one-dimensional manipulator</h1>\n"
        f'<p class="fp-meta">Offline report: {_INDEX_HOW_RUN[executed]}, {now}, forcepos '
        f"{html.escape(__version__)}, Python {sys.version.split()[0]}, {code}. The pages load "
        f"nothing from the network; the live explorers appear as {_INDEX_WIDGETS[executed]} "
        "(their sliders need JupyterLab).</p>\n"
        + incomplete
        + _api_line(api)
        + "<table>\n<thead><tr><th>notebook</th><th>summary</th><th>status</th><th>time</th></tr>"
        "</thead>\n<tbody>\n" + "\n".join(rows) + "\n</tbody>\n</table>\n</body>\n</html>\n"
    )
