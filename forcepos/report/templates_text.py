"""The report's installed page templates and stylesheets, read once per process."""

from __future__ import annotations

from functools import cache
from importlib.resources import files

__all__ = ["template"]


@cache
def template(name: str) -> str:
    """The text of ``forcepos/report/templates/<name>``, installed with the package.

    Parameters
    ----------
    name : str
        A file name under ``templates/`` (``"page.html.j2"``, ``"page.css"``, ``"index.css"``).

    Returns
    -------
    str
        The file's text, decoded as UTF-8.
    """
    return (files(__package__) / "templates" / name).read_text(encoding="utf-8")
