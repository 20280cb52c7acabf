"""TeX math to MathML, which browsers render natively and offline (latex2mathml)."""

from __future__ import annotations

import html
import re

__all__ = ["tex_to_html", "tex_renderer_class"]


_TAG = re.compile(r"\\tag\{([^{}]*)\}")


def tex_to_html(tex: str, display: bool = False) -> str:
    """LaTeX math as MathML (rendered by the browser, nothing to load), its TeX kept alongside.

    ``\\tag{13}`` becomes an equation number at the right. If latex2mathml cannot convert the
    input, the TeX source is shown in a code font instead.

    Parameters
    ----------
    tex : str
        The math, without its ``$`` delimiters.
    display : bool
        Display math (a centred block, numbered by ``\\tag``) rather than inline math.

    Returns
    -------
    str
        HTML: a ``<span>`` (inline) or ``<div>`` (display) with the MathML and a ``data-tex``
        attribute holding the TeX, or a ``<code class="fp-tex">`` with the TeX source.
    """
    from latex2mathml.converter import convert

    tex = tex.strip()
    tags = _TAG.findall(tex)
    body = _TAG.sub("", tex).strip()
    source = html.escape(tex, quote=True)
    try:
        mathml = convert(body, display="block" if display else "inline")
    except Exception:  # latex2mathml covers most of LaTeX math, not all of it
        cls = "fp-tex fp-tex-display" if display else "fp-tex"
        return f'<code class="{cls}">{html.escape(tex, quote=False)}</code>'
    if not display:
        return f'<span class="fp-math" data-tex="{source}">{mathml}</span>'
    number = f'<span class="fp-eqno">({html.escape(", ".join(tags))})</span>' if tags else ""
    return f'<div class="fp-math fp-math-display" data-tex="{source}">{mathml}{number}</div>'


def tex_renderer_class():
    """nbconvert's Markdown renderer with math as MathML (:func:`tex_to_html`).

    Returns
    -------
    type
        A subclass of ``nbconvert.filters.markdown_mistune.IPythonRenderer``; defined when called,
        so that importing this module does not import nbconvert.
    """
    from nbconvert.filters.markdown_mistune import IPythonRenderer

    class TexAsMathML(IPythonRenderer):
        """Math as MathML, which Chromium, Firefox and Safari render natively, offline."""

        def inline_math(self, body: str) -> str:
            return tex_to_html(body)

        def block_math(self, body: str) -> str:
            return tex_to_html(body, display=True)

        def latex_environment(self, name: str, body: str) -> str:
            return tex_to_html(f"\\begin{{{name}}}{body}\\end{{{name}}}", display=True)

    return TexAsMathML
