"""Finding the study's notebooks, and the nbformat names the report's other modules share."""

from __future__ import annotations

from pathlib import Path

__all__ = ["NOTEBOOK_GLOB", "WIDGET_VIEW", "WIDGET_STATE", "find_notebooks", "join_text"]

NOTEBOOK_GLOB = "[0-9]*.ipynb"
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
