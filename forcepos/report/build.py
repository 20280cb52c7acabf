"""The report's driver: every notebook executed, exported and checked, then the index."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path

from .api import API_NAME, ApiResult, build_api
from .execute import NotebookResult, ReportError, execute_notebook, not_run, saved_notebook
from .html import export_html, index_html
from .notebooks import NotebookReadError, require_notebooks
from .offline import remote_resources
from .summary import NO_SUMMARY, find_summary

__all__ = ["NotebookResult", "ReportResults", "build_report", "each_with_progress"]


class ReportResults(list):
    """The notebooks' :class:`NotebookResult` in order, and the API reference's outcome.

    Parameters
    ----------
    results : iterable of NotebookResult
        One per notebook, in the index's order.
    api : ApiResult or None
        The API reference's outcome, ``None`` when it was not asked for.

    Attributes
    ----------
    api : ApiResult or None
        The API reference (:func:`forcepos.report.api.build_api`), ``None`` when not asked for.
    """

    def __init__(self, results=(), api: ApiResult | None = None):
        super().__init__(results)
        self.api = api


def _print(*args, **kwargs):
    print(*args, **kwargs, flush=True)


def each_with_progress(
    paths: list[Path],
    work: Callable[[Path], tuple],
    *,
    done: str = "ok",
    progress: Callable[..., None] | None = _print,
) -> list[tuple]:
    """``work(path)`` for each of ``paths``, each with a progress line.

    Parameters
    ----------
    paths : list of Path
        The notebooks.
    work : callable
        ``work(path)`` returns ``(value, ReportError or None)``.
    done : str
        The word for success in the progress line ``[i/n] name ... ok (3.1 s)``; ``FAILED``
        and an indented ``error:`` line on failure.
    progress : callable or None
        Called like ``print`` (``end=""`` then the outcome); ``None`` for silence.

    Returns
    -------
    list of tuple
        ``(value, error, seconds)`` per path, in order.
    """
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
    api: bool = True,
    executed: bool = False,
    progress: Callable[..., None] | None = _print,
) -> ReportResults:
    """Execute the notebooks and write ``out/<name>.html`` for each, ``out/api/`` and ``out/index.html``.

    Parameters
    ----------
    notebooks : directory or iterable of notebook paths
        A directory is searched for ``[0-9]*.ipynb`` (sorted by name).
    out : directory
        Created if missing. Its ``index.html`` is rewritten before the first notebook runs,
        saying the report is incomplete, and again at the end. Existing pages of the same
        names are replaced; that of a notebook which gets no page this time is removed.
    with_code : bool
        Show the code cells (hidden by default).
    timeout : float or None
        Per-cell time limit in seconds, rounded up to whole seconds; ``None`` for none.
    api : bool
        Write the API reference into ``out/api/`` first (:func:`forcepos.report.api.build_api`),
        linked from the index; a module that cannot be documented is named there and in the
        result's ``api.error``, and the notebooks still run.
    executed : bool
        Export the outputs saved in the notebooks instead of executing them
        (:func:`forcepos.report.execute.saved_notebook`: no kernel starts, ``timeout`` is not
        used, live widgets appear as their saved text); a notebook with a code cell that was
        never run, or with a saved error, fails. The pages and the index say so.
    progress : callable or None
        Called like ``print`` with ``[i/n] name ... ok (3.1 s)`` lines (``end=""`` then the
        outcome); ``None`` for silence.

    Returns
    -------
    ReportResults
        A list of :class:`NotebookResult`, one per notebook, with the API reference's outcome in
        ``.api`` (``None`` without ``api``); a failed notebook still gets a page (its outputs up to the failing
        cell, the cell's code and error shown) and is marked in the index. A file that is not a
        readable notebook is not run, gets no page, and is marked in the index with the reason
        (:class:`NotebookReadError`); the notebooks after it still run.

    Raises
    ------
    FileNotFoundError
        When there is no notebook to run (nothing is written).
    OSError
        When ``out`` cannot be created or written, before any notebook runs (or, if it stops
        being writable during the run, when the index is written at the end).
    """
    if isinstance(notebooks, str | Path):
        paths = require_notebooks(notebooks)
    else:
        paths = [Path(p) for p in notebooks]
        if not paths:
            raise FileNotFoundError("no notebooks given")
    out = Path(out)
    # Before any notebook runs: out is writable, and no index of an earlier run is left
    # looking current if this one stops half-way.
    _write_index(
        out,
        index_html([], with_code, pending=[p.name for p in paths], executed=executed),
        mkdir=True,
    )
    api_result = _build_api(out, progress) if api else None

    def build_page(path: Path):
        page = out / (path.stem + ".html")
        try:
            if executed:
                nb, snapshots, error = saved_notebook(path)
            else:
                nb, snapshots, error = execute_notebook(path, timeout=timeout)
        except NotebookReadError as exc:
            _remove_stale(page)
            return (None, ""), not_run(exc)
        summary = find_summary(nb) or NO_SUMMARY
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
                executed=executed,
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
            _remove_stale(page)
            page = None
        return (page, summary), error

    outcomes = each_with_progress(paths, build_page, progress=progress)
    results = ReportResults(
        (
            NotebookResult(path.name, path, page, summary, seconds, error)
            for path, ((page, summary), error, seconds) in zip(paths, outcomes)
        ),
        api=api_result,
    )
    _write_index(out, index_html(results, with_code, api=api_result, executed=executed))
    return results


def _build_api(out: Path, progress: Callable[..., None] | None) -> ApiResult:
    """:func:`build_api` with a progress line like a notebook's: ``[api] API reference ... ok``."""
    say = progress or (lambda *a, **k: None)
    say(f"[api] {API_NAME} ... ", end="")
    result = build_api(out)
    outcome = "ok" if result.ok else "FAILED"
    say(f"{outcome} ({result.seconds:.1f} s, {len(result.modules)} modules)")
    if result.error is not None:
        say(f"  error: {result.error.describe()}")
    return result


def _write_index(out: Path, text: str, *, mkdir: bool = False) -> None:
    try:
        if mkdir:
            out.mkdir(parents=True, exist_ok=True)
        (out / "index.html").write_text(text, encoding="utf-8")
    except OSError as exc:
        raise OSError(f"cannot write the report into {str(out)!r}: {exc.strerror or exc}") from exc


def _remove_stale(page: Path) -> None:
    """Remove an earlier run's page of a notebook that gets none this time."""
    try:
        page.unlink(missing_ok=True)
    except OSError:  # a directory of that name, say: the index does not link it either way
        pass


def _hint(path: Path) -> str:
    try:
        shown = path.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        shown = path
    return f"jupyter lab {shown}"
