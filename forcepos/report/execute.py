"""The kernel runner: a notebook executed top to bottom in a fresh kernel of this Python."""

from __future__ import annotations

import ast
import json
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .notebooks import WIDGET_VIEW, NotebookReadError, read_notebook

__all__ = [
    "ReportError",
    "NotebookResult",
    "not_run",
    "execute_notebook",
    "saved_notebook",
    "save_executed",
]


@dataclass
class ReportError:
    """Why one notebook failed: where (cell index, 0-based into the notebook's cells) and what.

    Attributes
    ----------
    notebook : str
        The notebook's file name.
    message : str
        What went wrong, e.g. ``ZeroDivisionError: division by zero``.
    cell_index : int or None
        The failing cell, 0-based; ``None`` when no cell was to blame (the kernel did not start).
    cell_first_line : str or None
        The failing cell's first non-blank line, at most 120 characters.
    """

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
    """One notebook of the report.

    Attributes
    ----------
    name : str
        The notebook's file name.
    source : Path
        The notebook file.
    page : Path or None
        Its page, or ``None`` when none could be written.
    summary : str
        Its one-line summary (:func:`forcepos.report.find_summary`); empty if it was not run.
    seconds : float
        Wall time of its execution and export.
    error : ReportError or None
        Why it failed, or ``None``.
    """

    name: str
    source: Path
    page: Path | None
    summary: str
    seconds: float
    error: ReportError | None = None

    @property
    def ok(self) -> bool:
        """Whether the notebook ran to the end and its page was written."""
        return self.error is None


def not_run(exc: NotebookReadError) -> ReportError:
    """The error of a notebook that was not run because its file is not a readable notebook.

    Parameters
    ----------
    exc : NotebookReadError
        What :func:`forcepos.report.read_notebook` raised.

    Returns
    -------
    ReportError
        Named by the file's name, with the message ``not run: <reason>``.
    """
    return ReportError(exc.path.name, f"not run: {exc.reason}")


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
        timeout=None if timeout is None else math.ceil(timeout),  # an Integer trait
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

    Parameters
    ----------
    path : path
        The notebook file.
    timeout : float or None
        Per-cell time limit in seconds, rounded up to whole seconds (nbclient counts in whole
        seconds); ``None`` for none.
    widgets : bool
        Record the widget state (``nb.metadata.widgets``), the cells' execution timestamps and
        the canvas snapshots. ``False`` for saving the notebook, where they would be thrown away.

    Returns
    -------
    nb : nbformat.NotebookNode
        The executed notebook, outputs filled in up to a failing cell.
    snapshots : dict of str to str
        The PNG (base64) of every ipympl canvas, by widget model id; empty with
        ``widgets=False``.
    error : ReportError or None
        Why the run failed, or ``None``.

    Raises
    ------
    NotebookReadError
        When ``path`` is not a readable notebook (nothing is run).
    """
    from jupyter_core.utils import run_sync  # nbclient's: also from inside a running event loop
    from nbclient.exceptions import DeadKernelError

    path = Path(path)
    nb = read_notebook(path)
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


def saved_notebook(path: Path | str):
    """The notebook at ``path`` with the outputs saved in it, as :func:`execute_notebook` returns
    an executed one, without running it (no kernel starts).

    The saved outputs are those of the last ``python -m forcepos execute`` (which nbval, under
    ``python -m pytest``, checks against a fresh run). A notebook saved so keeps no widget
    state: a live widget is the text saved with it, and there are no canvas snapshots.

    Parameters
    ----------
    path : path
        The notebook file.

    Returns
    -------
    nb : nbformat.NotebookNode
        The notebook as saved.
    snapshots : dict of str to str
        Empty: a saved notebook has no canvas snapshots.
    error : ReportError or None
        The first code cell (not tagged ``skip-execution``) that was never run (no execution
        count and no output: the notebook was saved unexecuted), or that holds a saved error
        while not tagged ``raises-exception``; ``None`` when every cell has its outputs.

    Raises
    ------
    NotebookReadError
        When ``path`` is not a readable notebook.
    """
    path = Path(path)
    nb = read_notebook(path)
    for index, cell in enumerate(nb.cells):
        tags = cell.metadata.get("tags", [])
        if cell.cell_type != "code" or "skip-execution" in tags or not cell.source.strip():
            continue
        message = None
        errors = [o for o in cell.get("outputs", ()) if o.get("output_type") == "error"]
        if cell.get("execution_count") is None and not cell.get("outputs"):
            message = (
                "not executed: this code cell has no saved outputs "
                f"(save them with: python -m forcepos execute {path})"
            )
        elif errors and "raises-exception" not in tags:
            message = f"{errors[0].get('ename', 'Error')}: {errors[0].get('evalue', '')} (saved)"
        if message is not None:
            return nb, {}, ReportError(path.name, message, index, _first_line(cell.source))
    return nb, {}, None


def save_executed(path: Path | str, *, timeout: float | None = 600) -> ReportError | None:
    """Execute the notebook at ``path`` in a fresh kernel and save it in place with its outputs.

    What nbval compares later is what this run printed. Machine-specific noise is neither
    recorded nor saved: the widget state and the widget views that would need it (model ids,
    canvas snapshots), and the cells' execution timestamps (also those an earlier run left in
    the file).

    Parameters
    ----------
    path : path
        The notebook file, overwritten.
    timeout : float or None
        Per-cell time limit in seconds, rounded up to whole seconds; ``None`` for none.

    Returns
    -------
    ReportError or None
        The error if the file is not a readable notebook or a cell failed (the file is then
        left unchanged), else ``None``.
    """
    import nbformat

    path = Path(path)
    try:
        nb, _, error = execute_notebook(path, timeout=timeout, widgets=False)
    except NotebookReadError as exc:
        return not_run(exc)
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
