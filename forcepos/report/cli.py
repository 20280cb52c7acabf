"""The ``report`` command line: its options (:func:`add_arguments`) and :func:`run`."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from .build import build_report
from .notebooks import NotebookReadError, read_notebook

__all__ = [
    "parse_seconds",
    "output_directory",
    "notebook_directory",
    "notebook_file",
    "writable_notebook_file",
    "check_writable",
    "add_arguments",
    "run",
    "main",
]


def parse_seconds(text: str, *, zero_means_none: bool = False) -> float | None:
    """An argparse ``type``: a finite number of seconds > 0.

    Parameters
    ----------
    text : str
        The command-line value.
    zero_means_none : bool
        0 means no limit: ``None`` (a negative number or ``inf`` is refused all the same).

    Returns
    -------
    float or None
        The seconds.

    Raises
    ------
    argparse.ArgumentTypeError
        When ``text`` is not a number or out of range.
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if zero_means_none and value == 0:
        return None
    if not 0 < value < float("inf"):  # NaN too
        none = " (or 0 for no limit)" if zero_means_none else ""
        raise argparse.ArgumentTypeError(f"must be a finite number > 0{none}, got {text!r}")
    return value


def _timeout(text: str) -> float | None:
    return parse_seconds(text, zero_means_none=True)


def _directory(text: str) -> Path:
    """``text`` as a path, unless it is blank (a blank path would mean the current directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a directory, got {text!r}")
    return Path(text)


def _nearest_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (``.`` or the root at the latest)."""
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def output_directory(text: str) -> Path:
    """An argparse ``type``: a directory the report can be written into, created if missing.

    Nothing is created here; the directory is probed with a temporary file (or, if it does not
    exist yet, a temporary directory in its nearest existing ancestor), removed at once.

    Parameters
    ----------
    text : str
        The command-line value.

    Returns
    -------
    Path

    Raises
    ------
    argparse.ArgumentTypeError
        For ``""``, a path that is or lies below something other than a directory (a file,
        ``/dev/null``), or one where nothing can be written or created (``/proc/x``).
    """
    path = existing = _directory(text)
    try:
        existing = _nearest_existing(path)
        if not existing.is_dir():
            what = repr(text) if existing == path else f"{text!r}: {str(existing)!r}"
            raise argparse.ArgumentTypeError(f"{what} is not a directory")
        if existing == path:
            with tempfile.TemporaryFile(dir=path):
                pass
        else:
            os.rmdir(tempfile.mkdtemp(dir=existing))
    except OSError as exc:
        where = (
            f"write into {text!r}"
            if existing == path
            else f"create {text!r}: {str(existing)!r} takes no new directory"
        )
        raise argparse.ArgumentTypeError(f"cannot {where} ({exc.strerror or exc})") from None
    return path


def notebook_directory(text: str) -> Path:
    """An argparse ``type``: the notebooks' directory; one that is missing is left to :func:`run`.

    Parameters
    ----------
    text : str
        The command-line value.

    Returns
    -------
    Path

    Raises
    ------
    argparse.ArgumentTypeError
        For ``""`` (which would mean the current directory) or an existing non-directory.
    """
    path = _directory(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is not a directory")
    return path


def writable_notebook_file(text: str) -> Path:
    """An argparse ``type``: :func:`notebook_file` that this process can also write (``execute``
    saves the notebook in place, so a read-only one is refused before any notebook runs).

    Parameters
    ----------
    text : str
        The command-line value.

    Returns
    -------
    Path

    Raises
    ------
    argparse.ArgumentTypeError
        As :func:`notebook_file`, and for a file this process may not write.
    """
    return check_writable(notebook_file(text))


def check_writable(path) -> Path:
    """``path`` if this process may write it, else :class:`argparse.ArgumentTypeError` (a
    notebook ``execute`` would run and then fail to save in place).

    Parameters
    ----------
    path : path
        An existing file.

    Returns
    -------
    Path
    """
    path = Path(path)
    try:  # opened for update and closed at once: nothing is written, the file is unchanged
        with open(path, "r+b"):
            pass
    except OSError as err:
        why = err.strerror or type(err).__name__
        raise argparse.ArgumentTypeError(
            f"cannot write {str(path)!r} ({why}): execute saves the notebook in place"
        ) from None
    return path


def notebook_file(text: str) -> Path:
    """An argparse ``type``: an existing file that reads as a notebook.

    Parameters
    ----------
    text : str
        The command-line value.

    Returns
    -------
    Path

    Raises
    ------
    argparse.ArgumentTypeError
        When there is no such file, it is a directory, or it is not a readable notebook
        (:func:`forcepos.report.read_notebook`); the message names the path.
    """
    path = Path(text)
    if not text.strip() or not path.exists():
        raise argparse.ArgumentTypeError(f"no such file: {text!r}")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a notebook")
    try:
        read_notebook(path)
    except NotebookReadError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return path


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``report`` options to ``parser`` (the ``report`` subcommand's parser).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        Its description and epilog are set unless it has its own.

    Returns
    -------
    argparse.ArgumentParser
        ``parser``.
    """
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
            "the first paragraph of a Markdown cell tagged 'summary'. Before the notebooks run, "
            "the API reference is written into DIR/api/ (unless --no-api) and linked from "
            "index.html: one static page per public module of forcepos from its docstrings "
            "(pdoc, numpy docstring format, no scripts, nothing from the network). Cell tags: remove-cell, "
            "remove-input, remove-output (left out of the page), raises-exception (an error "
            "there is expected), skip-execution (not run). index.html is rewritten before "
            "the first notebook runs (saying the report is incomplete) and again at the end. "
            "Exit status: 0 if every notebook ran (and the API reference was written), 1 if one "
            "failed (the notebook, the cell and "
            "the error are printed, the other notebooks still run; a notebook that failed in a "
            "cell still gets a page, a file that is not a readable notebook is named in the "
            "index with the reason) or a module could not be documented (named with the reason "
            "in the API index and on an error line; the others still get their pages), 2 on a "
            "usage error such as no notebooks found or an --out "
            "that cannot be written (refused before any notebook runs). With --executed no "
            "notebook runs: the pages show the outputs saved in the notebooks (by python -m "
            "forcepos execute; python -m pytest checks them against a fresh run under nbval)."
        )
    if parser.epilog is None:
        parser.epilog = (
            "Examples: python -m forcepos report; "
            "python -m forcepos report --with-code --out /tmp/report; "
            "python -m forcepos report --executed --no-api"
        )
    parser.add_argument(
        "--out",
        type=output_directory,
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
        type=notebook_directory,
        default=Path("notebooks"),
        metavar="DIR",
        help="directory holding the notebooks [0-9]*.ipynb (default: notebooks/)",
    )
    parser.add_argument(
        "--no-api",
        action="store_true",
        help="do not write the API reference DIR/api/ (default: written; about 20 s of CPU time)",
    )
    parser.add_argument(
        "--executed",
        action="store_true",
        help="export the outputs saved in the notebooks, without executing them: no kernel "
        "starts, --timeout is not used, a live widget appears as the text saved with it (no "
        "snapshot), and a notebook with a code cell never run or a saved error fails "
        "(default: execute every notebook)",
    )
    parser.add_argument(
        "--timeout",
        type=_timeout,
        default=600.0,
        metavar="SECONDS",
        help="time limit per cell, a number > 0, rounded up to whole seconds; 0 for none "
        "(default: 600)",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Build the report described by parsed ``args``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by a parser set up by :func:`add_arguments`.

    Returns
    -------
    int
        The exit status: 0 if every notebook ran, 1 if one failed, 2 on a usage error.
    """
    t0 = time.perf_counter()
    try:
        results = build_report(
            args.notebooks,
            args.out,
            with_code=args.with_code,
            timeout=args.timeout,
            api=not getattr(args, "no_api", False),
            executed=getattr(args, "executed", False),
        )
    except OSError as exc:  # no notebooks, or out cannot be written
        print(f"error: {exc}", file=sys.stderr)
        return 2
    failed = [r for r in results if not r.ok]
    api = getattr(results, "api", None)
    api_failed = api is not None and not api.ok
    total = time.perf_counter() - t0
    index = Path(args.out) / "index.html"
    if failed or api_failed:
        for error in [r.error for r in failed] + ([api.error] if api_failed else []):
            print(f"error: {error.describe()}", file=sys.stderr)
        what = (
            f"{len(failed)} of {len(results)} notebooks failed"
            if failed
            else f"{len(results)} notebooks ok"
        )
        if api_failed:
            what += ", the API reference " + ("is incomplete" if api.page else "failed")
        print(f"{what} ({total:.1f} s); report: {index}", file=sys.stderr)
        return 1
    with_api = f", and the API reference of {len(api.modules)} modules" if api is not None else ""
    print(f"{len(results)} notebooks ok{with_api} ({total:.1f} s); report: {index}")
    return 0


def main(argv=None) -> int:
    """``python -m forcepos.report`` (the same as ``python -m forcepos report``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status, as :func:`run`.
    """
    parser = argparse.ArgumentParser(prog="python -m forcepos report")
    add_arguments(parser)
    return run(parser.parse_args(argv))
