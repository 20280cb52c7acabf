"""The offline check: every resource a page would load that is not embedded in it."""

from __future__ import annotations

import re

__all__ = ["remote_resources"]

_RESOURCE_ATTRS = {
    "script": ("src",),
    "link": ("href",),
    "img": ("src", "srcset"),
    "iframe": ("src",),
    "frame": ("src",),
    "embed": ("src",),
    "object": ("data",),
    "video": ("src", "poster"),
    "audio": ("src",),
    "source": ("src", "srcset"),
    "track": ("src",),
    "input": ("src",),
    "image": ("href", "xlink:href"),
    "use": ("href", "xlink:href"),
}
_CSS_URL = re.compile(r"""url\(\s*(['"]?)(.*?)\1\s*\)""", re.I)
_CSS_IMPORT = re.compile(r"""@import\s+(?:url\()?\s*['"]?([^'")\s;]+)""", re.I)


def _is_local(ref: str) -> bool:
    ref = ref.strip()
    return ref.startswith(("data:", "#")) or ref == ""


def remote_resources(page: str) -> list[str]:
    """Every resource the page would load that is not inline: ``tag attr=value`` strings.

    Resources are what a browser fetches by itself: ``<script src>``, ``<link href>``,
    ``<img src>`` and the other embedding tags, CSS ``@import`` and ``url(...)`` in ``<style>``
    blocks and ``style`` attributes. Anything but a ``data:`` URI or an in-page ``#ref`` counts
    (a relative file path would break the page once copied elsewhere). Plain ``<a href>`` links
    are not resources.

    Parameters
    ----------
    page : str
        An HTML page.

    Returns
    -------
    list of str
        One entry per resource, e.g. ``<script src='https://cdn.example/require.js'>`` or
        ``url('figure.png')``; empty when the page is self-contained.
    """
    from bs4 import BeautifulSoup

    soup = BeautifulSoup(page, "html.parser")
    found = []
    for tag in soup.find_all(list(_RESOURCE_ATTRS)):
        for attr in _RESOURCE_ATTRS[tag.name]:
            value = tag.get(attr)
            if value is None:
                continue
            refs = (
                [v.split()[0] for v in value.split(",") if v.strip()]
                if "srcset" in attr
                else [value]
            )
            for ref in refs:
                if not _is_local(ref):
                    found.append(f"<{tag.name} {attr}={ref[:100]!r}>")
    css = [s.get_text() for s in soup.find_all("style")]
    css += [t["style"] for t in soup.find_all(style=True)]
    for text in css:
        imported = set()
        for m in _CSS_IMPORT.finditer(text):
            if not _is_local(m.group(1)):
                imported.add(m.group(1))
                found.append(f"@import {m.group(1)[:100]!r}")
        for m in _CSS_URL.finditer(text):
            if not _is_local(m.group(2)) and m.group(2) not in imported:
                found.append(f"url({m.group(2)[:100]!r})")
    return found
