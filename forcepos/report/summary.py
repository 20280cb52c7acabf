"""A notebook's one-line summary for the report's index, by the summary convention."""

from __future__ import annotations

import re

from .notebooks import join_text

__all__ = ["SUMMARY_PREFIX", "SUMMARY_TAG", "NO_SUMMARY", "find_summary"]

SUMMARY_PREFIX = "Summary:"
SUMMARY_TAG = "summary"
NO_SUMMARY = "no summary (print a line or write a Markdown paragraph starting with 'Summary:')"


def _summary_in_text(text: str) -> str | None:
    for line in text.splitlines():
        line = line.strip()
        if line.startswith(SUMMARY_PREFIX):
            return line[len(SUMMARY_PREFIX) :].strip()
    return None


#: TeX commands of the study's markdown and the characters a plain summary shows for them.
_TEX_SYMBOLS = {
    r"\approx": "≈", r"\cdot": "·", r"\times": "×", r"\le": "≤", r"\leq": "≤",
    r"\ge": "≥", r"\geq": "≥", r"\pm": "±", r"\pi": "π", r"\in": "∈", r"\tfrac12": "½",
    r"\omega": "ω", r"\zeta": "ζ", r"\infty": "∞", r"\to": "→",
}  # fmt: skip


def _tex_text(math: str) -> str:
    """Inline TeX as plain text: ``v\\sqrt{m_e k_E}`` -> ``v√(m_e k_E)``, symbols by
    :data:`_TEX_SYMBOLS`, ``\\mathrm{x}`` -> ``x``, other braces dropped."""
    math = re.sub(r"\\sqrt\{([^{}]*)\}", r"√(\1)", math)
    math = re.sub(r"\\(?:mathrm|text|mathit)\{([^{}]*)\}", r"\1", math)
    for command, symbol in sorted(_TEX_SYMBOLS.items(), key=lambda kv: -len(kv[0])):
        math = re.sub(re.escape(command) + r"(?![A-Za-z])", symbol, math)
    return math.replace("{", "").replace("}", "").replace("\\,", " ")


def _strip_markdown(line: str) -> str:
    line = re.sub(r"\$([^$]+)\$", lambda m: _tex_text(m.group(1)), line)  # inline math first
    line = re.sub(r"^\s*(#+|[-+>]|\*(?=\s)|\d+\.)\s*", "", line)
    line = re.sub(r"\*\*|__(?=\w)|(?<=\w)__|[*`$]", "", line)  # emphasis, code, math; k_f stays
    line = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", line)
    return line.strip()


def _paragraphs(markdown: str):
    """Markdown paragraphs (blank-line separated), each joined into one plain-text line."""
    for block in re.split(r"\n\s*\n", markdown):
        text = " ".join(_strip_markdown(line) for line in block.splitlines())
        text = re.sub(r"\s+", " ", text).strip()
        if text:
            yield text


def find_summary(nb) -> str | None:
    """The notebook's one-line summary by the summary convention, or ``None``.

    First match wins: the first line of executed output (stdout, or a ``text/markdown`` /
    ``text/plain`` result) that starts with ``Summary:``; else the first Markdown paragraph that
    starts with ``Summary:`` (emphasis allowed); else the first paragraph of the first Markdown
    cell tagged ``summary``.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        The notebook, executed or not.

    Returns
    -------
    str or None
        The summary as one plain-text line (Markdown emphasis, code and math marks removed from a
        Markdown paragraph), or ``None`` when the notebook has none.
    """
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            texts = []
            if out.get("output_type") == "stream" and out.get("name") == "stdout":
                texts.append(join_text(out.get("text", "")))
            data = out.get("data", {})
            for mime in ("text/markdown", "text/plain"):
                if mime in data:
                    texts.append(join_text(data[mime]))
                    break
            for text in texts:
                found = _summary_in_text(text)
                if found:
                    return found
    markdown = [c for c in nb.cells if c.cell_type == "markdown"]
    for cell in markdown:
        for para in _paragraphs(cell.source):
            if para.startswith(SUMMARY_PREFIX):
                return para[len(SUMMARY_PREFIX) :].strip()
    for cell in markdown:
        if SUMMARY_TAG in cell.get("metadata", {}).get("tags", []):
            for para in _paragraphs(cell.source):
                return para
    return None
