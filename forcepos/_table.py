"""A small table that shows as aligned text in a terminal and as HTML in a notebook."""

from __future__ import annotations

import html

__all__ = ["Table"]


class Table:
    """Rows of already formatted cells, with a header and an optional title.

    ``repr`` (and ``print``) gives aligned plain text; notebooks show ``_repr_html_``. Both are
    deterministic, so executed notebooks compare cleanly under nbval.

    Parameters
    ----------
    header : sequence
        Column titles (made str).
    rows : sequence of sequences
        Rows of already formatted cells (made str).
    title : str
        A title above the table (a caption in HTML); empty for none.
    align : list of str, optional
        ``"left"`` or ``"right"`` per column; default: right for columns whose cells all look
        numeric.
    """

    def __init__(self, header, rows, title: str = "", align=None):
        self.header = [str(h) for h in header]
        self.rows = [[str(c) for c in row] for row in rows]
        self.title = title
        # right-align columns that look numeric unless told otherwise
        self.align = align or [
            "right" if all(_numeric(r[i]) for r in self.rows if r[i]) and self.rows else "left"
            for i in range(len(self.header))
        ]

    def __str__(self) -> str:
        table = [self.header, *self.rows]
        widths = [max(len(r[i]) for r in table) for i in range(len(self.header))]
        lines = [self.title] if self.title else []
        for j, row in enumerate(table):
            cells = [
                c.rjust(w) if a == "right" else c.ljust(w)
                for c, w, a in zip(row, widths, self.align)
            ]
            lines.append("  ".join(cells).rstrip())
            if j == 0:
                lines.append("  ".join("-" * w for w in widths))
        return "\n".join(lines)

    __repr__ = __str__

    def _repr_html_(self) -> str:
        def cell(tag, text, a):
            return f'<{tag} style="text-align:{a}">{html.escape(text)}</{tag}>'

        head = "".join(cell("th", h, a) for h, a in zip(self.header, self.align))
        body = "".join(
            "<tr>" + "".join(cell("td", c, a) for c, a in zip(row, self.align)) + "</tr>"
            for row in self.rows
        )
        caption = f"<caption>{html.escape(self.title)}</caption>" if self.title else ""
        return f"<table>{caption}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _numeric(text: str) -> bool:
    t = text.replace(",", "").replace("−", "-").strip()
    try:
        float(t.split()[0])
    except (ValueError, IndexError):
        return False
    return True
