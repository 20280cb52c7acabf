"""Finding and reading the study's notebooks, and the nbformat names the report's modules share."""

from __future__ import annotations

import json
from pathlib import Path

__all__ = [
    "NOTEBOOK_GLOB",
    "FINDINGS_SUFFIX",
    "index_order",
    "WIDGET_VIEW",
    "WIDGET_STATE",
    "NotebookReadError",
    "find_notebooks",
    "require_notebooks",
    "read_notebook",
    "join_text",
]

NOTEBOOK_GLOB = "[0-9]*.ipynb"
#: A notebook whose file name ends so (``09_findings.ipynb``) is the study's findings page: it
#: runs in its place in the series and the index lists it first.
FINDINGS_SUFFIX = "_findings.ipynb"
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
WIDGET_STATE = "application/vnd.jupyter.widget-state+json"


def find_notebooks(directory: Path | str) -> list[Path]:
    """The study's notebooks in ``directory``: ``[0-9]*.ipynb``, sorted by name.

    Parameters
    ----------
    directory : path
        The directory to search (not recursively).

    Returns
    -------
    list of Path
        The files matching :data:`NOTEBOOK_GLOB`, sorted by name.
    """
    directory = Path(directory)
    return sorted(p for p in directory.glob(NOTEBOOK_GLOB) if p.is_file())


def index_order(names) -> list[int]:
    """The order in which the index lists notebooks named ``names``: the findings page
    (:data:`FINDINGS_SUFFIX`) first, the others as given.

    Parameters
    ----------
    names : sequence of str
        File names.

    Returns
    -------
    list of int
        Indices into ``names``.
    """
    return sorted(range(len(names)), key=lambda i: not str(names[i]).endswith(FINDINGS_SUFFIX))


def require_notebooks(directory: Path | str) -> list[Path]:
    """:func:`find_notebooks`, refusing a directory that is missing or holds no notebook.

    Parameters
    ----------
    directory : path
        The directory to search.

    Returns
    -------
    list of Path
        At least one notebook, sorted by name.

    Raises
    ------
    FileNotFoundError
        When ``directory`` does not exist or holds no file matching :data:`NOTEBOOK_GLOB`.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"notebooks directory {str(directory)!r} does not exist")
    paths = find_notebooks(directory)
    if not paths:
        raise FileNotFoundError(f"no notebooks matching {NOTEBOOK_GLOB!r} in {str(directory)!r}")
    return paths


class NotebookReadError(ValueError):
    """A file that cannot be read as a notebook.

    Parameters
    ----------
    path : path
        The file.
    reason : str
        Why, e.g. ``the file is empty`` or ``not JSON, or JSON cut short (...)``.
    """

    def __init__(self, path: Path | str, reason: str):
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{str(path)!r}: {reason}")


def read_notebook(path: Path | str):
    """The notebook at ``path`` as nbformat 4, validated.

    Unlike ``nbformat.read``, whatever the file holds ends in one :class:`NotebookReadError`
    that says what is wrong with it, and a notebook that does not validate against its nbformat
    schema is refused rather than logged and run.

    Parameters
    ----------
    path : path
        The notebook file.

    Returns
    -------
    nbformat.NotebookNode
        The notebook, converted to nbformat 4 if it is older.

    Raises
    ------
    NotebookReadError
        When the file cannot be read, is empty, is not UTF-8 JSON, is JSON but not a notebook,
        or is a notebook that nbformat cannot convert or validate.
    """
    import nbformat
    from nbformat.reader import reads

    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise NotebookReadError(path, f"cannot read it ({exc.strerror or exc})") from None
    if not data.strip():
        raise NotebookReadError(path, "the file is empty")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise NotebookReadError(
            path, f"not UTF-8 text ({exc.reason} at byte {exc.start})"
        ) from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        where = f"{exc.msg} at line {exc.lineno}, column {exc.colno}"
        raise NotebookReadError(path, f"not JSON, or JSON cut short ({where})") from None
    if not isinstance(raw, dict) or "nbformat" not in raw:
        kind = "an object without 'nbformat'" if isinstance(raw, dict) else _json_kind(raw)
        raise NotebookReadError(path, f"JSON, but not a notebook: {kind}")
    try:  # nbformat.reads without its logging of a validation error
        nb = nbformat.convert(reads(text), 4)
        nbformat.validate(nb)
    except Exception as exc:  # nbformat's own errors, and the KeyError or TypeError of a bad dict
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise NotebookReadError(path, f"not a valid notebook: {first[:200]}") from None
    return nb


def _json_kind(value) -> str:
    names = {list: "a list", str: "a string", bool: "a boolean", type(None): "null"}
    return names.get(type(value), "a number")


def join_text(text) -> str:
    """A multi-line nbformat field (a ``str``, or a list of lines as saved on disk) as one ``str``.

    Parameters
    ----------
    text : str or list of str
        A cell's ``source``, a stream's ``text`` or a ``data`` entry.

    Returns
    -------
    str
    """
    return text if isinstance(text, str) else "".join(text)
