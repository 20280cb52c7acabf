"""Offline HTML report: ``python -m forcepos report [--out reports/] [--with-code] [--no-api] [--executed] [--notebooks DIR]``.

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

With ``--executed`` (``build_report(executed=True)``) no notebook runs: each page shows the
outputs saved in the notebook by ``python -m forcepos execute`` (which ``python -m pytest``
checks against a fresh run under nbval), a live widget as the text saved with it (a saved
notebook keeps no widget state, hence no snapshot), and the pages and the index say so. A
notebook with a code cell that was never run, or with a saved error outside a
``raises-exception`` cell, fails (:func:`saved_notebook`).

Every page is checked before it is written: a ``<script src>``, ``<link href>``, ``<img src>``
(or other embedded resource), CSS ``@import`` or ``url(...)`` that is not a ``data:`` URI or an
in-page reference makes that notebook fail.

Failures
--------
One notebook failing never stops the others. A notebook whose cell fails gets a page (its
outputs up to that cell, the cell's code and error); a file that is not a readable notebook
(empty, not JSON or cut short, JSON that is not a notebook, a notebook that does not validate)
is not run, gets no page, and is named in the index with the reason. ``index.html`` is rewritten
before the first notebook runs, saying the report is incomplete, and again at the end, so an
index of an earlier run is never left looking current. On the command line, options that cannot
work (an ``--out`` that is a file or cannot be created or written, ``""``, a ``--timeout`` that is
not a number) are refused before any notebook runs.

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

API reference
-------------
Before the notebooks run, :func:`build_api` writes ``DIR/api/``: one page per public module of
forcepos (:func:`public_modules`: no ``_`` in the dotted name), rendered from its docstrings by
pdoc (numpy docstring format; no math, mermaid or search scripts, no source), each page
self-contained and checked like the notebooks' pages, and ``api/index.html`` listing them by
layer; the report's index links it. A module that cannot be imported or rendered is named
there with the reason, like a failing notebook, and the others still get their pages.
``--no-api`` leaves it out.

The command line is :func:`add_arguments` + :func:`run`; :func:`build_report` does the work.

Modules, one job each: :mod:`.notebooks` (finding the notebooks, nbformat names),
:mod:`.execute` (the kernel runner), :mod:`.summary` (the summary convention),
:mod:`.widgets_static` (widget snapshots), :mod:`.mathml` (TeX to MathML), :mod:`.html` (the
pages and the index; page template and CSS in ``templates/``), :mod:`.api` (the API
reference), :mod:`.offline` (the offline check), :mod:`.build` (the driver and its progress loop), :mod:`.cli` (the command line).
"""

from .api import API_DIRECTORY, ApiResult, build_api, public_modules
from .build import ReportResults, build_report, each_with_progress
from .cli import (
    add_arguments,
    check_writable,
    main,
    notebook_directory,
    notebook_file,
    output_directory,
    parse_seconds,
    run,
    writable_notebook_file,
)
from .execute import NotebookResult, ReportError, execute_notebook, save_executed, saved_notebook
from .html import export_html
from .mathml import tex_to_html
from .notebooks import (
    NOTEBOOK_GLOB,
    WIDGET_STATE,
    WIDGET_VIEW,
    NotebookReadError,
    find_notebooks,
    read_notebook,
    require_notebooks,
)
from .offline import remote_resources
from .summary import NO_SUMMARY, SUMMARY_PREFIX, SUMMARY_TAG, find_summary
from .widgets_static import WIDGET_NOTE_CLASS

__all__ = [
    "NotebookResult",
    "ReportResults",
    "ApiResult",
    "ReportError",
    "NotebookReadError",
    "add_arguments",
    "run",
    "main",
    "build_report",
    "build_api",
    "public_modules",
    "API_DIRECTORY",
    "each_with_progress",
    "find_notebooks",
    "require_notebooks",
    "read_notebook",
    "execute_notebook",
    "export_html",
    "find_summary",
    "remote_resources",
    "save_executed",
    "saved_notebook",
    "parse_seconds",
    "output_directory",
    "notebook_directory",
    "notebook_file",
    "writable_notebook_file",
    "check_writable",
    "tex_to_html",
    "NOTEBOOK_GLOB",
    "SUMMARY_PREFIX",
    "SUMMARY_TAG",
    "NO_SUMMARY",
    "WIDGET_VIEW",
    "WIDGET_STATE",
    "WIDGET_NOTE_CLASS",
]
