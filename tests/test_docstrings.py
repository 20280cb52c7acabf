"""Every public callable documents its parameters in a numpydoc section (after python-control's docstrings_test.py).

The walk: every module of the package (``pkgutil.walk_packages``) that has ``__all__``, and in
each the names it lists that are functions or classes of forcepos; for a class, its
constructor's parameters (a dataclass's fields, a NamedTuple's) and each public method it
defines. A parameter counts as documented when a numpydoc "Parameters" section (for a class
also "Attributes", or its ``__init__``'s "Parameters") has an entry for it: ``name : type``,
``a, b : type`` or a bare ``name`` line at the section's indentation; ``*args``/``**kwargs`` by
their starred names (``**options``). ``self``/``cls`` and underscore-named dataclass fields are
not parameters a user passes. Properties and methods without parameters need no section.

The numpydoc parser is written here (~40 lines) rather than taken from numpydoc: the test adds
no dependency.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re

import pytest

import forcepos

# ----------------------------------------------------------------------------- the parser
_HEADING = re.compile(r"^(\s*)([A-Z][A-Za-z ]*[a-z])\s*$")
_NAMES = re.compile(r"^\s*(\**[A-Za-z_][\w]*(?:\s*,\s*\**[A-Za-z_][\w]*)*)\s*(?::.*)?$")


def sections(doc: str | None) -> dict:
    """The numpydoc sections of a docstring: ``{title: [lines]}`` (a title underlined by dashes)."""
    lines = inspect.cleandoc(doc or "").splitlines()
    out, title = {}, None
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        heading = _HEADING.match(line)
        if heading and re.fullmatch(r"\s*-{3,}\s*", nxt) and len(nxt.strip()) >= len(line.strip()):
            title = heading.group(2)
            out[title] = []
            continue
        if title is not None and not re.fullmatch(r"\s*-{3,}\s*", line):
            out[title].append(line)
    return out


def documented(doc: str | None, titles=("Parameters", "Other Parameters")) -> set:
    """The names a numpydoc docstring documents in the sections ``titles``.

    An entry is a line at the section's own indentation (the least of its non-blank lines):
    ``name : type``, ``a, b : type``, a bare ``name`` or ``a, b``, ``**options``.
    """
    names = set()
    for title, lines in sections(doc).items():
        if title not in titles:
            continue
        body = [line for line in lines if line.strip()]
        if not body:
            continue
        indent = min(len(line) - len(line.lstrip()) for line in body)
        for line in body:
            if len(line) - len(line.lstrip()) != indent:
                continue
            match = _NAMES.match(line)
            if match:
                names.update(n.strip() for n in match.group(1).split(","))
    return names


# ----------------------------------------------------------------------------- the walk
def _modules():
    """Every public module of the package with an ``__all__`` (no ``_private`` or ``__main__``
    module; what a private module exports through a public one is walked there)."""
    mods = [forcepos]
    for info in pkgutil.walk_packages(forcepos.__path__, "forcepos."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        mods.append(importlib.import_module(info.name))
    return [m for m in mods if hasattr(m, "__all__")]


def _ours(obj) -> bool:
    return (getattr(obj, "__module__", None) or "").startswith("forcepos")


def _parameters(func) -> list:
    """The parameters a caller passes, as the docstring must name them (``*args``, ``**options``)."""
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    out = []
    for p in sig.parameters.values():
        if p.name in ("self", "cls"):
            continue
        if p.kind is p.VAR_POSITIONAL:
            out.append("*" + p.name)
        elif p.kind is p.VAR_KEYWORD:
            out.append("**" + p.name)
        else:
            out.append(p.name)
    return out


def _missing(params, names) -> list:
    return [p for p in params if p not in names and p.lstrip("*") not in names]


def _class_parameters(cls) -> list:
    """The constructor's parameters: a dataclass's or NamedTuple's fields, else ``__init__``'s."""
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls) if f.init and not f.name.startswith("_")]
    if issubclass(cls, tuple) and hasattr(cls, "_fields"):
        return list(cls._fields)
    init = vars(cls).get("__init__") or next(
        (vars(k)["__init__"] for k in cls.__mro__[1:] if _ours(k) and "__init__" in vars(k)), None
    )
    return _parameters(init) if init is not None else []


def _methods(cls):
    """The public methods ``cls`` defines (and ``__call__``), as ``(name, function)``."""
    for name, attr in vars(cls).items():
        if name.startswith("_") and name != "__call__":
            continue
        if isinstance(attr, (staticmethod, classmethod)):
            attr = attr.__func__
        if inspect.isfunction(attr):
            yield name, attr


def _callables():
    """Every public callable of the package once: ``(qualified name, parameters, documented names)``."""
    seen, out = set(), []
    for module in _modules():
        for name in module.__all__:
            obj = getattr(module, name, None)
            if id(obj) in seen or not _ours(obj):
                continue
            if inspect.isclass(obj):
                seen.add(id(obj))
                init = vars(obj).get("__init__")
                names = documented(obj.__doc__, ("Parameters", "Other Parameters", "Attributes"))
                names |= documented(getattr(init, "__doc__", None))
                where = f"{obj.__module__}.{obj.__qualname__}"
                out.append((where, _class_parameters(obj), names))
                for mname, func in _methods(obj):
                    if id(func) not in seen:
                        seen.add(id(func))
                        out.append(
                            (f"{where}.{mname}", _parameters(func), documented(func.__doc__))
                        )
            elif callable(obj) and not inspect.ismodule(obj):
                seen.add(id(obj))
                where = f"{obj.__module__}.{getattr(obj, '__qualname__', name)}"
                out.append((where, _parameters(obj), documented(getattr(obj, "__doc__", None))))
    return out


CALLABLES = _callables()


def test_parser_reads_numpydoc_sections():
    doc = """First line.

    Parameters
    ----------
    a : float
        The first (m), with a line that says ``b : not an entry``.
    b, c : int
    d
        Bare.
    **options
        Loop options.

    Returns
    -------
    e : float
    """
    assert documented(doc) == {"a", "b", "c", "d", "**options"}
    assert set(sections(doc)) == {"Parameters", "Returns"}
    assert documented("One line, no sections.") == set()


def test_the_walk_covers_the_library():
    names = {c[0] for c in CALLABLES}
    for expected in (
        "forcepos.loop.Loop",
        "forcepos.loop.Loop.simulate",
        "forcepos.shortcuts.force_gain_bound",
        "forcepos.analysis.verdict.Verdict",
        "forcepos.simulation.result.SimulationResult",
    ):
        assert expected in names
    assert len(CALLABLES) > 300


def _case(where, params, names):
    return pytest.param(where, params, names, id=where)


@pytest.mark.parametrize("where, params, names", [_case(*c) for c in CALLABLES])
def test_parameters_are_documented(where, params, names):
    missing = _missing(params, names)
    assert not missing, f"{where}: parameters without a numpydoc entry: {', '.join(missing)}"
