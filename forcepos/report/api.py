"""The API reference: static HTML from the docstrings of every public module, rendered by pdoc."""

from __future__ import annotations

import html
import importlib.util
import inspect
import re
import shutil
import sys
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .execute import ReportError
from .templates_text import template

__all__ = ["API_DIRECTORY", "API_NAME", "ApiResult", "public_modules", "build_api"]

#: Where the API reference goes inside the report's output directory.
API_DIRECTORY = "api"
#: The API reference's name in the progress line, the index and the error lines.
API_NAME = "API reference"

#: pdoc's module page with a link to the API index (a directory: pdoc's loader reads files)
_TEMPLATES = Path(__file__).parent / "templates" / "pdoc"

#: The index page's sections: (heading, test on a module name), first match wins.
_LAYERS = (
    ("The study", lambda name: name.startswith("forcepos.study")),
    ("Drawing", lambda name: name.startswith("forcepos.plots")),
    ("Explorers", lambda name: name.startswith("forcepos.widgets")),
    (
        "The report and the command line",
        lambda name: name.startswith("forcepos.report") or name == "forcepos.cli",
    ),
    ("The library", lambda name: True),
)


@dataclass
class ApiResult:
    """The API reference of one report.

    Attributes
    ----------
    page : Path or None
        Its index page (``<out>/api/index.html``), or ``None`` when nothing could be written.
    modules : tuple of str
        The modules documented, one page each.
    failed : dict of str to str
        The modules that could not be imported or rendered, with why; they get no page.
    seconds : float
        Wall time of the generation.
    error : ReportError or None
        Why the reference is incomplete, or ``None``.
    """

    page: Path | None
    modules: tuple = ()
    failed: dict = field(default_factory=dict)
    seconds: float = 0.0
    error: ReportError | None = None

    @property
    def ok(self) -> bool:
        """Whether every public module was documented."""
        return self.error is None


def public_modules(package: str = "forcepos") -> list[str]:
    """The public modules of ``package``, found on disk without importing them.

    Public: no component of the dotted name starts with ``_`` (``forcepos._checks`` and
    ``__main__`` are left out).

    Parameters
    ----------
    package : str
        An importable package.

    Returns
    -------
    list of str
        Dotted names, sorted, the package first.
    """
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(f"no package named {package!r}")
    root = Path(next(iter(spec.submodule_search_locations)))
    names = []
    for path in root.rglob("*.py"):
        parts = path.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if any(p.startswith("_") for p in parts):
            continue
        if not all(
            (root.joinpath(*parts[:i]) / "__init__.py").is_file() for i in range(len(parts))
        ):
            continue  # a directory that is not a package (templates, ...)
        names.append(".".join((package, *parts)))
    return sorted(names)


def _configure_pdoc(template_directory: Path) -> None:
    import pdoc.render

    from .. import __version__

    # No math or mermaid (they load MathJax and Mermaid from a CDN) and no search (its index is a
    # separate script, search.js): each page stands alone, as the notebooks' pages do.
    pdoc.render.configure(
        docformat="numpy",
        math=False,
        mermaid=False,
        search=False,
        show_source=False,
        template_directory=template_directory,
        footer_text=f"forcepos {__version__}",
    )


#: The pages rendered in this process, by the modules' names: the modules are imported once per
#: process (pdoc does not reload them), so a second report of the same process gets the same pages.
_RENDERED: dict[tuple, dict[str, str]] = {}


def _render(names: list[str]) -> tuple[dict[str, str], dict[str, str]]:
    """``(pages, failed)``: each module's page by name, and why each other module has none."""
    import pdoc.doc
    import pdoc.render

    key = (tuple(names), pdoc.__version__)
    if key in _RENDERED:
        return dict(_RENDERED[key]), {}
    modules, failed = {}, {}
    for name in names:
        try:
            modules[name] = pdoc.doc.Module.from_name(name)
        except Exception as exc:
            failed[name] = _reason(exc)
    pages = {}
    for name, module in modules.items():
        try:
            pages[name] = pdoc.render.html_module(module, modules)
        except Exception as exc:
            failed[name] = f"rendering failed: {_reason(exc)}"
    if not failed:
        _RENDERED[key] = dict(pages)
    return pages, failed


def _reason(exc: BaseException) -> str:
    """One line for ``exc``; an import error wrapped by pdoc is named by its cause."""
    while exc.__cause__ is not None:
        exc = exc.__cause__
    text = "".join(traceback.format_exception_only(type(exc), exc)).strip()
    return text.splitlines()[-1] if text else type(exc).__name__


def _first_line(name: str) -> str:
    module = sys.modules.get(name)
    doc = inspect.getdoc(module) if module is not None else None
    line = (doc or "").strip().split("\n\n", 1)[0].replace("\n", " ")
    text = html.escape(line)
    # the reST roles and literals of the docstrings' first lines, as code
    return re.sub(r"(?::\w+:)?``?~?([^`]+?)``?", r"<code>\1</code>", text)


def _page_path(out: Path, name: str) -> Path:
    return out / (name.replace(".", "/") + ".html")


def _index(names: list[str], pages: dict[str, str], failed: dict[str, str]) -> str:
    from .. import __version__

    sections = {heading: [] for heading, _ in _LAYERS}
    for name in names:
        heading = next(h for h, test in _LAYERS if test(name))
        if name in pages:
            link = f'<a class="fp-module" href="{name.replace(".", "/")}.html">{name}</a>'
            about = _first_line(name)
        else:
            link = html.escape(name)
            about = f'<span class="fp-failed">no page: {html.escape(failed[name])}</span>'
        sections[heading].append(f"<tr><td><code>{link}</code></td><td>{about}</td></tr>")
    order = [h for h, _ in _LAYERS if h != "The library"]
    body = "".join(
        f"<h2>{heading}</h2>\n<table>\n<tbody>\n"
        + "\n".join(sections[heading])
        + "\n</tbody>\n</table>\n"
        for heading in ["The library", *order]
        if sections[heading]
    )
    incomplete = ""
    if failed:
        incomplete = (
            f'<p class="fp-failed">Incomplete: {len(failed)} of {len(names)} modules have no '
            "page (named below with the reason).</p>\n"
        )
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1.0">\n'
        f"<title>forcepos API reference</title>\n<style>\n{template('index.css')}</style>\n"
        "</head>\n<body>\n"
        '<p class="fp-meta"><a class="fp-back" href="../index.html">&larr; the report</a></p>\n'
        "<h1>forcepos API reference</h1>\n"
        f'<p class="fp-meta">The docstrings of forcepos {html.escape(__version__)}, one page '
        f"per public module ({len(pages)} of {len(names)}), rendered by pdoc. The pages load "
        "nothing from the network and run no script.</p>\n"
        + incomplete
        + body
        + "</body>\n</html>\n"
    )


def build_api(out: Path | str, *, package: str = "forcepos") -> ApiResult:
    """Write the API reference into ``out/api/``: a page per public module and ``index.html``.

    The modules are :func:`public_modules`, imported in this process and rendered by pdoc with
    numpy-format docstrings, no math, mermaid or search scripts and no source: every page is
    self-contained (checked by :func:`forcepos.report.remote_resources`). ``out/api/`` is
    replaced. The index groups the modules by layer with the first line of each docstring.

    Parameters
    ----------
    out : directory
        The report's output directory (it must exist).
    package : str
        The package to document.

    Returns
    -------
    ApiResult
        A module that cannot be imported or rendered gets no page and is named, with the
        reason, in the API index and in the result's ``error``; the others are still written.
        If nothing can be written (pdoc missing, the package not found, ``out`` not writable),
        ``page`` is ``None``, ``out/api/`` of an earlier run is removed and ``error`` says why.
    """
    from .offline import remote_resources

    t0 = time.perf_counter()
    target = Path(out) / API_DIRECTORY
    names, pages, failed = [], {}, {}
    try:
        names = public_modules(package)
        _configure_pdoc(_TEMPLATES)
        with warnings.catch_warnings():
            # pdoc warns about annotations it cannot resolve; the pages are written anyway
            warnings.simplefilter("ignore")
            pages, failed = _render(names)
        for name in list(pages):
            remote = remote_resources(pages[name])
            if remote:
                failed[name] = "the page would load resources that are not embedded: " + ", ".join(
                    remote[:5]
                )
                del pages[name]
        staging = target.with_name(f".{API_DIRECTORY}-new")
        shutil.rmtree(staging, ignore_errors=True)
        for name, text in pages.items():
            path = _page_path(staging, name)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        staging.mkdir(parents=True, exist_ok=True)
        (staging / "index.html").write_text(_index(names, pages, failed), encoding="utf-8")
        shutil.rmtree(target, ignore_errors=True)
        staging.rename(target)
    except Exception as exc:
        shutil.rmtree(target, ignore_errors=True)
        error = ReportError(API_NAME, f"not written: {_reason(exc)}")
        return ApiResult(None, (), failed, time.perf_counter() - t0, error)
    error = None
    if failed:
        listed = "; ".join(f"{name}: {why}" for name, why in list(failed.items())[:5])
        more = f"; and {len(failed) - 5} more" if len(failed) > 5 else ""
        error = ReportError(
            API_NAME, f"{len(failed)} of {len(names)} modules have no page: {listed}{more}"
        )
    seconds = time.perf_counter() - t0
    return ApiResult(target / "index.html", tuple(pages), failed, seconds, error)
